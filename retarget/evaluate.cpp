#include "retarget/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <string_view>
#include <utility>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "face/detector.hpp"
#include "render/face_renderer.hpp"
#include "train/metrics.hpp"
#include "train/trainer.hpp"

namespace fxr::retarget {
namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<long>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

double pearson(const std::vector<double>& x, const std::vector<double>& y) {
  const auto n = static_cast<double>(x.size());
  if (x.size() < 3) return std::nan("");
  double mx = 0, my = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    mx += x[i];
    my += y[i];
  }
  mx /= n;
  my /= n;
  double sxy = 0, sxx = 0, syy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : std::nan("");
}

// Brow height: mean distance of the brow points above the eye-corner line.
double brow_height(const face::Points68& p) {
  const Eigen::Vector2d a = p[36].cast<double>(), b = p[45].cast<double>();
  const double eyes = (b - a).norm();
  if (eyes <= 0) return 0;
  const Eigen::Vector2d u = (b - a) / eyes;
  double s = 0;
  for (int i = 17; i <= 26; ++i) {
    const Eigen::Vector2d d = p[size_t(i)].cast<double>() - a;
    s += std::abs(d.x() * u.y() - d.y() * u.x());
  }
  return s / (10 * eyes);
}

double mouth_width(const face::Points68& p) {
  const auto eyes = static_cast<double>(face::eye_corner_distance(p));
  return eyes > 0 ? static_cast<double>((p[54] - p[48]).norm()) / eyes : 0;
}

double std_dev(const std::vector<double>& v) {
  if (v.size() < 2) return 0;
  double m = 0, s = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<size_t>(pos);
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

// The least-squares slope of w on x times x's 1st-99th percentile range.
double amplitude(const std::vector<double>& w, const std::vector<double>& x) {
  if (w.size() != x.size() || x.size() < 3) return std::nan("");
  double mx = 0, mw = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    mx += x[i];
    mw += w[i];
  }
  mx /= static_cast<double>(x.size());
  mw /= static_cast<double>(x.size());
  double sxw = 0, sxx = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sxw += (x[i] - mx) * (w[i] - mw);
    sxx += (x[i] - mx) * (x[i] - mx);
  }
  if (!(sxx > 0)) return std::nan("");
  return sxw / sxx * (percentile(x, 0.99) - percentile(x, 0.01));
}

// The mean weight of the named targets in a frame; NaN when one is missing.
struct TargetMean {
  std::vector<size_t> index;
  bool ok = false;
  TargetMean(const std::vector<std::string>& names, std::initializer_list<const char*> wanted) {
    ok = true;
    for (const char* w : wanted) {
      const auto i = index_of(names, w);
      if (!i) ok = false;
      else index.push_back(*i);
    }
  }
  double operator()(const std::vector<float>& w) const {
    double s = 0;
    for (size_t i : index) s += static_cast<double>(w[i]);
    return s / static_cast<double>(std::max<size_t>(1, index.size()));
  }
};

double lid_opening(const face::Points68& p) {
  return 0.5 * (eye_openness(p, Side::kLeft) + eye_openness(p, Side::kRight));
}

// Per frame with a face, the geometric signals (relative to the actor's
// rest) and the weights that should follow them; a weight's vector is empty
// when the model lacks its targets.
struct Signals {
  std::vector<double> time, gap, width, brow_h, closure;
  std::vector<double> jaw_w, smile_w, brow_w, blink_w, wide_smile;
  // The brows on the frames whose lids are open (the opening at least
  // kShutLid of its rest): a closing lid drags dlib's brow points up with it
  // (franck: 0.028 eye widths at his blinks), so on shut frames the brow
  // height reads a raise the face does not make.
  std::vector<double> brow_w_open, brow_h_open;
  double lid0 = 0;  // the rest frames' median lid opening
};

// A lid opening under this part of its rest is shut (a blink's frames).
constexpr double kShutLid = 0.75;

