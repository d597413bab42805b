#include "retarget/eyes.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include "face/crops.hpp"

namespace fxr::retarget {
namespace {

using face::Vec2;

constexpr double kRad = std::numbers::pi / 180.0;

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


// One eye's frame, what the lids and the gaze are measured in: the inner
// corner, the corners' midpoint, their distance, the unit corner line `u`
// (inner to outer) and the face's "up", not the image's: from the nose tip to
// the bridge, made perpendicular to `u` (so roll does not matter). width 0
// where the corners coincide.
struct EyeFrame {
  Eigen::Vector2d inner, mid, u, up;
  double width = 0;
};
EyeFrame eye_frame(const face::Points68& p, Side side) {
  const EyeIndices e = eye_indices(side);
  EyeFrame f;
  const Eigen::Vector2d outer = p[e.outer].cast<double>();
  f.inner = p[e.inner].cast<double>();
  f.width = (outer - f.inner).norm();
  if (f.width <= 0) return f;
  f.mid = 0.5 * (outer + f.inner);
  f.u = (outer - f.inner) / f.width;
  f.up = (p[27] - p[30]).cast<double>();
  f.up -= f.up.dot(f.u) * f.u;
  if (f.up.norm() < 1e-9) f.up = Eigen::Vector2d(f.u.y(), -f.u.x());
  f.up.normalize();
  return f;
}

}  // namespace

void HistogramMedian::add(double v) {
  const auto n = static_cast<int>(bins_.size());
  const int i = std::clamp(static_cast<int>(std::floor((v - lo_) * n / (hi_ - lo_))), 0, n - 1);
  ++bins_[size_t(i)];
  ++count_;
}

double HistogramMedian::value() const {
  if (count_ == 0) return 0;
  const auto n = static_cast<int>(bins_.size());
  int seen = 0;
  for (int i = 0; i < n; ++i) {
    seen += bins_[size_t(i)];
    if (2 * seen >= count_) return lo_ + (i + 0.5) * (hi_ - lo_) / n;
  }
  return 0;
}

LidHeights lid_heights(const face::Points68& p, Side side) {
  const EyeIndices e = eye_indices(side);
  const EyeFrame f = eye_frame(p, side);
  if (f.width <= 0) return {};
  auto height = [&](int a, int b) {
    return 0.5 * ((p[a].cast<double>() - f.inner).dot(f.up) + (p[b].cast<double>() - f.inner).dot(f.up)) / f.width;
  };
  return {height(e.upper_outer, e.upper_inner), -height(e.lower_outer, e.lower_inner)};
}

LidCalibrator::Reading LidCalibrator::update(const LidHeights& lids, double pitch_deg, double look_up) {
  if (!o_.enabled) return {};
  const double pitch = std::sin(pitch_deg * kRad);
  const double lower = lids.lower + o_.pitch_lower * pitch, upper = lids.upper - o_.pitch_upper * pitch;
  const bool learnt = upper_.count() > 0;
  const double upper_rest = learnt ? upper_.value() : upper;
  if (!learnt || upper >= o_.gate_high * upper_rest) {
    upper_.add(upper);
    lower_.add(lower);
  }
  if (upper_rest <= 0) return {};
  auto ramp = [](double rise, double dead, double full) {
    return full > dead ? std::clamp((rise - dead) / (full - dead), 0.0, 1.0) : 0.0;
  };
  const double gate = std::clamp((upper / upper_rest - o_.gate_low) / (o_.gate_high - o_.gate_low), 0.0, 1.0);
  Reading r;
  r.squint = gate * ramp(lower_.value() - lower - o_.look_up_lower * look_up, o_.dead_lower, o_.full_squint);
  r.wide = ramp(upper - upper_rest - o_.look_up_upper * look_up, o_.dead_upper, o_.full_wide);
  r.closure = r.squint * o_.full_squint;  // as far as the avatar's lower lid rises
  return r;
}

double eye_openness(const face::Points68& p, Side side) {
  const EyeIndices e = eye_indices(side);
  const double width = (p[e.outer] - p[e.inner]).norm();
  if (width <= 0) return 0;
  const double lids = (p[e.upper_outer] - p[e.lower_outer]).norm() + (p[e.upper_inner] - p[e.lower_inner]).norm();
  return 0.5 * lids / width;
}

namespace {
// 0 at `open`, 1 at `closed`, the low edge cut off.
double blink_between(double o, double open, double closed, double low_edge) {
  const double range = open - closed;
  if (range <= 1e-9) return 0;
  const double b = std::clamp((open - o) / range, 0.0, 1.0);
  return std::clamp((b - low_edge) / (1 - low_edge), 0.0, 1.0);
}
}  // namespace

double BlinkCalibrator::from_priors(double openness, const Options& o) {
  return blink_between(openness, o.prior_open, o.prior_closed, o.low_edge);
}

double BlinkCalibrator::update(double o) {
  if (n_open_ == 0) {
    open_ = o;
    n_open_ = 1;
  } else if (std::abs(o - open_) <= std::abs(o - closed_)) {
    n_open_ = std::min(n_open_ + 1, o_.window);
    const bool wide = n_open_ >= o_.settle && o > (1 + o_.wide) * open_;
    open_ += (o - open_) / (wide ? o_.window : n_open_);
  } else {
    n_closed_ = std::min(n_closed_ + 1, o_.window);
    closed_ += (o - closed_) / n_closed_;
  }
  // Until the actor has blinked, the closed centre is a prior that follows
  // the open one (a face that never blinks still needs a range).
  if (n_closed_ == 0) closed_ = o_.closed_prior * open_;
  return blink_between(o, open_, std::min(closed_, o_.max_closed * open_), o_.low_edge);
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
      grey[size_t(y) * size_t(cw) + size_t(x)] = face::grey_at(img, origin.x() + step * float(x), origin.y() + step * float(y));
    }
  }
  // The eye's inside, its polygon pulled 15% towards its centre: the lash
  // line and a made-up lid are as dark as the iris and sit on the polygon.
  Vec2 centre = Vec2::Zero();
  for (const Vec2& q : poly) centre += q / 6.0f;
  std::array<Vec2, 6> inner;
  for (size_t i = 0; i < 6; ++i) inner[i] = centre + 0.85f * (poly[i] - centre);
  std::vector<uint8_t> mask(grey.size(), 0);
  size_t inside_count = 0;
  for (int y = 0; y < ch; ++y) {
    for (int x = 0; x < cw; ++x) {
      if (inside(inner, float(x), float(y))) {
        mask[size_t(y) * size_t(cw) + size_t(x)] = 1;
        ++inside_count;
      }
    }
  }
  if (inside_count < 12) return std::nullopt;
  // The iris is a dark disc (radius ~0.2 corner distances) on a bright
  // sclera: the centre whose visible disc is darkest against the ring
  // around it. Only inside pixels count, so a disc half under a lid still
  // scores on what shows.
  const float eye_w = (poly[0] - poly[3]).norm();
  const float r = 0.2f * eye_w, r2 = r * r, ring2 = (1.6f * r) * (1.6f * r);
  const int reach = static_cast<int>(std::ceil(1.6f * r));
  // A centre within 0.35 corner distances of the mid-point along the corner
  // line (a full look sideways is ~0.2): the lashes meet at the corners, and
  // a narrowed eye (a look down) would otherwise find them there.
  const Vec2 mid = 0.5f * (poly[0] + poly[3]), axis = (poly[0] - poly[3]) / eye_w;
  std::vector<float> score(grey.size(), -1e9f);
  float best_score = -1e9f;
  int bx = -1, by = -1;
  for (int y = 0; y < ch; ++y) {
    for (int x = 0; x < cw; ++x) {
      if (!mask[size_t(y) * size_t(cw) + size_t(x)]) continue;
      if (std::abs((Vec2(float(x), float(y)) - mid).dot(axis)) > 0.35f * eye_w) continue;
      double disc = 0, ring = 0;
      int nd = 0, nr = 0;
      for (int dy = -reach; dy <= reach; ++dy) {
        const int yy = y + dy;
        if (yy < 0 || yy >= ch) continue;
        for (int dx = -reach; dx <= reach; ++dx) {
          const int xx = x + dx;
          if (xx < 0 || xx >= cw) continue;
          const size_t i = size_t(yy) * size_t(cw) + size_t(xx);
          if (!mask[i]) continue;
          const auto d2 = static_cast<float>(dx * dx + dy * dy);
          const double dark = 255.0 - static_cast<double>(grey[i]);
          if (d2 <= r2) {
            disc += dark;
            ++nd;
          } else if (d2 <= ring2) {
            ring += dark;
            ++nr;
          }
        }
      }
      // At least a quarter of the disc must show.
      if (static_cast<float>(nd) < 0.25f * 3.14159f * r2) continue;
      const size_t i = size_t(y) * size_t(cw) + size_t(x);
      score[i] = static_cast<float>(disc / nd - (nr > 0 ? ring / nr : 0.0));
      if (score[i] > best_score) {
        best_score = score[i];
        bx = x;
        by = y;
      }
    }
  }
  if (bx < 0 || best_score <= 0) return std::nullopt;
  // Sub-pixel: the vertex of the parabola through the best score and its
  // neighbours, per axis (where both neighbours were scored).
  auto vertex = [&](int dx, int dy) {
    const int x0 = bx - dx, y0 = by - dy, x1 = bx + dx, y1 = by + dy;
    if (x0 < 0 || y0 < 0 || x1 >= cw || y1 >= ch) return 0.0f;
    const float a = score[size_t(y0) * size_t(cw) + size_t(x0)], c = score[size_t(y1) * size_t(cw) + size_t(x1)];
    if (a < -1e8f || c < -1e8f) return 0.0f;
    const float curvature = a - 2 * best_score + c;
    return curvature < 0 ? std::clamp(0.5f * (a - c) / curvature, -0.5f, 0.5f) : 0.0f;
  };
  const Vec2 c(float(bx) + vertex(1, 0), float(by) + vertex(0, 1));
  return origin + step * c;
}

