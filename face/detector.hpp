#pragma once
// dlib's HOG frontal face detector and 68-point shape predictor (iBUG 300-W
// model from Debian's libdlib-data). dlib stays inside detector.cpp.
#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include "core/image.hpp"
#include "face/align.hpp"

namespace fxr::face {

inline constexpr const char* kDefaultPredictor = "/usr/share/dlib/shape_predictor_68_face_landmarks.dat";

struct FaceBox {
  float left = 0, top = 0, right = 0, bottom = 0;  // pixels, inclusive
  double score = 0;  // detector confidence (0 for boxes not from the detector)
  float width() const { return right - left; }
};

// Not thread-safe (dlib keeps scratch buffers): one per thread.
class FaceDetector {
 public:
  FaceDetector();
  ~FaceDetector();
  FaceDetector(FaceDetector&&) noexcept;
  // The most confident face, or nullopt, in `img` pixels. `scale` resizes the
  // image first: < 1 saves time on large faces (the detector's window is 80
  // px), 2 finds faces under ~80 px. Requires: scale > 0.
  std::optional<FaceBox> detect(const Image& img, double scale = 1.0) const;
  // Every face found, most confident first (equal scores in dlib's order).
  std::vector<FaceBox> detect_all(const Image& img, double scale = 1.0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Thread-safe after construction (prediction is const).
class LandmarkPredictor {
 public:
  // Throws fxr::Error when `model` is missing, not a dlib shape predictor
  // (version 1), or predicts other than 68 points.
  explicit LandmarkPredictor(const std::filesystem::path& model = kDefaultPredictor);
  ~LandmarkPredictor();
  // `box` in `img` pixels -> 68 points in `img` pixels, with their fractions
  // (dlib's own predictor rounds them); points may fall outside the image.
  Points68 predict(const Image& img, const FaceBox& box) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fxr::face