Signals signals_of(const Track& t, const std::vector<uint8_t>& rest) {
  // The actor's rest: medians over the rest frames (all frames if none).
  std::vector<double> rest_width, rest_lid;
  const bool any_rest = std::count(rest.begin(), rest.end(), 1) > 0;
  for (size_t i = 0; i < t.frames.size(); ++i) {
    if (!t.frames[i].found || (any_rest && !rest[i])) continue;
    rest_width.push_back(mouth_width(t.frames[i].landmarks));
    rest_lid.push_back(lid_opening(t.frames[i].landmarks));
  }
  const double width0 = median(rest_width), lid0 = median(rest_lid);
  const auto jaw = index_of(t.names, "jawOpen");
  const TargetMean smile(t.names, {"mouthSmileLeft", "mouthSmileRight"});
  const TargetMean brow(t.names, {"browInnerUpLeft", "browInnerUpRight", "browOuterUpLeft", "browOuterUpRight"});
  const TargetMean blink(t.names, {kEyeBlinkNames[0], kEyeBlinkNames[1]});
  Signals g;
  g.lid0 = lid0;
  for (size_t i = 0; i < t.frames.size(); ++i) {
    const FrameResult& f = t.frames[i];
    if (!f.found) continue;
    g.time.push_back(static_cast<double>(i) / t.fps);
    g.gap.push_back(lip_gap(f.landmarks));
    const double wd = mouth_width(f.landmarks) - width0;
    g.width.push_back(wd);
    g.brow_h.push_back(brow_height(f.landmarks));
    const double lid = lid_opening(f.landmarks);
    g.closure.push_back(lid0 - lid);
    if (jaw) g.jaw_w.push_back(f.weights[*jaw]);
    if (smile.ok) g.smile_w.push_back(smile(f.weights));
    if (brow.ok) g.brow_w.push_back(brow(f.weights));
    if (blink.ok) g.blink_w.push_back(blink(f.weights));
    if (brow.ok && lid >= kShutLid * lid0) {
      g.brow_w_open.push_back(g.brow_w.back());
      g.brow_h_open.push_back(g.brow_h.back());
    }
    if (smile.ok && wd >= 0.08 * width0) g.wide_smile.push_back(smile(f.weights));
  }
  return g;
}

}  // namespace

