#include "face/detector.hpp"

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>

#include <algorithm>
#include <fstream>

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

std::vector<FaceBox> FaceDetector::detect_all(const Image& img, double scale) const {
  std::vector<dlib::rect_detection> dets;
  if (scale == 1.0) {
    impl_->detector(RgbView{&img}, dets, 0.0);
  } else {
    dlib::array2d<dlib::rgb_pixel> resized(std::lround(img.height * scale), std::lround(img.width * scale));
    dlib::resize_image(RgbView{&img}, resized);
    impl_->detector(resized, dets, 0.0);
  }
  const auto f = static_cast<float>(1.0 / scale);
  std::vector<FaceBox> boxes;
  for (const auto& d : dets) {
    boxes.push_back({f * static_cast<float>(d.rect.left()), f * static_cast<float>(d.rect.top()),
                     f * static_cast<float>(d.rect.right()), f * static_cast<float>(d.rect.bottom()),
                     d.detection_confidence});
  }
  // Most confident first; ties (equal scores) keep dlib's order.
  std::stable_sort(boxes.begin(), boxes.end(), [](const FaceBox& a, const FaceBox& b) { return a.score > b.score; });
  return boxes;
}

std::optional<FaceBox> FaceDetector::detect(const Image& img, double scale) const {
  const std::vector<FaceBox> all = detect_all(img, scale);
  if (all.empty()) return std::nullopt;
  return all.front();
}

// dlib's shape_predictor (its cascade of regression-tree forests, read from
// the same file) without its last step: dlib rounds the 68 points to whole
// pixels (full_object_detection holds integer points), which on a face 150
// px wide is ~0.2 px of noise in the network's 128 frame, the size of many
// expressions' motion. The cascade is dlib's own code (impl::); only the
// conversion keeps the fractions.
struct LandmarkPredictor::Impl {
  dlib::matrix<float, 0, 1> initial_shape;
  std::vector<std::vector<dlib::impl::regression_tree>> forests;
  std::vector<std::vector<unsigned long>> anchor_idx;
  std::vector<std::vector<dlib::vector<float, 2>>> deltas;
  unsigned long num_parts() const { return initial_shape.size() / 2; }
};

LandmarkPredictor::LandmarkPredictor(const std::filesystem::path& model) : impl_(std::make_unique<Impl>()) {
  if (!std::filesystem::is_regular_file(model)) {
    throw Error(model.string() + ": no such landmark model (install libdlib-data)");
  }
  try {
    // dlib::shape_predictor's serialisation, version 1, field by field.
    std::ifstream in(model, std::ios::binary);
    int version = 0;
    dlib::deserialize(version, in);
    if (version != 1) throw dlib::serialization_error("unexpected shape_predictor version " + std::to_string(version));
    dlib::deserialize(impl_->initial_shape, in);
    dlib::deserialize(impl_->forests, in);
    dlib::deserialize(impl_->anchor_idx, in);
    dlib::deserialize(impl_->deltas, in);
    if (impl_->forests.size() != impl_->anchor_idx.size() || impl_->forests.size() != impl_->deltas.size()) {
      throw dlib::serialization_error("cascade sizes differ");
    }
  } catch (const std::exception& e) {
    throw Error(model.string() + ": not a dlib shape predictor (" + e.what() + ")");
  }
  if (impl_->num_parts() != kNumLandmarks) {
    throw Error(model.string() + ": predicts " + std::to_string(impl_->num_parts()) + " points, fxr needs 68");
  }
}

LandmarkPredictor::~LandmarkPredictor() = default;

Points68 LandmarkPredictor::predict(const Image& img, const FaceBox& b) const {
  const dlib::rectangle rect(std::lround(b.left), std::lround(b.top), std::lround(b.right), std::lround(b.bottom));
  const Impl& m = *impl_;
  // dlib::shape_predictor::operator(), as in dlib 19.24.
  dlib::matrix<float, 0, 1> shape = m.initial_shape;
  std::vector<float> features;
  for (size_t level = 0; level < m.forests.size(); ++level) {
    dlib::impl::extract_feature_pixel_values(RgbView{&img}, rect, shape, m.initial_shape, m.anchor_idx[level],
                                             m.deltas[level], features);
    unsigned long leaf = 0;
    for (const auto& tree : m.forests[level]) shape += tree(features, leaf);
  }
  const dlib::point_transform_affine to_image = dlib::impl::unnormalizing_tform(rect);
  Points68 out{};
  for (unsigned i = 0; i < kNumLandmarks; ++i) {
    const dlib::dpoint p = to_image(dlib::impl::location(shape, i));
    out[i] = Vec2(static_cast<float>(p.x()), static_cast<float>(p.y()));
  }
  return out;
}

}  // namespace fxr::face
