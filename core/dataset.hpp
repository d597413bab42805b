#pragma once
// The synthetic dataset file (HDF5, readable with h5py). Layout, N samples,
// K blendshapes:
//   /landmarks                  float32 [N,68,2] aligned, 128x128 frame (landmark_source)
//   /landmarks_projected        float32 [N,68,2] exact mesh landmarks, same alignment
//   /image_landmarks            float32 [N,68,2] /landmarks before alignment (pixels)
//   /image_landmarks_projected  float32 [N,68,2]
//   /visible                    uint8   [N,68]   projected point visible from the camera
//   /weights                    float32 [N,K]
//   /pose                       float32 [N,3]    yaw, pitch, roll (degrees)
//   /face_box                   float32 [N,4]    left, top, right, bottom (pixels)
//   /attempts                   uint8   [N]      draws until the detector found the face
//   /identity                   uint32  [N]      identity block (new face every `every`)
//   /template                   float32 [68,2]   the alignment template
// Attributes: blendshape_names, landmark_source, face_box_source, character,
// config (the YAML used), config_dir, seed, format_version, image_size, align_size,
// first_sample, total_count, and numeric settings (identity_sigma, ...).
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace fxr {

inline constexpr int kDatasetFormatVersion = 1;

struct Dataset {
  size_t count = 0;  // samples in this file
  size_t targets = 0;
  std::vector<float> landmarks, landmarks_projected, image_landmarks, image_landmarks_projected;
  std::vector<uint8_t> visible;
  std::vector<float> weights, pose, face_box;
  std::vector<uint8_t> attempts;
  std::vector<uint32_t> identity;
  std::vector<float> template_points;  // 68*2

  std::vector<std::string> blendshape_names;
  std::string landmark_source, face_box_source, character, config;
  std::string config_dir;  // where the config's relative paths point
  uint64_t seed = 0, first_sample = 0, total_count = 0;
  int64_t image_size = 0, align_size = 128;
  std::map<std::string, double> settings;  // numeric config recorded for analysis

  void resize(size_t n, size_t k);
  // Appends another dataset's samples (same targets); used by merge.
  void append(const Dataset& other);
};

// Atomic (temp + rename); the same Dataset always gives the same bytes.
void write_dataset(const Dataset& d, const std::filesystem::path& path);
// Throws fxr::Error naming the file when it is not an fxr dataset.
Dataset read_dataset(const std::filesystem::path& path);

}  // namespace fxr