TrackSummary summarise(const Track& t) {
  TrackSummary s;
  s.frames = t.frames.size();
  double change = 0;
  size_t pairs = 0;
  const FrameResult* prev = nullptr;
  for (const FrameResult& f : t.frames) {
    s.detector_runs += f.detected ? 1 : 0;
    if (!f.found) {
      prev = nullptr;
      continue;
    }
    ++s.with_face;
    if (prev) {
      double d = 0;
      for (size_t k = 0; k < f.weights.size(); ++k) d += static_cast<double>(std::abs(f.weights[k] - prev->weights[k]));
      change += d / static_cast<double>(std::max<size_t>(1, f.weights.size()));
      ++pairs;
    }
    prev = &f;
  }
  s.mean_change = pairs ? change / static_cast<double>(pairs) : 0;

  const std::vector<uint8_t> rest = rest_mask(t);
  const Signals g = signals_of(t, rest);
  auto r = [](const std::vector<double>& w, const std::vector<double>& signal) {
    return w.empty() ? std::nan("") : pearson(w, signal);
  };
  s.jaw_lip_r = r(g.jaw_w, g.gap);
  s.smile_width_r = r(g.smile_w, g.width);
  s.brow_height_r = r(g.brow_w_open, g.brow_h_open);
  s.blink_lid_r = r(g.blink_w, g.closure);
  if (!g.blink_w.empty()) {
    std::vector<double> peaks;
    const size_t n = g.closure.size();
    auto shut = [&](size_t k) { return g.closure[k] > (1 - kShutLid) * g.lid0; };
    for (size_t i = 0; i < n;) {
      if (!shut(i)) {
        ++i;
        continue;
      }
      size_t end = i;
      while (end < n && shut(end)) ++end;
      peaks.push_back(*std::max_element(g.blink_w.begin() + long(i > 0 ? i - 1 : 0),
                                        g.blink_w.begin() + long(std::min(n, end + 2))));
      i = end;
    }
    s.blinks = peaks.size();
    if (!peaks.empty()) s.blink_peak = median(peaks);
  }
  s.smile_std = std_dev(g.smile_w);
  s.brow_std = std_dev(g.brow_w);
  s.wide_frames = g.wide_smile.size();
  s.smile_p95_wide = percentile(g.wide_smile, 0.95);
  s.jaw_amplitude = amplitude(g.jaw_w, g.gap);
  s.smile_amplitude = amplitude(g.smile_w, g.width);
  s.brow_amplitude = amplitude(g.brow_w_open, g.brow_h_open);
  for (size_t k = 0; k < t.names.size(); ++k) {
    std::vector<double> v;
    for (const FrameResult& f : t.frames) {
      if (f.found) v.push_back(static_cast<double>(f.weights[k]));
    }
    s.target_std.emplace_back(t.names[k], std_dev(v));
  }
  std::vector<double> mean_w(t.names.size(), 0.0);
  for (size_t i = 0; i < t.frames.size(); ++i) {
    if (!rest[i]) continue;
    ++s.rest_frames;
    s.rest_top5 += top5(t.names, t.frames[i].weights);
    for (size_t k = 0; k < t.names.size(); ++k) mean_w[k] += static_cast<double>(t.frames[i].weights[k]);
  }
  if (s.rest_frames) {
    s.rest_top5 /= static_cast<double>(s.rest_frames);
    std::vector<std::pair<std::string, double>> all;
    for (size_t k = 0; k < t.names.size(); ++k) {
      s.rest_mean.emplace_back(t.names[k], mean_w[k] / static_cast<double>(s.rest_frames));
      if (!eye_module_target(t.names[k])) all.push_back(s.rest_mean.back());
    }
    std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
    all.resize(std::min<size_t>(5, all.size()));
    s.rest_top = std::move(all);
    const TargetMean blink(t.names, {kEyeBlinkNames[0], kEyeBlinkNames[1]});
    if (blink.ok) {
      double sum = 0;
      for (size_t k : blink.index) sum += mean_w[k];
      s.rest_blink = sum / static_cast<double>(blink.index.size() * s.rest_frames);
    }
  }
  return s;
}

std::vector<uint8_t> rest_mask(const Track& t) {
  std::vector<double> brows, widths;
  for (const FrameResult& f : t.frames) {
    if (!f.found) continue;
    brows.push_back(brow_height(f.landmarks));
    widths.push_back(mouth_width(f.landmarks));
  }
  const double brow_med = median(brows), width_med = median(widths);
  std::vector<uint8_t> rest(t.frames.size(), 0);
  for (size_t i = 0; i < t.frames.size(); ++i) {
    const FrameResult& f = t.frames[i];
    rest[i] = f.found && lip_gap(f.landmarks) < 0.03 &&
              std::abs(brow_height(f.landmarks) - brow_med) < 0.04 * brow_med &&
              std::abs(mouth_width(f.landmarks) - width_med) < 0.04 * width_med;
  }
  return rest;
}

bool eye_module_target(const std::string& n) { return n.starts_with("eyeBlink") || n.starts_with("eyeLook"); }

double top5(const std::vector<std::string>& names, const std::vector<float>& w) {
  std::vector<float> v;
  for (size_t k = 0; k < names.size(); ++k) {
    if (!eye_module_target(names[k])) v.push_back(w[k]);
  }
  return top5_of(std::move(v));
}

double top5_of(std::vector<float> v) {
  if (v.empty()) return 0;
  const size_t n = std::min<size_t>(5, v.size());
  std::partial_sort(v.begin(), v.begin() + static_cast<long>(n), v.end(), std::greater<float>());
  double sum = 0;
  for (size_t j = 0; j < n; ++j) sum += static_cast<double>(v[j]);
  return sum / static_cast<double>(n);
}

