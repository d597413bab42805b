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

// yaw/pitch/roll of R = Ry(yaw) Rx(-pitch) Rz(roll) (degrees).
render::Pose pose_from_rotation(const Eigen::Matrix3d& world_from_model);

// Solves for the head's rotation given points of the neutral character's
// landmarks; uses the points that expressions hardly move.
std::optional<render::Pose> estimate_pose(const Points68& points, const Character& c,
                                          const PinholeIntrinsics& k);

}  // namespace fxr::face