GazeOffset gaze_offset(const face::Points68& p, Side side, const Vec2& iris) {
  const EyeFrame f = eye_frame(p, side);
  if (f.width <= 0) return {};
  const Eigen::Vector2d d = iris.cast<double>() - f.mid;
  return {d.dot(f.u) / f.width, d.dot(f.up) / f.width};
}

GazeOffset remove_parallax(const GazeOffset& g, Side side, const render::Pose& pose, const Parallax& p) {
  // yaw > 0 turns the face to the subject's left: the Left eye's outer corner
  // side (+horizontal), the Right eye's inner one.
  const double sign = side == kLeft ? 1.0 : -1.0;
  return {g.horizontal - sign * p.horizontal * std::sin(pose.yaw_deg * kRad),
          g.vertical - p.vertical * std::sin(pose.pitch_deg * kRad)};
}

GazeCalibrator::GazeCalibrator(const Options& o) : o_(o) {}

GazeWeights GazeCalibrator::update(const GazeOffset& g, double blink) {
  if (o_.calibrate && blink < 0.3) {
    h_.add(g.horizontal);
    v_.add(g.vertical);
  }
  return weights(g, blink);
}

GazeWeights GazeCalibrator::peek(const GazeOffset& g) const { return weights(g, 0.0); }

namespace {
// How much gaze a closing eye keeps: all when open, none from blink 0.5 on
// (the lid, not the iris, moves the measured centre then).
double gaze_kept(double blink) { return std::clamp(1.0 - blink / 0.5, 0.0, 1.0); }
}  // namespace