struct SimilarityScorer::Impl {
  const train::Model& model;
  const Character& character;
  face::FaceDetector detector;
  const face::LandmarkPredictor& predictor;
  train::LeastSquaresBaseline least_squares;
  std::unique_ptr<render::FaceRenderer> renderer;
  std::vector<size_t> target;  // model blendshape k -> character target
  std::vector<std::string> regions;
  std::vector<std::vector<int>> points;  // per region, then the jaw contour
  size_t misses = 0;
  // Scored frames: index, the landmarks, and the model's and least squares' weights (model order).
  std::vector<size_t> scored;
  std::vector<ScoredFrame> landmarks;
  std::vector<std::vector<float>> model_w, ls_w;

  Impl(const train::Model& m, const Character& c, const face::LandmarkPredictor& p)
      : model(m), character(c), predictor(p), least_squares(c) {
    render::RenderConfig cfg;
    cfg.width = cfg.height = 256;
    renderer = std::make_unique<render::FaceRenderer>(c, cfg);
    target = target_indices(c, m.blendshape_names());
    regions = m.regions().region_names();
    points = m.regions().point_lists();
    regions.emplace_back("jaw");
    std::vector<int> jaw(17);
    for (int j = 0; j < 17; ++j) jaw[size_t(j)] = j;
    points.push_back(jaw);
  }

  std::optional<face::Points68> rendered(const Weights& w, const render::Pose& pose) {
    const render::Frame f = renderer->render(w, pose);
    const auto box = detector.detect(f.image);
    if (!box) return std::nullopt;
    return face::align(predictor.predict(f.image, *box), model.alignment());
  }

  void add(const FrameResult& r, size_t index) {
    const face::Points68 real = face::align(r.landmarks, model.alignment());
    // Least squares reads what the network read (calibrated, when it was).
    float flat[2 * kNumLandmarks];
    face::write_points(r.network_input, flat);
    const Weights predicted = sparse_weights(r.weights.data(), target.size(), target);
    const std::vector<float> ls = least_squares.solve(flat);
    const Weights fitted = sparse_weights(ls.data(), ls.size());
    ScoredFrame frame{real, {}, false};
    const Weights* methods[3] = {&predicted, nullptr, &fitted};
    for (const Weights* w : methods) {
      // The character as the camera sees the frame, whatever the avatar's straight ahead.
      const auto p = rendered(w ? *w : Weights{}, r.camera_pose);
      if (!p) {
        ++misses;
        return;
      }
      frame.rendered.push_back(*p);
    }
    landmarks.push_back(std::move(frame));
    scored.push_back(index);
    model_w.push_back(r.weights);
    std::vector<float> ls_model(target.size());
    for (size_t k = 0; k < target.size(); ++k) ls_model[k] = ls[target[k]];
    ls_w.push_back(std::move(ls_model));
  }
};

SimilarityScorer::SimilarityScorer(const train::Model& model, const Character& character,
                                   const face::LandmarkPredictor& predictor)
    : impl_(std::make_unique<Impl>(model, character, predictor)) {}
SimilarityScorer::~SimilarityScorer() = default;
void SimilarityScorer::add(const FrameResult& r, size_t index) { impl_->add(r, index); }

VideoEvaluation SimilarityScorer::result(const std::vector<uint8_t>& rest, bool one_face) const {
  VideoEvaluation e;
  e.regions = impl_->regions;
  e.frames = impl_->scored.size();
  e.render_misses = impl_->misses;
  // Which scored frames are at rest; only one face's rest frames (a video's)
  // measure its identity offset: photos' are other people's, so none do.
  std::vector<ScoredFrame> frames = impl_->landmarks;
  std::vector<uint8_t> at_rest(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    at_rest[i] = impl_->scored[i] < rest.size() && rest[impl_->scored[i]];
    frames[i].rest = one_face && at_rest[i];
  }
  e.methods = score_similarity(frames, 3, impl_->points, 1);
  const char* names[3] = {"fxr (this model)", "neutral face", "least squares"};
  for (size_t m = 0; m < 3; ++m) e.methods[m].method = names[m];
  const auto& blendshapes = impl_->model.blendshape_names();
  for (size_t i = 0; i < frames.size(); ++i) {
    if (!at_rest[i]) continue;
    ++e.rest_frames;
    e.methods[0].rest_top5 += top5(blendshapes, impl_->model_w[i]);
    e.methods[2].rest_top5 += top5(blendshapes, impl_->ls_w[i]);
  }
  for (auto& m : e.methods) m.rest_top5 /= static_cast<double>(std::max<size_t>(1, e.rest_frames));
  return e;
}

