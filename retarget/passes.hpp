#pragma once
// Whole passes of the pipeline: over a sequence (a video, or a folder of
// frames) as retarget and evaluate run it, --calibrate's first pass that
// measures the actor before it, and over photos, each one alone.
#include <atomic>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/video.hpp"
#include "retarget/calibration.hpp"
#include "retarget/outputs.hpp"

namespace fxr::retarget {

struct SequenceInput {
  std::string path;  // a video, a folder of images read in name order, or a live input (core/video.hpp)
  double fps = 0;    // the rate of a folder (a video carries its own); 0: 30
  const std::atomic<bool>* stop = nullptr;  // set: a live input ends at its next frame (SIGINT)
};

// A video's own rate, else the input's fps, else 30.
double sequence_fps(const FrameSource& frames, const SequenceInput& in);

using FrameFn = std::function<void(const Image&, const FrameResult&, size_t)>;
using TrackCheck = std::function<void(const Track&)>;

// Runs a fresh Retargeter (model, character, o) over every frame, with a
// progress line labelled `what`.
// Ensures: one FrameResult per frame in order, `each` called with each as it
// is made; `check` (if given) sees the track before the progress line ends.
// Live: the frames processed, each with its stamp (the latency ends when
// `each` returns), newer frames replacing those not yet started (t.dropped).
// Throws fxr::Error naming the input when it has no frames, or no face in any.
Track track_sequence(const SequenceInput& in, const train::Model& model, const Character& character,
                     const RetargetOptions& o, const face::LandmarkPredictor& predictor, const std::string& what,
                     const FrameFn& each, const TrackCheck& check = {});

// --calibrate's first pass: the pipeline over the input with `o`, then
// calibrate_actor on its track (`pose`: also straight ahead and gaze zero).
// Throws fxr::Error naming the input when it has fewer than 10 rest frames.
ActorCalibration calibrate_on_sequence(const SequenceInput& in, const train::Model& model, const Character& character,
                                       const RetargetOptions& o, const face::LandmarkPredictor& predictor, bool pose);

using PhotoFn = std::function<void(const Image&, const std::vector<FrameResult>&, const std::string& name)>;

struct PhotoPass {
  Track track;                          // one row per face (all_faces) or per image
  size_t faces = 0, with_face = 0;      // faces found; images with one
  std::vector<std::string> unreadable;  // one line per image that could not be read (its row: no face)
};

// Every image alone (o.photos is set): the detector on each, nothing tracked,
// smoothed or learnt across images. Rows are named by the file's path under
// `root`. `each` sees every readable image and its faces.
// Throws fxr::Error naming `what` when no image has a face.
PhotoPass track_photos(const std::vector<std::filesystem::path>& files, const std::filesystem::path& root,
                       const std::string& what, const train::Model& model, const Character& character,
                       RetargetOptions o, const face::LandmarkPredictor& predictor, bool all_faces,
                       const PhotoFn& each);

}  // namespace fxr::retarget
