#include "retarget/eyes.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace fxr::retarget {
namespace {

using face::Vec2;

// iBUG indices of one eye, in polygon order: outer corner, two upper lid
// points, inner corner, two lower lid points (the right eye starts at its
// outer corner 36, the left at its inner corner 42, so both are remapped).
struct EyeIndices {
  int outer, upper_outer, upper_inner, inner, lower_inner, lower_outer;
};
EyeIndices eye_indices(Side side) {
  if (side == kRight) return {36, 37, 38, 39, 40, 41};
  return {45, 44, 43, 42, 47, 46};
}

std::array<Vec2, 6> polygon(const face::Points68& p, Side side) {
  const EyeIndices e = eye_indices(side);
  return {p[e.outer], p[e.upper_outer], p[e.upper_inner], p[e.inner], p[e.lower_inner], p[e.lower_outer]};
}

bool inside(const std::array<Vec2, 6>& poly, float x, float y) {
  bool in = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Vec2 &a = poly[i], &b = poly[j];
    if ((a.y() > y) != (b.y() > y) && x < (b.x() - a.x()) * (y - a.y()) / (b.y() - a.y()) + a.x()) in = !in;
  }
  return in;
}

// Bilinear grey value (0-255) at a sub-pixel position, clamped to the image.
float grey_at(const Image& img, float x, float y) {
  x = std::clamp(x, 0.0f, static_cast<float>(img.width - 1));
  y = std::clamp(y, 0.0f, static_cast<float>(img.height - 1));
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, img.width - 1), y1 = std::min(y0 + 1, img.height - 1);
  const float fx = x - static_cast<float>(x0), fy = y - static_cast<float>(y0);
  auto g = [&img](int px, int py) {
    const uint8_t* c = img.at(px, py);
    return 0.299f * c[0] + 0.587f * c[1] + 0.114f * c[2];
  };
  return (1 - fy) * ((1 - fx) * g(x0, y0) + fx * g(x1, y0)) + fy * ((1 - fx) * g(x0, y1) + fx * g(x1, y1));
}

}  // namespace

double eye_openness(const face::Points68& p, Side side) {
  const EyeIndices e = eye_indices(side);
  const double width = (p[e.outer] - p[e.inner]).norm();
  if (width <= 0) return 0;
  const double lids = (p[e.upper_outer] - p[e.lower_outer]).norm() + (p[e.upper_inner] - p[e.lower_inner]).norm();
  return 0.5 * lids / width;
}

double BlinkCalibrator::update(double o) {
  if (n_open_ == 0) {
    open_ = o;
    n_open_ = 1;
  } else if (std::abs(o - open_) <= std::abs(o - closed_)) {
    n_open_ = std::min(n_open_ + 1, o_.window);
    open_ += (o - open_) / n_open_;
  } else {
    n_closed_ = std::min(n_closed_ + 1, o_.window);
    closed_ += (o - closed_) / n_closed_;
  }
  // Until the actor has blinked, the closed centre is a prior that follows
  // the open one (a face that never blinks still needs a range).
  if (n_closed_ == 0) closed_ = o_.closed_prior * open_;
  const double range = open_ - std::min(closed_, o_.max_closed * open_);
  if (range <= 1e-9) return 0;
  const double b = std::clamp((open_ - o) / range, 0.0, 1.0);
  return std::clamp((b - o_.low_edge) / (1 - o_.low_edge), 0.0, 1.0);
}

