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
//   /crops                      uint8   [N,C,S,S] grey image crops (datagen --crops; absent
//                                                 without), kinds in attribute crop_names
//   /template                   float32 [68,2]   the alignment template
// Attributes: blendshape_names, landmark_source, face_box_source, character,
// config (the YAML used), config_dir, seed, format_version, image_size, align_size,
// first_sample, total_count, and numeric settings (identity_sigma, ...).
// The first 512 bytes (an HDF5 user block, skipped by h5py and libhdf5) are
// fxr's seal: "fxr-hdf5-seal fnv1a64 <hash> bytes <n>" of the bytes after it.
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "core/landmarks.hpp"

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
  std::vector<uint8_t> crops;          // [N, crop_names.size(), crop_size, crop_size]
  std::vector<float> template_points;  // 68*2

  // The image crops' kinds (face/crops.hpp names, in /crops order) and side;
  // set before resize(). None: no /crops in the file.
  std::vector<std::string> crop_names;
  int64_t crop_size = 0;

  std::vector<std::string> blendshape_names;
  std::string landmark_source, face_box_source, character, config;
  std::string config_dir;  // where the config's relative paths point
  uint64_t seed = 0, first_sample = 0, total_count = 0;
  int64_t image_size = 0, align_size = 128;
  std::map<std::string, double> settings;  // numeric config recorded for analysis

  void resize(size_t n, size_t k);
  // Appends another dataset's samples (same targets); used by merge.
  void append(const Dataset& other);

  // Calls f(name, array, per_sample_shape) for every per-sample array, in file
  // order; the one list that resizing, merging, HDF5 and part files share.
  template <typename F>
  void for_each_field(F&& f) {
    members(targets, crop_shape(), [&](const char* name, auto m, const std::vector<size_t>& shape) { f(name, this->*m, shape); });
  }
  template <typename F>
  void for_each_field(F&& f) const {
    members(targets, crop_shape(), [&](const char* name, auto m, const std::vector<size_t>& shape) { f(name, this->*m, shape); });
  }
  // Calls f(dst_array, src_array, per_sample_shape) for each field of both.
  template <typename F>
  static void zip_fields(Dataset& dst, const Dataset& src, F&& f) {
    members(dst.targets, dst.crop_shape(), [&](const char*, auto m, const std::vector<size_t>& shape) { f(dst.*m, src.*m, shape); });
  }
  // [C, S, S] per sample (C = 0 without crops).
  std::vector<size_t> crop_shape() const {
    const auto s = static_cast<size_t>(crop_size);
    return {crop_names.size(), s, s};
  }

 private:
  template <typename F>
  static void members(size_t targets, const std::vector<size_t>& crops, F&& f) {
    f("landmarks", &Dataset::landmarks, {68, 2});
    f("landmarks_projected", &Dataset::landmarks_projected, {68, 2});
    f("image_landmarks", &Dataset::image_landmarks, {68, 2});
    f("image_landmarks_projected", &Dataset::image_landmarks_projected, {68, 2});
    f("visible", &Dataset::visible, {68});
    f("weights", &Dataset::weights, {targets});
    f("pose", &Dataset::pose, {3});
    f("face_box", &Dataset::face_box, {4});
    f("attempts", &Dataset::attempts, {});
    f("identity", &Dataset::identity, {});
    f("crops", &Dataset::crops, crops);
  }
};

// Samples per identity block: datagen draws a new identity every this many
// samples (the `identity_every` setting; 50 in files made before it was recorded).
inline size_t identity_block(const Dataset& d) {
  const auto it = d.settings.find("identity_every");
  return it != d.settings.end() && it->second >= 1 ? static_cast<size_t>(it->second) : 50;
}

// Landmark j of sample i in a [N,68,2] field (i = 0 for /template).
inline Eigen::Vector2f landmark(const std::vector<float>& field, size_t i, size_t j) {
  return {field[i * kLandmarkFloats + 2 * j], field[i * kLandmarkFloats + 2 * j + 1]};
}

// Values per sample of a field with this per-sample shape.
inline size_t per_sample(const std::vector<size_t>& shape) {
  size_t n = 1;
  for (size_t d : shape) n *= d;
  return n;
}

// Atomic (temp + rename); the same Dataset always gives the same bytes.
// Ensures: the file is sealed: its first 512 bytes (an HDF5 user block)
// hold the FNV-1a hash and size of the rest.
void write_dataset(const Dataset& d, const std::filesystem::path& path);
// Whether read_dataset checks a sealed file's bytes before libhdf5 reads them
// (Ignore: only for `fxr dataset rehash`, which accepts an edit in place).
enum class Seal { Check, Ignore };
// Throws fxr::Error naming the file when it is not an fxr dataset, or when
// its seal does not match its bytes (truncated, corrupt or edited in place).
// Unsealed files (older fxr, other writers) are read as they are.
Dataset read_dataset(const std::filesystem::path& path, Seal seal = Seal::Check);

// Predicted weights for samples of a dataset (`fxr predict`): /weights [N,K]
// predicted, /truth [N,K] the dataset's, /index uint32 [N] sample indices;
// attributes blendshape_names, model, data. Atomic and sealed.
void write_predictions(const std::filesystem::path& path, const std::vector<std::string>& names,
                       const std::vector<float>& predicted, const std::vector<float>& truth,
                       const std::vector<uint32_t>& index, const std::string& model, const std::string& data);

}  // namespace fxr
