#include "face/crops.hpp"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "core/error.hpp"
#include "core/text.hpp"

namespace fxr::face {
namespace {

constexpr const char* kNames[] = {"eye_right", "eye_left", "cheek_right", "cheek_left", "nose"};

Vec2 mean_of(const Points68& p, int lo, int hi) {
  Vec2 m = Vec2::Zero();
  for (int i = lo; i < hi; ++i) m += p[size_t(i)];
  return m / static_cast<float>(hi - lo);
}

float luma(const uint8_t* c) { return 0.299f * c[0] + 0.587f * c[1] + 0.114f * c[2]; }

// Bilinear at (x, y) clamped to a width x height image, its pixels' luma
// from lum(px, py): grey_at's, and the crops' window's.
template <class Lum>
float bilinear(int width, int height, float x, float y, const Lum& lum) {
  x = std::clamp(x, 0.0f, static_cast<float>(width - 1));
  y = std::clamp(y, 0.0f, static_cast<float>(height - 1));
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, width - 1), y1 = std::min(y0 + 1, height - 1);
  const float fx = x - static_cast<float>(x0), fy = y - static_cast<float>(y0);
  return (1 - fy) * ((1 - fx) * lum(x0, y0) + fx * lum(x1, y0)) + fy * ((1 - fx) * lum(x0, y1) + fx * lum(x1, y1));
}

}  // namespace

float grey_at(const Image& img, float x, float y) {
  return bilinear(img.width, img.height, x, y, [&](int px, int py) { return luma(img.at(px, py)); });
}

std::string crop_name(CropKind k) { return kNames[static_cast<int>(k)]; }

CropKind parse_crop_name(const std::string& name) {
  for (int k = 0; k < 5; ++k) {
    if (name == kNames[k]) return static_cast<CropKind>(k);
  }
  throw Error("crop '" + name + "': not one of eye_right, eye_left, cheek_right, cheek_left, nose");
}

std::vector<CropKind> parse_crop_list(const std::string& list) {
  std::vector<CropKind> out;
  if (list.empty() || list == "none") return out;
  auto add = [&](CropKind k) {
    if (std::find(out.begin(), out.end(), k) == out.end()) out.push_back(k);
  };
  for (const std::string& item : split_commas(list)) {
    if (item == "eyes") {
      add(CropKind::EyeRight);
      add(CropKind::EyeLeft);
    } else if (item == "cheeks") {
      add(CropKind::CheekRight);
      add(CropKind::CheekLeft);
    } else if (std::find(std::begin(kNames), std::end(kNames), item) != std::end(kNames)) {
      add(parse_crop_name(item));
    } else {
      throw Error("--crops: '" + item + "' is not one of eyes, cheeks, nose (or one side: eye_right, cheek_left, ...)");
    }
  }
  return out;
}

CropRegion crop_region(CropKind k, const AlignmentTemplate& t) {
  const Points68& p = t.points;
  const float eyes = eye_corner_distance(p);
  CropRegion r;
  switch (k) {
    case CropKind::EyeRight:
    case CropKind::EyeLeft: {
      const bool left = k == CropKind::EyeLeft;
      r.centre = mean_of(p, left ? 42 : 36, left ? 48 : 42);
      // An eye with its lids and the brow's lower edge: 1.6 eye widths.
      r.side = 1.6f * (p[left ? 45 : 39] - p[left ? 42 : 36]).norm();
      r.mirror = left;
      break;
    }
    case CropKind::CheekRight:
    case CropKind::CheekLeft: {
      // Centred between the jaw line (at the nostrils' height) and the
      // nostril, at the height between the lower lid and the mouth corner;
      // wide enough for the outline's bulge.
      const bool left = k == CropKind::CheekLeft;
      const Vec2 outline = 0.5f * (p[left ? 13 : 3] + p[left ? 14 : 2]), nostril = p[left ? 35 : 31];
      const Vec2 lid = mean_of(p, left ? 46 : 40, left ? 48 : 42), corner = p[left ? 54 : 48];
      r.centre = Vec2(0.5f * (outline.x() + nostril.x()), 0.5f * (lid.y() + corner.y()));
      r.side = 0.8f * eyes;
      r.mirror = left;
      break;
    }
    case CropKind::Nose:
      // Bridge to upper lip.
      r.centre = 0.5f * (p[28] + p[51]);
      r.side = 0.9f * eyes;
      break;
  }
  return r;
}

