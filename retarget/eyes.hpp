#pragma once
// The eye modules that replace what 68 landmarks read poorly (the paper's
// section 3.5): a per-actor blink calibration and iris-based gaze.
//
// Sides are the subject's: Left is iBUG 42-47 (on the image's right).
#include <array>
#include <optional>
#include <vector>

#include "core/image.hpp"
#include "face/align.hpp"

namespace fxr::retarget {

enum Side { kLeft = 0, kRight = 1 };

// Eyelid openness: mean lid distance (two vertical pairs) over the corner
// distance of one eye (the "eye aspect ratio"; ~0.3 open, ~0.1 shut).
double eye_openness(const face::Points68& p, Side side);

// Online 2-means over one eye's openness: an 'open' and a 'closed' centre,
// each the running mean of the frames nearest to it. The open centre is the
// actor's natural opening, so narrow eyes do not read as half closed.
class BlinkCalibrator {
 public:
  struct Options {
    double closed_prior = 0.35;  // closed centre / open centre before a blink is seen
    // The closed centre used is at most this part of the open one: where the
    // landmarks never show a shut lid (dlib at low resolution), 2-means splits
    // the open frames in two and every narrowing would read as a blink.
    double max_closed = 0.6;
    double low_edge = 0.25;      // drops below this part of the range read as 0
    int window = 300;            // frames a centre averages over at most (it follows drift)
  };
  BlinkCalibrator() : BlinkCalibrator(Options{}) {}
  explicit BlinkCalibrator(const Options& o) : o_(o) {}
  // Updates the centres with this frame, then returns its blink weight in [0,1]:
  // 0 at the open centre, 1 at the closed one, the low edge cut off.
  double update(double openness);
  double open_centre() const { return open_; }
  double closed_centre() const { return closed_; }

 private:
  Options o_;
  double open_ = 0, closed_ = 0;
  int n_open_ = 0, n_closed_ = 0;
};

// The iris centre in image pixels, from the means-of-gradients objective
// (Timm & Barth 2011: the point where most image gradients in the eye point
// away from) weighted by darkness, searched inside the eye's landmark polygon.
// nullopt when the eye is too small or shut to search.
std::optional<face::Vec2> locate_iris(const Image& img, const face::Points68& p, Side side);

// The paper's gaze geometry for one eye, in units of the eye's corner
// distance: `horizontal` is the offset of the iris' projection on the corner
// line from the line's mid-point (+ towards the outer corner), `vertical` the
// iris' offset off the line (+ towards the brows).
struct GazeOffset {
  double horizontal = 0, vertical = 0;
};
GazeOffset gaze_offset(const face::Points68& p, Side side, const face::Vec2& iris);

// Offsets -> eyeLook{In,Out,Up,Down} weights for one eye, relative to the
// actor's straight-ahead offsets (the running median of the frames seen, so
// a face whose iris rests a little off the corner line reads as centred).
struct GazeWeights {
  float in = 0, out = 0, up = 0, down = 0;
};
class GazeCalibrator {
 public:
  struct Options {
    double horizontal_range = 0.20;  // offset of a full look sideways (~30 deg)
    double vertical_range = 0.12;    // offset of a full look up/down
    bool calibrate = true;           // subtract the running median
  };
  GazeCalibrator() : GazeCalibrator(Options{}) {}
  explicit GazeCalibrator(const Options& o);
  // `blink` in [0,1] suppresses gaze while the eye closes (the lid, not the
  // iris, moves the measured centre then): none at 0, all from 0.5 on.
  GazeWeights update(const GazeOffset& g, double blink);

 private:
  struct Median {
    std::vector<int> bins;
    int count = 0;
    void add(double v);
    double value() const;
  };
  Options o_;
  Median h_, v_;
};

}  // namespace fxr::retarget