std::vector<MethodSimilarity> score_similarity(const std::vector<ScoredFrame>& frames, size_t methods,
                                               const std::vector<std::vector<int>>& groups, size_t neutral) {
  if (neutral >= methods) throw Error("score_similarity: the neutral method is not one of the methods");
  // The identity offset: the neutral face's mean difference from the video on
  // the rest frames, per point.
  std::array<Eigen::Vector2d, kNumLandmarks> offset;
  offset.fill(Eigen::Vector2d::Zero());
  size_t rest = 0;
  for (const ScoredFrame& f : frames) {
    if (f.rendered.size() != methods) throw Error("score_similarity: a frame without every method's render");
    if (!f.rest) continue;
    ++rest;
    for (size_t j = 0; j < kNumLandmarks; ++j) offset[j] += (f.rendered[neutral][j] - f.real[j]).cast<double>();
  }
  for (auto& o : offset) o /= static_cast<double>(std::max<size_t>(1, rest));
  // Mean over points (all 68, or a group) of the squared distance, less `off` or not.
  auto distance = [](const face::Points68& got, const face::Points68& real, const auto& off, const auto& points) {
    double s = 0;
    for (const auto j : points) {
      const size_t i = static_cast<size_t>(j);
      s += ((got[i] - real[i]).template cast<double>() - off[i]).squaredNorm();
    }
    return s / static_cast<double>(points.size());
  };
  std::array<Eigen::Vector2d, kNumLandmarks> none;
  none.fill(Eigen::Vector2d::Zero());
  std::vector<size_t> every(kNumLandmarks);
  for (size_t j = 0; j < kNumLandmarks; ++j) every[j] = j;
  const double n = static_cast<double>(std::max<size_t>(1, frames.size()));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<MethodSimilarity> out(methods);
  for (size_t m = 0; m < methods; ++m) {
    MethodSimilarity& s = out[m];
    s.per_region.assign(groups.size(), 0.0);
    s.identity_free_per_region.assign(groups.size(), 0.0);
    for (const ScoredFrame& f : frames) {
      s.all += distance(f.rendered[m], f.real, none, every) / n;
      s.identity_free_all += distance(f.rendered[m], f.real, offset, every) / n;
      for (size_t g = 0; g < groups.size(); ++g) {
        s.per_region[g] += distance(f.rendered[m], f.real, none, groups[g]) / n;
        s.identity_free_per_region[g] += distance(f.rendered[m], f.real, offset, groups[g]) / n;
      }
    }
    if (rest == 0) {
      s.identity_free_all = nan;
      s.identity_free_per_region.assign(groups.size(), nan);
    }
  }
  return out;
}