GazeWeights GazeCalibrator::weights(const GazeOffset& g, double blink) const {
  const double dh = g.horizontal - (o_.calibrate ? h_.value() : o_.zero.horizontal);
  const double dv = g.vertical - (o_.calibrate ? v_.value() : o_.zero.vertical);
  const double keep = gaze_kept(blink);
  auto w = [keep](double x, double range) { return static_cast<float>(keep * std::clamp(x / range, 0.0, 1.0)); };
  return {w(-dh, o_.in_range), w(dh, o_.out_range), w(dv, o_.up_range), w(-dv, o_.down_range)};
}

EyeModule::EyeModule(Side side, const Options& o)
    : side_(side), o_(o), blink_(o.blink), gaze_([&o] {
        GazeCalibrator::Options g = o.gaze;
        if (o.photo) g.calibrate = false;
        return g;
      }()),
      lids_([&o] {
        LidCalibrator::Options l = o.lids;
        if (o.photo) l.enabled = false;
        return l;
      }()) {}

EyeModule::Reading EyeModule::read(const Image& img, const face::Points68& p, const render::Pose& pose) {
  Reading r;
  r.openness = eye_openness(p, side_);
  if (o_.iris) {
    r.iris = locate_iris(img, p, side_);
    if (r.iris) r.offset = remove_parallax(gaze_offset(p, side_, *r.iris), side_, pose, o_.gaze.parallax);
  }
  // A look down explains a lid at most (1 - lid_follows_down) of the open
  // one: an eye shut further is a blink whatever its "iris" reads (trusted
  // fully from 0.55 of the open opening, not at all under 0.35).
  const double open = o_.photo || blink_.open_centre() <= 0 ? o_.blink.prior_open : blink_.open_centre();
  const double trust = std::clamp((r.openness / open - 0.35) / 0.2, 0.0, 1.0);
  // The look this frame's iris reads, before it is learnt: its down lowers
  // the upper lid, its up lifts both lids.
  const GazeWeights look_now = r.iris ? gaze_.peek(r.offset) : GazeWeights{};
  const auto down_now = static_cast<double>(look_now.down);
  double down = down_now;
  if (!o_.photo && o_.down_hold > 1) {
    if (downs_.size() == size_t(o_.down_hold)) downs_.erase(downs_.begin());
    downs_.push_back(down_now);
    down = downs_.size() < size_t(o_.down_hold) ? 0.0 : *std::min_element(downs_.begin(), downs_.end());
  }
  down *= trust;
  const LidCalibrator::Reading lids =
      lids_.update(lid_heights(p, side_), pose.pitch_deg, static_cast<double>(look_now.up));
  r.squint = lids.squint;
  r.wide = lids.wide;
  // The look explains a lowered lid, never a lid wider than this eye's open
  // centre: uncapped, an iris reading down on wide-open frames raised the
  // open centre, and an eye open as usual then read as half shut (cap13:
  // eyeBlink 0.25 / 0.36 on its rest frames). A squint's lower lid narrows
  // the eye too: the blink reads what the upper lid leaves (franck's laughs
  // read half a blink, 0.46, before).
  const double opening =
      std::min(r.openness / (1.0 - o_.blink.lid_follows_down * down), std::max(r.openness, open)) + lids.closure;
  r.blink = o_.photo ? BlinkCalibrator::from_priors(opening, o_.blink) : blink_.update(opening);
  // No iris (shut or tiny): looking ahead.
  if (r.iris) {
    r.gaze = gaze_.update(r.offset, r.blink);
    r.open_gaze = gaze_.peek(r.offset);
    r.keep = gaze_kept(r.blink);
    // The upper lid follows a look down (lid_follows_down): an eye as open as
    // its open centre or wider is not looking down, whatever its iris reads.
    // On real faces the iris finder reads lower as the eye opens wider (a
    // narrow eye's lash line sits inside the searched area and pulls the
    // disc up; a wide one's does not): without this, cap12's and cap13's
    // avatars looked down at every brow raise (eyeLookDown 0.23 / 0.18
    // there, r 0.79 / 0.77 with the raise).
    const double down_cap =
        std::clamp((1.0 - r.openness / open) / o_.blink.lid_follows_down, 0.0, 1.0) + o_.down_margin;
    r.open_gaze.down = std::min(r.open_gaze.down, static_cast<float>(down_cap));
    r.gaze.down = std::min(r.gaze.down, static_cast<float>(r.keep * down_cap));
  }
  return r;
}

