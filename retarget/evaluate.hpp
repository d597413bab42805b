#pragma once
// How well a retargeted track follows the video: the paper's landmark
// similarity, and the figures that check a track without ground truth.
#include <string>
#include <utility>
#include <vector>

#include "core/character.hpp"
#include "core/image.hpp"
#include "face/align.hpp"
#include "retarget/outputs.hpp"

namespace fxr::train {
class Model;
}
namespace fxr::face {
class LandmarkPredictor;
}

namespace fxr::retarget {

// Figures of a track from its own landmarks (no rendering): what a person
// checks by eye, with no ground truth. Does each weight follow what the face
// visibly does, with full amplitude, and stay near 0 at rest? Geometric
// signals come from the frame's detector landmarks, relative to the actor's
// rest (the median over rest frames), over the outer eye-corner distance.
struct TrackSummary {
  size_t frames = 0, with_face = 0, detector_runs = 0;
  // Pearson r of jawOpen against the inner-lip gap (NaN without jawOpen).
  double jaw_lip_r = 0;
  // r of (mouthSmileLeft + Right) against the mouth width; of the mean of
  // browInnerUp and browOuterUp (both sides) against the brow height above
  // the eye-corner line (over the frames whose lid opening is at least 0.75
  // of its rest: a closing lid drags dlib's brow points up, and the brow
  // height spikes at every blink); of the eyeBlinks' mean against the lid
  // closure (rest opening minus opening). NaN when the targets are missing or
  // constant.
  double smile_width_r = 0, brow_height_r = 0, blink_lid_r = 0;
  // Amplitude: the std over frames of (smile L + R) / 2 and of the brow mean,
  // and expressiveness: the 95th percentile of (smile L + R) / 2 on frames
  // whose mouth is >= 8% wider than at rest (NaN without such frames).
  double smile_std = 0, brow_std = 0, smile_p95_wide = 0;
  size_t wide_frames = 0;
  // Amplitude against the signal: the least-squares slope of the weight on
  // its signal times the signal's 1st-99th percentile range, i.e. how far the
  // weight moves while the face moves through its range (the chart's
  // scaling; under-acting is a small number). NaN as r; the brows' over
  // the same open-eyed frames as their r.
  double jaw_amplitude = 0, smile_amplitude = 0, brow_amplitude = 0;
  // The std over the frames with a face of every target's weight (model order).
  std::vector<std::pair<std::string, double>> target_std;
  // Mean |w_t - w_t-1| over targets and consecutive frames with a face.
  double mean_change = 0;
  // Rest frames: lips closed, brows and mouth width at the video's median.
  // The mean of each such frame's five largest weights among the targets the
  // network drives (the eye modules' targets left out), and the targets
  // largest on average there.
  size_t rest_frames = 0;
  double rest_top5 = 0;
  std::vector<std::pair<std::string, double>> rest_top;
  std::vector<std::pair<std::string, double>> rest_mean;  // every target's mean on the rest frames
  // The mean eyeBlink (left and right) there: the top-5 leaves the eyes out,
  // and an open eye at rest must read near 0 too. NaN without blink targets
  // or rest frames.
  double rest_blink = std::nan("");
  // The actor's blinks: runs of frames whose lid opening (both eyes' mean) is
  // under 0.75 of its rest median, and the median over them of the largest
  // mean eyeBlink from a frame before a run to two after it (1: the avatar's
  // eyes shut with the actor's). NaN without blinks or blink targets.
  size_t blinks = 0;
  double blink_peak = std::nan("");
};
TrackSummary summarise(const Track& t);
// The track's checks as a picture: per target group (jawOpen, smile, brows,
// blink) the weight and its geometric signal over time, the signal's 1st to
// 99th percentile drawn as 0 to 1, so a weight with full amplitude spans the
// same height; r and the weight's std under each panel. Throws fxr::Error
// when no frame has a face or the model has none of the targets.
Image track_chart(const Track& t, const std::string& title);
// Per frame: at rest (face found, lips closed, brows and mouth width within
// 4% of the video's medians).
std::vector<uint8_t> rest_mask(const Track& t);
// The eye modules' targets (eyeBlink*, eyeLook*): the network does not drive
// them when the modules are on.
bool eye_module_target(const std::string& name);
// Mean of the five largest weights among the targets the network drives.
double top5(const std::vector<std::string>& names, const std::vector<float>& w);
// Mean of the five largest of `values` (all of them when fewer; 0 for none).
double top5_of(std::vector<float> values);

// Landmark similarity (the paper's section 4.4): the character rendered at a
// frame's weights and head pose, the same detector on the render, both sets
// aligned to the model's template, mean squared distance (px^2 of the 128
// frame), overall, per region and for the jaw contour.
struct MethodSimilarity {
  std::string method;
  double all = 0;
  std::vector<double> per_region;  // regions of the model, then the jaw contour
  // The same with the actor's identity taken off: every render's difference
  // from the video less the neutral face's mean difference on the scored rest
  // frames (where his mouth sits against the character's, whatever is read).
  // On cap12 that offset is most of the lips' figure (the character's mouth
  // 4 px of the 128 frame above his at rest); what remains is how the
  // expression moved. NaN without scored rest frames, and for photos.
  double identity_free_all = 0;
  std::vector<double> identity_free_per_region;
  double rest_top5 = 0;  // top5() over the scored rest frames
};
// One scored frame: the video's landmarks and each method's render's (aligned
// to the model's template), and whether the frame is at rest.
struct ScoredFrame {
  face::Points68 real;
  std::vector<face::Points68> rendered;  // per method
  bool rest = false;
};
// The similarity figures (all, per point group, with and without the
// identity offset that the `neutral` method's rest frames measure) of each
// method of the frames; rest_top5 is left 0.
std::vector<MethodSimilarity> score_similarity(const std::vector<ScoredFrame>& frames, size_t methods,
                                               const std::vector<std::vector<int>>& groups, size_t neutral);
struct VideoEvaluation {
  std::vector<std::string> regions;  // names of per_region
  std::vector<MethodSimilarity> methods;   // the model, neutral weights, least squares
  size_t frames = 0;                 // frames scored (face in the video and in all renders)
  size_t render_misses = 0;          // frames where a render's face was not detected
  size_t rest_frames = 0;            // scored frames at rest
};

class SimilarityScorer {
 public:
  SimilarityScorer(const train::Model& model, const Character& character, const face::LandmarkPredictor& predictor);
  ~SimilarityScorer();
  // Scores frame `index` (with a face) of the track; misses are counted.
  void add(const FrameResult& r, size_t index);
  // The figures; `rest` (rest_mask of the whole track) picks the rest frames.
  // `one_face`: the frames are one person's (a video), so his rest frames
  // measure the identity offset; independent photos have none (NaN).
  VideoEvaluation result(const std::vector<uint8_t>& rest, bool one_face) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The report over several videos (names, and per video its similarity,
// which may be empty (frames 0), and its track figures): a table of the
// track figures, then each video's similarity table; markdown, or JSON (an
// array, one object per video).
std::string evaluation_markdown(const std::vector<std::string>& videos, const std::vector<VideoEvaluation>& evals,
                                const std::vector<TrackSummary>& tracks, const std::string& command);
std::string evaluation_json(const std::vector<std::string>& videos, const std::vector<VideoEvaluation>& evals,
                            const std::vector<TrackSummary>& tracks);

}  // namespace fxr::retarget
