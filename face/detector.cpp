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

std::optional<FaceBox> FaceDetector::detect(const Image& img, int upsample) const {
  std::vector<dlib::rect_detection> dets;
  if (upsample == 0) {
    impl_->detector(RgbView{&img}, dets, 0.0);
  } else {
    dlib::array2d<dlib::rgb_pixel> big;
    dlib::assign_image(big, RgbView{&img});
    for (int i = 0; i < upsample; ++i) dlib::pyramid_up(big);
    impl_->detector(big, dets, 0.0);
    const double f = std::pow(2.0, -upsample);
    for (auto& d : dets) {
      d.rect = dlib::rectangle(static_cast<long>(d.rect.left() * f), static_cast<long>(d.rect.top() * f),
                               static_cast<long>(d.rect.right() * f), static_cast<long>(d.rect.bottom() * f));
    }
  }
  if (dets.empty()) return std::nullopt;
  const auto best = std::max_element(dets.begin(), dets.end(),
                                     [](const auto& a, const auto& b) { return a.detection_confidence < b.detection_confidence; });
  return FaceBox{static_cast<float>(best->rect.left()), static_cast<float>(best->rect.top()),
                 static_cast<float>(best->rect.right()), static_cast<float>(best->rect.bottom()),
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
