#pragma once
// Head pose from 68 image points by PnP against the character's 3D landmarks,
// in the renderer's yaw/pitch/roll convention (render/camera.hpp).
#include <optional>

#include "core/character.hpp"
#include "face/align.hpp"
#include "render/camera.hpp"

namespace fxr::face {

struct PinholeIntrinsics {
  double focal = 0, cx = 0, cy = 0;  // pixels; a guess of focal = image width suits webcams
};

// yaw/pitch/roll of R = Ry(yaw) Rx(-pitch) Rz(roll) (degrees). Requires: a
// rotation matrix. Ensures: pitch in [-90, 90], yaw and roll in [-180, 180].
render::Pose pose_from_rotation(const Eigen::Matrix3d& world_from_model);

using Model68 = std::array<Vec3, kNumLandmarks>;

// The character's 3D landmarks as its mesh vertices (exact projected points).
Model68 vertex_landmarks(const Character& c);

// The 3D points where the detector puts its 68 landmarks on the character: dlib
// on neutral renders at a few poses, each point cast back onto the mesh and
// averaged. PnP on detector points against this model has no convention bias
// (the mesh's vertices sit up to a few mm from where dlib puts e.g. the jaw).
// Ensures: a point no view's ray put on the mesh keeps its vertex_landmarks
// position. Builds its own renderer: five 256 px renders, so not per frame.
Model68 detector_landmarks(const Character& c, const class FaceDetector& detector,
                           const class LandmarkPredictor& predictor);

// Solves for the head's rotation given the image points of `model`; uses the
// points that expressions hardly move. Requires: k.focal > 0. nullopt when the
// outer eye corners are <= 1 px apart or solvePnP fails.
std::optional<render::Pose> estimate_pose(const Points68& points, const Model68& model,
                                          const PinholeIntrinsics& k);

}  // namespace fxr::face
