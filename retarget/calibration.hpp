#pragma once
// Per-actor neutral calibration (fxr's addition to the paper's pipeline): a
// real face at rest differs from the character's by identity (lip shape,
// nose length, jaw width), and a network trained on one character reads part
// of that difference as expression. fxr measures the actor's own neutral on
// the video's rest frames and shifts every frame's aligned landmarks by the
// character's neutral minus the actor's, so the network sees how this face
// moves rather than how it differs from the character.
#include <optional>

#include "core/character.hpp"
#include "face/align.hpp"
#include "retarget/outputs.hpp"

namespace fxr::face {
class LandmarkPredictor;
}

namespace fxr::retarget {

// The character's neutral landmarks as the detector puts them: dlib on a
// frontal neutral render (256 px, its own renderer and detector), aligned to `t`.
// Throws fxr::Error when the detector finds no face on that render.
face::Points68 character_neutral(const Character& c, const face::AlignmentTemplate& t,
                                 const face::LandmarkPredictor& predictor);

// The per-point median of the aligned landmarks over the track's rest frames
// (evaluate.hpp's rest_mask), or nullopt with fewer than `min_frames` of them
// (or none at all). With an even count, the upper of the two middle values.
std::optional<face::Points68> actor_neutral(const Track& t, const face::AlignmentTemplate& tmpl, size_t min_frames = 10);

// What --calibrate measures on a first pass over the input.
struct ActorCalibration {
  size_t rest_frames = 0;
  face::Points68 offset{};  // the character's neutral minus the actor's (aligned frame)
  double mean_shift = 0;    // mean |offset|, pixels of the aligned frame
  // The rest frames' median head pose and iris offsets (unless pose
  // calibration is off, or no rest frame found an iris on that side: then
  // gaze_zero is unset for both eyes; straight_ahead needs a posed rest frame).
  std::optional<render::Pose> straight_ahead;
  std::optional<std::array<GazeOffset, 2>> gaze_zero;
  // Sets the landmark offset, straight ahead and gaze zero in `o`.
  void apply_to(RetargetOptions& o) const;
};
// nullopt when the track has fewer than `min_frames` rest frames. Throws as
// character_neutral.
std::optional<ActorCalibration> calibrate_actor(const Track& first, const Character& c,
                                                const face::AlignmentTemplate& tmpl,
                                                const face::LandmarkPredictor& predictor, bool pose,
                                                size_t min_frames = 10);

}  // namespace fxr::retarget
