#include "face/detector.hpp"

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>

#include "core/error.hpp"

// dlib's generic image interface over fxr::Image (read-only, no copy).
namespace fxr::face {
struct RgbView {
  const Image* img;
};
inline long num_rows(const RgbView& v) { return v.img->height; }
inline long num_columns(const RgbView& v) { return v.img->width; }
inline const void* image_data(const RgbView& v) { return v.img->rgb.data(); }
inline long width_step(const RgbView& v) { return v.img->width * 3; }
}  // namespace fxr::face

namespace dlib {
template <>
struct image_traits<fxr::face::RgbView> {
  typedef rgb_pixel pixel_type;
};
}  // namespace dlib

namespace fxr::face {

struct FaceDetector::Impl {
  dlib::frontal_face_detector detector = dlib::get_frontal_face_detector();
};

FaceDetector::FaceDetector() : impl_(std::make_unique<Impl>()) {}
FaceDetector::~FaceDetector() = default;
FaceDetector::FaceDetector(FaceDetector&&) noexcept = default;

std::optional<FaceBox> FaceDetector::detect(const Image& img, double scale) const {
  std::vector<dlib::rect_detection> dets;
  if (scale == 1.0) {
    impl_->detector(RgbView{&img}, dets, 0.0);
  } else {
    dlib::array2d<dlib::rgb_pixel> resized(std::lround(img.height * scale), std::lround(img.width * scale));
    dlib::resize_image(RgbView{&img}, resized);
    impl_->detector(resized, dets, 0.0);
  }
  if (dets.empty()) return std::nullopt;
  const auto best = std::max_element(dets.begin(), dets.end(),
                                     [](const auto& a, const auto& b) { return a.detection_confidence < b.detection_confidence; });
  const auto f = static_cast<float>(1.0 / scale);
  return FaceBox{f * static_cast<float>(best->rect.left()), f * static_cast<float>(best->rect.top()),
                 f * static_cast<float>(best->rect.right()), f * static_cast<float>(best->rect.bottom()),
                 best->detection_confidence};
}

struct LandmarkPredictor::Impl {
  dlib::shape_predictor predictor;
};

LandmarkPredictor::LandmarkPredictor(const std::filesystem::path& model) : impl_(std::make_unique<Impl>()) {
  if (!std::filesystem::is_regular_file(model)) {
    throw Error(model.string() + ": no such landmark model (install libdlib-data)");
  }
  try {
    dlib::deserialize(model.string()) >> impl_->predictor;
  } catch (const std::exception& e) {
    throw Error(model.string() + ": not a dlib shape predictor (" + e.what() + ")");
  }
  if (impl_->predictor.num_parts() != kNumLandmarks) {
    throw Error(model.string() + ": predicts " + std::to_string(impl_->predictor.num_parts()) +
                " points, fxr needs 68");
  }
}

LandmarkPredictor::~LandmarkPredictor() = default;

Points68 LandmarkPredictor::predict(const Image& img, const FaceBox& b) const {
  const dlib::rectangle rect(std::lround(b.left), std::lround(b.top), std::lround(b.right), std::lround(b.bottom));
  const dlib::full_object_detection shape = impl_->predictor(RgbView{&img}, rect);
  Points68 out{};
  for (unsigned i = 0; i < kNumLandmarks; ++i) {
    out[i] = Vec2(static_cast<float>(shape.part(i).x()), static_cast<float>(shape.part(i).y()));
  }
  return out;
}

}  // namespace fxr::face