namespace {

// Appends the parts (GCC 12 warns falsely on "literal" + std::string chains).
void append(std::string& s, std::initializer_list<std::string_view> parts) {
  for (std::string_view p : parts) s += p;
}

std::string fixed(double v, int digits) {
  if (std::isnan(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// One video's landmark-similarity section.
std::string similarity_markdown(const std::string& video, const VideoEvaluation& e, const TrackSummary& s) {
  char buf[1024];
  std::string md;
  append(md, {"\n## ", video, ": landmark similarity\n\n"});
  std::snprintf(buf, sizeof buf,
                "%zu frames scored of %zu (%zu with a face; %zu skipped: a render's face not detected). "
                "Mean squared landmark distance, px^2 of the 128 frame, lower is better. 'rest top-5': the mean "
                "of the five largest weights (eye-module targets aside) on the %zu scored rest frames, where a "
                "faithful reading is near 0.\n\n",
                e.frames, s.frames, s.with_face, e.render_misses, e.rest_frames);
  md += buf;
  md += "| method | all |";
  for (const auto& r : e.regions) md.append(" ").append(r).append(" |");
  md += " rest top-5 |\n|---|---:|";
  for (size_t i = 0; i <= e.regions.size(); ++i) md += "---:|";
  md += "\n";
  for (const auto& m : e.methods) {
    append(md, {"| ", m.method, " | ", fixed(m.all, 3), " |"});
    for (double v : m.per_region) append(md, {" ", fixed(v, 3), " |"});
    append(md, {" ", fixed(m.rest_top5, 3), " |\n"});
  }
  if (std::isnan(e.methods.front().identity_free_all)) {
    md += "\nWith the identity taken off: not measured (no scored rest frame, or photos of different people).\n";
    return md;
  }
  std::snprintf(buf, sizeof buf,
                "\nThe same with the actor's identity taken off: each render's difference from the video less the "
                "neutral face's mean difference on the %zu scored rest frames (where this face's points sit against "
                "the character's at rest, whatever a method reads), so what remains is how the expression moved. A "
                "reading that is quiet at rest and follows the face scores low; one that reads the actor's face as "
                "expression does not.\n\n",
                e.rest_frames);
  md += buf;
  md += "| method | all |";
  for (const auto& r : e.regions) md.append(" ").append(r).append(" |");
  md += "\n|---|---:|";
  for (size_t i = 0; i < e.regions.size(); ++i) md += "---:|";
  md += "\n";
  for (const auto& m : e.methods) {
    append(md, {"| ", m.method, " | ", fixed(m.identity_free_all, 3), " |"});
    for (double v : m.identity_free_per_region) append(md, {" ", fixed(v, 3), " |"});
    md += "\n";
  }
  return md;
}

// Shapes whose movement the amplitude table lists per side.
constexpr const char* kWatchedShapes[] = {"mouthSmile", "mouthUpperUp", "mouthLowerDown", "mouthPress",
                                          "browInnerUp", "browOuterUp", "eyeSquint", "cheekSquint"};

// "L / R" stds of NAME + Left and NAME + Right ("-" for a missing side).
std::string side_stds(const TrackSummary& s, const std::string& name) {
  std::string out;
  for (const char* side : {"Left", "Right"}) {
    std::string v = "-";
    for (const auto& [n, sd] : s.target_std) {
      if (n == name + side) v = fixed(sd, 3);
    }
    out += (out.empty() ? "" : " / ") + v;
  }
  return out;
}

nlohmann::json number(double v) { return std::isnan(v) ? nlohmann::json() : nlohmann::json(v); }

}  // namespace

std::string evaluation_markdown(const std::vector<std::string>& videos, const std::vector<VideoEvaluation>& evals,
                                const std::vector<TrackSummary>& tracks, const std::string& command) {
  std::string md;
  append(md, {"# How the model reads real footage\n\n`", command, "`\n\n"});
  md += "Per video, from its own detector landmarks (no ground truth): r = Pearson correlation of a weight with "
        "the geometric signal it should follow (jawOpen with the inner-lip gap, (mouthSmileLeft + Right) with the "
        "mouth width, the mean of browInnerUp and browOuterUp with the brow height (on the frames whose lids are "
        "open: a closing lid drags dlib's brow points up), the eyeBlinks with the lid "
        "closure; over the eye-corner distance, relative to the actor's rest). Amplitude: the std over frames of "
        "(smile L + R) / 2 and of the brow raise. 'smile p95 wide': the 95th percentile of (smile L + R) / 2 on "
        "the frames whose mouth is >= 8% wider than at rest (a full smile reads high). 'rest top-5': the mean of "
        "the five largest weights the network drives on rest frames (near 0 is faithful); 'rest blink': the mean "
        "eyeBlink there (an open eye at rest reads near 0). 'blink peak': the actor's blinks (runs of frames whose lid "
        "opening is under 0.75 of its rest), the median of the largest eyeBlink each reads (1: the avatar's eyes "
        "shut with the actor's).\n\n"
        "| video | frames (face) | r jaw | r smile | r brow | r blink | blink peak (blinks) | smile std | brow std | "
        "smile p95 wide (frames) | rest top-5 (frames) | rest blink | mean change |\n"
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (size_t v = 0; v < videos.size(); ++v) {
    const TrackSummary& s = tracks[v];
    append(md, {"| ", videos[v], " | ", std::to_string(s.frames), " (", std::to_string(s.with_face), ") | ",
                fixed(s.jaw_lip_r, 3), " | ", fixed(s.smile_width_r, 3), " | ", fixed(s.brow_height_r, 3), " | ",
                fixed(s.blink_lid_r, 3), " | ", fixed(s.blink_peak, 2), " (", std::to_string(s.blinks), ") | ",
                fixed(s.smile_std, 3), " | ", fixed(s.brow_std, 3), " | ",
                fixed(s.smile_p95_wide, 3), " (", std::to_string(s.wide_frames), ") | ", fixed(s.rest_top5, 3), " (",
                std::to_string(s.rest_frames), ") | ", fixed(s.rest_blink, 3), " | ", fixed(s.mean_change, 4), " |\n"});
  }
  md += "\nAmplitude: how far a weight moves while its signal moves through its 1st-99th percentile range (the "
        "least-squares slope of the weight on the signal times that range; the charts' scaling), and the std over "
        "frames of the shapes a face moves when it talks and smiles (left / right).\n\n"
        "| video | jaw amp | smile amp | brow amp |";
  for (const char* n : kWatchedShapes) append(md, {" ", n, " |"});
  md += "\n|---|---:|---:|---:|";
  for (size_t i = 0; i < std::size(kWatchedShapes); ++i) md += "---:|";
  md += "\n";
  for (size_t v = 0; v < videos.size(); ++v) {
    const TrackSummary& s = tracks[v];
    append(md, {"| ", videos[v], " | ", fixed(s.jaw_amplitude, 3), " | ", fixed(s.smile_amplitude, 3), " | ",
                fixed(s.brow_amplitude, 3), " |"});
    for (const char* n : kWatchedShapes) append(md, {" ", side_stds(s, n), " |"});
    md += "\n";
  }
  md += "\nLargest weights on average at rest:\n\n";
  for (size_t v = 0; v < videos.size(); ++v) {
    append(md, {"- ", videos[v], ":"});
    for (const auto& [name, w] : tracks[v].rest_top) append(md, {" ", name, " ", fixed(w, 3)});
    md += "\n";
  }
  for (size_t v = 0; v < videos.size(); ++v) {
    if (evals[v].frames > 0) md += similarity_markdown(videos[v], evals[v], tracks[v]);
  }
  return md;
}

std::string evaluation_json(const std::vector<std::string>& videos, const std::vector<VideoEvaluation>& evals,
                            const std::vector<TrackSummary>& tracks) {
  nlohmann::json out = nlohmann::json::array();
  for (size_t v = 0; v < videos.size(); ++v) {
    const VideoEvaluation& e = evals[v];
    const TrackSummary& s = tracks[v];
    nlohmann::json methods = nlohmann::json::array();
    for (const auto& m : e.methods) {
      nlohmann::json per = nlohmann::json::object();
      nlohmann::json free_per = nlohmann::json::object();
      for (size_t r = 0; r < e.regions.size(); ++r) {
        per[e.regions[r]] = m.per_region[r];
        free_per[e.regions[r]] = number(m.identity_free_per_region[r]);
      }
      methods.push_back({{"method", m.method},
                         {"all", m.all},
                         {"per_region", per},
                         {"identity_free", {{"all", number(m.identity_free_all)}, {"per_region", free_per}}},
                         {"rest_top5", m.rest_top5}});
    }
    nlohmann::json top = nlohmann::json::object();
    for (const auto& [name, w] : s.rest_top) top[name] = w;
    nlohmann::json rest_mean = nlohmann::json::object();
    for (const auto& [name, w] : s.rest_mean) rest_mean[name] = w;
    nlohmann::json stds = nlohmann::json::object();
    for (const auto& [name, sd] : s.target_std) stds[name] = sd;
    out.push_back({{"video", videos[v]},
                   {"frames_scored", e.frames},
                   {"render_misses", e.render_misses},
                   {"rest_frames_scored", e.rest_frames},
                   {"methods", methods},
                   {"track",
                    {{"frames", s.frames},
                     {"with_face", s.with_face},
                     {"detector_runs", s.detector_runs},
                     {"jaw_lip_r", number(s.jaw_lip_r)},
                     {"smile_width_r", number(s.smile_width_r)},
                     {"brow_height_r", number(s.brow_height_r)},
                     {"blink_lid_r", number(s.blink_lid_r)},
                     {"blinks", s.blinks},
                     {"blink_peak", number(s.blink_peak)},
                     {"smile_std", s.smile_std},
                     {"brow_std", s.brow_std},
                     {"wide_frames", s.wide_frames},
                     {"smile_p95_wide", number(s.smile_p95_wide)},
                     {"jaw_amplitude", number(s.jaw_amplitude)},
                     {"smile_amplitude", number(s.smile_amplitude)},
                     {"brow_amplitude", number(s.brow_amplitude)},
                     {"target_std", stds},
                     {"mean_change", s.mean_change},
                     {"rest_frames", s.rest_frames},
                     {"rest_top5", s.rest_top5},
                     {"rest_blink", number(s.rest_blink)},
                     {"rest_top", top},
                     {"rest_mean", rest_mean}}}});
  }
  return out.dump(1) + "\n";
}

Image track_chart(const Track& t, const std::string& title) {
  const Signals g = signals_of(t, rest_mask(t));
  // Each panel draws every frame; its r is the summary's, over r_w / r_x
  // (the brows': the open-eyed frames).
  struct Panel {
    std::string weight;
    const std::vector<double>& w;
    std::string signal;
    const std::vector<double>& x;
    const std::vector<double>& r_w;
    const std::vector<double>& r_x;
  };
  const std::vector<Panel> panels{
      {"jawOpen", g.jaw_w, "inner-lip gap", g.gap, g.jaw_w, g.gap},
      {"mouthSmile (L + R) / 2", g.smile_w, "mouth width", g.width, g.smile_w, g.width},
      {"browInnerUp + browOuterUp, mean", g.brow_w, "brow height", g.brow_h, g.brow_w_open, g.brow_h_open},
      {"eyeBlink, mean", g.blink_w, "lid closure", g.closure, g.blink_w, g.closure}};
  std::vector<Image> tiles;
  std::vector<std::string> captions;
  for (const Panel& p : panels) {
    if (p.w.empty() || p.x.size() < 3) continue;
    // The signal's own 1st..99th percentile range becomes 0..1, so a weight
    // with full amplitude spans the same height as its signal.
    const double lo = percentile(p.x, 0.01), hi = percentile(p.x, 0.99);
    const double span = hi > lo ? hi - lo : 1;
    Curve weight{"weight", g.time, p.w, {31, 119, 180}, false};
    Curve signal{"landmarks", g.time, {}, {255, 127, 14}, true};
    for (double x : p.x) signal.y.push_back((x - lo) / span);
    tiles.push_back(line_chart({signal, weight}, p.weight + " against the " + p.signal +
                                   " (its 1st-99th percentile drawn as 0-1)", "time (s)", "", false, 1000, 300));
    const double r = pearson(p.r_w, p.r_x);
    captions.push_back("r " + (std::isnan(r) ? std::string("-") : fixed(r, 2)) + ", weight std " + fixed(std_dev(p.w), 3));
  }
  if (tiles.empty()) throw Error("track chart: no frame with a face, or the model has none of the charted targets");
  return contact_sheet(tiles, captions, 1, title);
}

}  // namespace fxr::retarget