std::optional<Vec2> locate_iris(const Image& img, const face::Points68& p, Side side) {
  const std::array<Vec2, 6> eye = polygon(p, side);
  const float width = (eye[0] - eye[3]).norm();
  // Too small to resolve, or shut (the lid, not an iris, would be found).
  if (width < 6 || img.width < 2 || img.height < 2 || eye_openness(p, side) < 0.08) return std::nullopt;
  // Search a crop around the eye resampled to a fixed width, so the cost and
  // the gradient scale are the same for every face size.
  constexpr int kCropWidth = 40;
  Eigen::AlignedBox2f box;
  for (const Vec2& q : eye) box.extend(q);
  const float margin = 0.15f * width;
  const Vec2 origin = box.min() - Vec2(margin, margin);
  const float step = (box.sizes().x() + 2 * margin) / kCropWidth;
  const int cw = kCropWidth, ch = std::max(3, static_cast<int>(std::ceil((box.sizes().y() + 2 * margin) / step)));
  std::array<Vec2, 6> poly;
  for (size_t i = 0; i < 6; ++i) poly[i] = (eye[i] - origin) / step;
  std::vector<float> grey(size_t(cw) * size_t(ch));
  for (int y = 0; y < ch; ++y) {
    for (int x = 0; x < cw; ++x) {
      grey[size_t(y) * size_t(cw) + size_t(x)] = grey_at(img, origin.x() + step * float(x), origin.y() + step * float(y));
    }
  }
  // Gradients inside the eye (lid and skin edges outside it would pull the centre).
  struct Grad {
    float x, y, gx, gy;
  };
  std::vector<Grad> grads;
  std::vector<float> mags;
  for (int y = 1; y + 1 < ch; ++y) {
    for (int x = 1; x + 1 < cw; ++x) {
      if (!inside(poly, float(x), float(y))) continue;
      const size_t i = size_t(y) * size_t(cw) + size_t(x);
      const float gx = 0.5f * (grey[i + 1] - grey[i - 1]), gy = 0.5f * (grey[i + size_t(cw)] - grey[i - size_t(cw)]);
      grads.push_back({float(x), float(y), gx, gy});
      mags.push_back(std::hypot(gx, gy));
    }
  }
  if (grads.size() < 8) return std::nullopt;
  // Timm & Barth's dynamic threshold: mean + 0.3 standard deviations.
  double mean = 0, sq = 0;
  for (float m : mags) mean += static_cast<double>(m);
  mean /= static_cast<double>(mags.size());
  for (float m : mags) sq += (static_cast<double>(m) - mean) * (static_cast<double>(m) - mean);
  const auto threshold = static_cast<float>(mean + 0.3 * std::sqrt(sq / static_cast<double>(mags.size())));
  std::vector<Grad> strong;
  for (size_t i = 0; i < grads.size(); ++i) {
    if (mags[i] > threshold && mags[i] > 1e-3f) {
      strong.push_back({grads[i].x, grads[i].y, grads[i].gx / mags[i], grads[i].gy / mags[i]});
    }
  }
  if (strong.empty()) return std::nullopt;
  std::vector<float> score(grey.size(), -1.0f);
  size_t best = 0;
  for (int y = 1; y + 1 < ch; ++y) {
    for (int x = 1; x + 1 < cw; ++x) {
      if (!inside(poly, float(x), float(y))) continue;
      float s = 0;
      for (const Grad& g : strong) {
        const float dx = g.x - float(x), dy = g.y - float(y);
        const float d = std::hypot(dx, dy);
        if (d < 1e-3f) continue;
        // From a dark centre outwards the gradient points away: only positive dots count.
        const float dot = (dx * g.gx + dy * g.gy) / d;
        if (dot > 0) s += dot * dot;
      }
      const size_t i = size_t(y) * size_t(cw) + size_t(x);
      score[i] = s * (255.0f - grey[i]);
      if (score[i] > score[best]) best = i;
    }
  }
  if (score[best] <= 0) return std::nullopt;
  // Sub-pixel: the score-weighted centroid of the 3x3 neighbourhood above its
  // lowest value.
  const int bx = static_cast<int>(best % size_t(cw)), by = static_cast<int>(best / size_t(cw));
  float lo = score[best];
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) lo = std::min(lo, std::max(0.0f, score[size_t(by + dy) * size_t(cw) + size_t(bx + dx)]));
  float sw = 0, sx = 0, sy = 0;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const float w = std::max(0.0f, score[size_t(by + dy) * size_t(cw) + size_t(bx + dx)]) - lo;
      sw += w;
      sx += w * float(bx + dx);
      sy += w * float(by + dy);
    }
  }
  const Vec2 c = sw > 0 ? Vec2(sx / sw, sy / sw) : Vec2(float(bx), float(by));
  return origin + step * c;
}

GazeOffset gaze_offset(const face::Points68& p, Side side, const Vec2& iris) {
  const EyeIndices e = eye_indices(side);
  const Eigen::Vector2d outer = p[e.outer].cast<double>(), inner = p[e.inner].cast<double>();
  const double width = (outer - inner).norm();
  if (width <= 0) return {};
  const Eigen::Vector2d u = (outer - inner) / width, mid = 0.5 * (outer + inner);
  // "Up" is the face's, not the image's: from the nose tip to the bridge,
  // made perpendicular to the corner line.
  Eigen::Vector2d up = (p[27] - p[30]).cast<double>();
  up -= up.dot(u) * u;
  if (up.norm() < 1e-9) up = Eigen::Vector2d(u.y(), -u.x());
  up.normalize();
  const Eigen::Vector2d d = iris.cast<double>() - mid;
  return {d.dot(u) / width, d.dot(up) / width};
}

GazeCalibrator::GazeCalibrator(const Options& o) : o_(o) {
  h_.bins.assign(400, 0);
  v_.bins.assign(400, 0);
}

// Median by histogram over [-1, 1) in steps of 0.005: constant memory, and
// deterministic.
void GazeCalibrator::Median::add(double v) {
  const auto n = static_cast<int>(bins.size());
  const int i = std::clamp(static_cast<int>(std::floor((v + 1.0) * n / 2.0)), 0, n - 1);
  ++bins[size_t(i)];
  ++count;
}

double GazeCalibrator::Median::value() const {
  if (count == 0) return 0;
  const auto n = static_cast<int>(bins.size());
  int seen = 0;
  for (int i = 0; i < n; ++i) {
    seen += bins[size_t(i)];
    if (2 * seen >= count) return (i + 0.5) * 2.0 / n - 1.0;
  }
  return 0;
}

GazeWeights GazeCalibrator::update(const GazeOffset& g, double blink) {
  if (o_.calibrate && blink < 0.3) {
    h_.add(g.horizontal);
    v_.add(g.vertical);
  }
  const double dh = g.horizontal - (o_.calibrate ? h_.value() : 0.0);
  const double dv = g.vertical - (o_.calibrate ? v_.value() : 0.0);
  const double keep = std::clamp(1.0 - blink / 0.5, 0.0, 1.0);
  auto w = [keep](double x, double range) { return static_cast<float>(keep * std::clamp(x / range, 0.0, 1.0)); };
  return {w(-dh, o_.horizontal_range), w(dh, o_.horizontal_range), w(dv, o_.vertical_range), w(-dv, o_.vertical_range)};
}

}  // namespace fxr::retarget
