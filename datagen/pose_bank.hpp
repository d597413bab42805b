#pragma once
// Pose banks: head poses measured on real footage (`fxr poses estimate`), one
// yaw,pitch,roll row per frame with a face, which datagen can draw from
// (pose.source: bank) instead of its parametric normals.
#include <filesystem>
#include <string>
#include <vector>

#include "core/character.hpp"
#include "render/camera.hpp"

namespace fxr::datagen {

// Reads yaw,pitch,roll rows (degrees, each within 90; a header line and
// # comments are allowed). Throws fxr::Error naming the file and line.
std::vector<render::Pose> read_pose_bank(const std::filesystem::path& csv);

struct PoseEstimates {
  std::vector<render::Pose> poses;  // one per frame with a face, in order
  size_t frames = 0;                // frames read
};

// The head pose of the most confident face in every frame of `input` (a
// video, an image or a folder of images), by PnP against the character's 68
// points as the detector sees them. focal: pixels; 0 = the image width (an
// unknown webcam's ~53 degrees). Frames without a face, or with an angle past
// 90 degrees, are left out. Throws fxr::Error naming the input when no frame
// has a face.
PoseEstimates estimate_poses(const std::string& input, const Character& c, double focal);

// The bank's CSV: a yaw,pitch,roll header, then rows with two decimals.
std::string pose_bank_csv(const std::vector<render::Pose>& poses);

}  // namespace fxr::datagen