namespace {

// The luma of an image's window, computed once: cut_crop's bilinear samples
// read four luma values each, n^2 samples a crop pixel, so converting each
// pixel once was a fifth of what they cost. Sampling is grey_at's exactly
// (the same clamps, the same float expressions): the same crops.
class GreyWindow {
 public:
  // The pixels grey_at reads for any point in [x_lo, x_hi] x [y_lo, y_hi].
  GreyWindow(const Image& img, double x_lo, double y_lo, double x_hi, double y_hi)
      : width_(img.width), height_(img.height) {
    // Clamped before the cast: a degenerate alignment may put samples far off
    // the image (or at NaN: then the whole image).
    auto lo = [](double v, int size) {
      return std::isfinite(v) ? static_cast<int>(std::clamp(std::floor(v), 0.0, size - 1.0)) : 0;
    };
    auto hi = [](double v, int size) {
      return std::isfinite(v) ? static_cast<int>(std::clamp(std::ceil(v) + 1, 0.0, size - 1.0)) : size - 1;
    };
    x0_ = lo(x_lo, img.width), y0_ = lo(y_lo, img.height);
    const int x1 = hi(x_hi, img.width), y1 = hi(y_hi, img.height);
    w_ = x1 - x0_ + 1;
    luma_.resize(size_t(w_) * size_t(y1 - y0_ + 1));
    for (int y = y0_; y <= y1; ++y) {
      for (int x = x0_; x <= x1; ++x) {
        luma_[size_t(y - y0_) * size_t(w_) + size_t(x - x0_)] = luma(img.at(x, y));
      }
    }
  }
  float at(float x, float y) const {
    return bilinear(width_, height_, x, y,
                    [&](int px, int py) { return luma_[size_t(py - y0_) * size_t(w_) + size_t(px - x0_)]; });
  }

 private:
  int width_, height_;  // the image's: grey_at's clamps
  int x0_ = 0, y0_ = 0, w_ = 0;
  std::vector<float> luma_;
};

}  // namespace

void cut_crop(const Image& img, const Similarity& to_template, const CropRegion& region, int size, uint8_t* out) {
  // Template -> image: x = R^T (q - t) / s.
  const Eigen::Matrix2d back = to_template.rotation.transpose() / to_template.scale;
  const double side = static_cast<double>(region.side), step = side / size;  // template units a crop pixel
  const Eigen::Vector2d centre = region.centre.cast<double>();
  // Image pixels a crop pixel spans; that many samples a side, up to 8.
  const int n = std::clamp(static_cast<int>(std::ceil(step / to_template.scale)), 1, 8);
  const double mx = region.mirror ? -1.0 : 1.0;
  // A sample's template point less the translation, per column (u, i) and
  // per row (v, j): computed once, not per sample (the divisions were half
  // the cost), in the same expressions as before: the same crops.
  const auto count = size_t(size) * size_t(n);
  std::vector<double> col(count), row(count);
  for (int u = 0; u < size; ++u) {
    for (int i = 0; i < n; ++i) {
      const double d = (u + (i + 0.5) / n) * step - 0.5 * side;  // from the centre, either axis
      col[size_t(u) * size_t(n) + size_t(i)] = centre.x() + mx * d - to_template.translation.x();
      row[size_t(u) * size_t(n) + size_t(i)] = centre.y() + d - to_template.translation.y();
    }
  }
  auto sample_at = [&](size_t c, size_t r) {
    const Eigen::Vector2d x = back * Eigen::Vector2d(col[c], row[r]);
    return Eigen::Vector2f(static_cast<float>(x.x()), static_cast<float>(x.y()));
  };
  // The samples' extent: the map is affine, so the corner samples bound it.
  Eigen::AlignedBox2f extent;
  for (const size_t c : {size_t(0), count - 1}) {
    for (const size_t r : {size_t(0), count - 1}) extent.extend(sample_at(c, r));
  }
  const GreyWindow grey(img, extent.min().x(), extent.min().y(), extent.max().x(), extent.max().y());
  for (int v = 0; v < size; ++v) {
    for (int u = 0; u < size; ++u) {
      float sum = 0;
      for (int j = 0; j < n; ++j) {
        for (int i = 0; i < n; ++i) {
          const Eigen::Vector2f x = sample_at(size_t(u) * size_t(n) + size_t(i), size_t(v) * size_t(n) + size_t(j));
          sum += grey.at(x.x(), x.y());
        }
      }
      out[size_t(v) * size_t(size) + size_t(u)] =
          static_cast<uint8_t>(std::clamp(std::lround(sum / static_cast<float>(n * n)), 0L, 255L));
    }
  }
}

void standardise_crop(const uint8_t* crop, size_t n, float* out) {
  double mean = 0, sq = 0;
  for (size_t i = 0; i < n; ++i) mean += crop[i];
  mean /= static_cast<double>(n);
  for (size_t i = 0; i < n; ++i) sq += (crop[i] - mean) * (crop[i] - mean);
  const double sd = std::max(1.0, std::sqrt(sq / static_cast<double>(n)));
  for (size_t i = 0; i < n; ++i) out[i] = static_cast<float>((crop[i] - mean) / sd);
}

}  // namespace fxr::face