void conjugate_gaze(std::array<EyeModule::Reading, 2>& eyes, const face::Points68& p) {
  // Towards the subject's left and up: the Left eye looks out, the Right in.
  double across = 0, up = 0, total = 0;
  std::array<std::optional<double>, 2> each;  // each eye's own reading across
  for (Side s : {kLeft, kRight}) {
    const EyeModule::Reading& e = eyes[size_t(s)];
    if (!e.iris) continue;
    const EyeIndices idx = eye_indices(s);
    const double w = static_cast<double>((p[idx.outer] - p[idx.inner]).norm()) * e.keep;
    const GazeWeights& g = e.open_gaze;
    each[size_t(s)] = static_cast<double>(s == kLeft ? g.out - g.in : g.in - g.out);
    across += w * *each[size_t(s)];
    up += w * static_cast<double>(g.up - g.down);
    total += w;
  }
  if (total <= 0) return;
  across /= total;
  up /= total;
  // Eyes this far apart across are not one gaze: one iris was found in the
  // wrong place (on the renders, a narrowed eye's outer corner, where the
  // lashes meet: 7 of 74 eyes looking ahead and down read -0.26 to -0.29
  // there while the other eye read 0). The median of the two and ahead is
  // taken: the reading nearer ahead, or ahead where they point apart.
  // An eye that does not count (keep 0) has no say.
  const bool both = each[kLeft] && each[kRight] && eyes[kLeft].keep > 0 && eyes[kRight].keep > 0;
  if (both && std::abs(*each[kLeft] - *each[kRight]) > kGazeDisagree) {
    const double a = *each[kLeft], b = *each[kRight];
    across = std::clamp(0.0, std::min(a, b), std::max(a, b));  // the median of a, b and 0
  }
  for (Side s : {kLeft, kRight}) {
    EyeModule::Reading& e = eyes[size_t(s)];
    const double outward = s == kLeft ? across : -across;
    const auto k = e.keep;
    e.gaze = {static_cast<float>(k * std::max(0.0, -outward)), static_cast<float>(k * std::max(0.0, outward)),
              static_cast<float>(k * std::max(0.0, up)), static_cast<float>(k * std::max(0.0, -up))};
  }
}

}  // namespace fxr::retarget
