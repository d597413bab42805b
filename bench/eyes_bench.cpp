// The eye modules where the truth is known: renders of the character at
// random eyeLook / eyeBlink weights and head poses (the renderer turns the
// eyeballs), read by dlib and fxr's iris and lid modules as a photo is read.
// Fits the priors a photo needs (open and shut lid, gaze zero, range per
// direction, head-pose parallax) on half the renders and reports, on the
// other half, r between each eyeLook / eyeBlink output and its truth, with
// the shipped defaults and with the fitted values.
// Usage: fxr_eyes_bench CHARACTER.glb [SAMPLES] [SIZE] [MAX_YAW] [samples.csv|-] [sheet.png]
// FXR_EYES_EXACT=1 reads the eyes from the renderer's exact landmarks
// instead of dlib's: the iris module alone.
// sheet.png: the first 16 renders' eyes, enlarged, with the eye landmarks
// (green) and the iris found (red), captioned with the truth.
#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/image.hpp"
#include "core/random.hpp"
#include "face/detector.hpp"
#include "face/head_pose.hpp"
#include "render/face_renderer.hpp"
#include "retarget/eyes.hpp"

namespace {

using fxr::retarget::GazeCalibrator;
using fxr::retarget::GazeOffset;
using fxr::retarget::kLeft;
using fxr::retarget::kRight;
using fxr::retarget::Side;

// One render's truth and what the modules read (per eye: [kLeft], [kRight]).
struct Sample {
  double horizontal = 0, vertical = 0;  // signed gaze truth: + to the subject's left / up
  double blink = 0;
  fxr::render::Pose pose, estimated;
  bool found = false;
  fxr::Image image;
  fxr::face::Points68 points{};
  std::array<double, 2> openness{};              // raw lid opening
  std::array<std::optional<GazeOffset>, 2> offset;  // raw iris offset (no parallax removed)
};

// What a photo's eye module reads of one eye with these options.
fxr::retarget::EyeModule::Reading read(const Sample& s, Side side, const fxr::retarget::BlinkCalibrator::Options& b,
                                       const GazeCalibrator::Options& g) {
  fxr::retarget::EyeModule m(side, {b, g, {}, true, true});
  return m.read(s.image, s.points, s.estimated);
}

// The eight eyeLook weights of a conjugate gaze, per eye {in, out, up, down}.
std::array<double, 4> look_truth(const Sample& s, Side side) {
  // Looking to the subject's left: the Left eye looks out, the Right eye in.
  const double outward = side == kLeft ? s.horizontal : -s.horizontal;
  return {std::max(0.0, -outward), std::max(0.0, outward), std::max(0.0, s.vertical), std::max(0.0, -s.vertical)};
}

double pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const auto n = static_cast<double>(a.size());
  if (a.size() < 3) return 0;
  double ma = 0, mb = 0;
  for (size_t i = 0; i < a.size(); ++i) ma += a[i] / n, mb += b[i] / n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// What a photo's eye modules are set with.
struct Priors {
  fxr::retarget::BlinkCalibrator::Options blink;
  GazeCalibrator::Options gaze;
};

// Least squares per axis over both eyes: offset = zero + range_pos * pos -
// range_neg * neg + parallax * s(pose), on the samples with both eyes open.
Priors fit(const std::vector<Sample>& train) {
  Priors p;
  std::vector<double> open, shut;
  for (const Sample& s : train) {
    if (!s.found) continue;
    for (size_t e = 0; e < 2; ++e) {
      if (s.blink == 0) open.push_back(s.openness[e]);
      if (s.blink >= 0.95) shut.push_back(s.openness[e]);
    }
  }
  p.blink.prior_open = median(open);
  p.blink.prior_closed = shut.empty() ? p.blink.closed_prior * p.blink.prior_open : median(shut);
  // How far the lid follows a full look down: open-eyed opening at
  // eyeLookDown >= 0.75 against looking ahead vertically.
  std::vector<double> ahead, down;
  for (const Sample& s : train) {
    if (!s.found || s.blink > 0) continue;
    for (size_t e = 0; e < 2; ++e) {
      if (s.vertical == 0) ahead.push_back(s.openness[e]);
      if (s.vertical <= -0.75) down.push_back(s.openness[e] / -s.vertical);
    }
  }
  if (!ahead.empty() && !down.empty()) p.blink.lid_follows_down = 1.0 - median(down) / median(ahead);
  constexpr double kRad = 3.14159265358979323846 / 180.0;
  for (int axis = 0; axis < 2; ++axis) {
    std::vector<std::array<double, 5>> rows;  // 1, pos, neg, parallax term, measured
    for (const Sample& s : train) {
      if (!s.found || s.blink > 0) continue;
      for (Side side : {kLeft, kRight}) {
        if (!s.offset[size_t(side)]) continue;
        const auto t = look_truth(s, side);
        if (axis == 0) {
          const double sign = side == kLeft ? 1.0 : -1.0;
          rows.push_back({1, t[1], t[0], sign * std::sin(s.estimated.yaw_deg * kRad), s.offset[size_t(side)]->horizontal});
        } else {
          rows.push_back({1, t[2], t[3], std::sin(s.estimated.pitch_deg * kRad), s.offset[size_t(side)]->vertical});
        }
      }
    }
    Eigen::MatrixXd a(static_cast<long>(rows.size()), 4);
    Eigen::VectorXd y(static_cast<long>(rows.size()));
    for (size_t i = 0; i < rows.size(); ++i) {
      for (int j = 0; j < 4; ++j) a(static_cast<long>(i), j) = rows[i][size_t(j)];
      y(static_cast<long>(i)) = rows[i][4];
    }
    const Eigen::VectorXd x = a.colPivHouseholderQr().solve(y);
    if (axis == 0) {
      p.gaze.zero.horizontal = x(0);
      p.gaze.out_range = x(1);
      p.gaze.in_range = -x(2);
      p.gaze.parallax.horizontal = x(3);
    } else {
      p.gaze.zero.vertical = x(0);
      p.gaze.up_range = x(1);
      p.gaze.down_range = -x(2);
      p.gaze.parallax.vertical = x(3);
    }
  }
  return p;
}

// r per output on `test`: eyeLook{In,Out,Up,Down}{Left,Right}, then eyeBlink{Left,Right}.
std::array<double, 10> score(const std::vector<Sample>& test, const Priors& p, bool with_blinks, bool conjugate = true) {
  std::array<std::vector<double>, 10> truth, pred;
  for (const Sample& s : test) {
    if (!s.found || (!with_blinks && s.blink > 0)) continue;
    std::array<fxr::retarget::EyeModule::Reading, 2> both{read(s, kLeft, p.blink, p.gaze), read(s, kRight, p.blink, p.gaze)};
    if (conjugate) fxr::retarget::conjugate_gaze(both, s.points);
    for (Side side : {kLeft, kRight}) {
      const auto e = size_t(side);
      const auto& r = both[e];
      const auto t = look_truth(s, side);
      const double w[4] = {r.gaze.in, r.gaze.out, r.gaze.up, r.gaze.down};
      for (size_t l = 0; l < 4; ++l) {
        truth[l + 4 * e].push_back(t[l]);
        pred[l + 4 * e].push_back(w[l]);
      }
      truth[8 + e].push_back(s.blink);
      pred[8 + e].push_back(r.blink);
    }
  }
  std::array<double, 10> r{};
  for (size_t i = 0; i < 10; ++i) r[i] = pearson(truth[i], pred[i]);
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s CHARACTER.glb [SAMPLES] [SIZE] [MAX_YAW] [samples.csv]\n", argv[0]);
    return 2;
  }
  try {
    const fxr::Character c = fxr::load_character(argv[1]);
    const int n = argc > 2 ? std::atoi(argv[2]) : 400;
    const int size = argc > 3 ? std::atoi(argv[3]) : 320;
    const double max_yaw = argc > 4 ? std::atof(argv[4]) : 30;
    // FXR_RENDER_CONFIG: a render config to measure instead of the built-in
    // defaults (scripts/bench.sh realism compares two).
    fxr::render::RenderConfig cfg;
    if (const char* file = std::getenv("FXR_RENDER_CONFIG")) cfg = fxr::render::load_render_config(file);
    cfg.width = cfg.height = size;
    fxr::render::FaceRenderer renderer(c, cfg);
    const fxr::face::FaceDetector detector;
    const fxr::face::LandmarkPredictor predictor;
    const fxr::face::Model68 model68 = fxr::face::detector_landmarks(c, detector, predictor);
    auto target = [&](const std::string& name) {
      const auto t = c.find_target(name);
      if (!t) throw fxr::Error(std::string(argv[1]) + ": no target " + name);
      return *t;
    };
    const bool exact = std::getenv("FXR_EYES_EXACT") != nullptr;
    fxr::Rng rng(7);
    std::vector<Sample> samples;
    std::vector<fxr::Image> tiles;
    std::vector<std::string> captions;
    for (int i = 0; i < n; ++i) {
      Sample s;
      // A quarter of the renders look straight ahead on each axis, so every
      // target has zeros as well as its range; a third of them blink.
      s.horizontal = rng.uniform() < 0.25 ? 0.0 : rng.uniform(-1, 1);
      s.vertical = rng.uniform() < 0.25 ? 0.0 : rng.uniform(-1, 1);
      s.blink = rng.uniform() < 0.33 ? rng.uniform(0.0, 1.0) : 0.0;
      s.pose = {rng.uniform(-max_yaw, max_yaw), rng.uniform(-10, 10), rng.uniform(-5, 5)};
      fxr::Weights w;
      for (Side side : {kLeft, kRight}) {
        const auto t = look_truth(s, side);
        for (size_t l = 0; l < 4; ++l) {
          if (t[l] > 0) w.emplace_back(target(fxr::kEyeLookNames[side][l]), static_cast<float>(t[l]));
        }
        if (s.blink > 0) w.emplace_back(target(fxr::kEyeBlinkNames[side]), static_cast<float>(s.blink));
      }
      const fxr::render::Frame f = renderer.render(w, s.pose);
      const auto box = detector.detect(f.image);
      if (box) {
        s.found = true;
        // FXR_EYES_EXACT=1: the renderer's exact landmarks instead of dlib's,
        // the iris module alone.
        fxr::face::Points68 p = predictor.predict(f.image, *box);
        if (exact) {
          for (size_t j = 0; j < p.size(); ++j) p[j] = f.landmarks.points[j];
        }
        const double focal = renderer.camera(s.pose).focal();
        s.estimated = fxr::face::estimate_pose(p, model68, {focal, 0.5 * size - 0.5, 0.5 * size - 0.5}).value_or(s.pose);
        s.image = f.image;
        s.points = p;
        std::vector<Eigen::Vector2f> irises, eyes(p.begin() + 36, p.begin() + 48);
        GazeCalibrator::Options raw;
        raw.parallax = {};
        for (Side side : {kLeft, kRight}) {
          const auto r = read(s, side, {}, raw);
          s.openness[size_t(side)] = r.openness;
          if (r.iris) {
            s.offset[size_t(side)] = r.offset;
            irises.push_back(*r.iris);
          }
        }
        if (argc > 6 && tiles.size() < 16) {
          // The eyes' box with a margin, 4x.
          float x0 = 1e9f, x1 = -1e9f, y0 = 1e9f, y1 = -1e9f;
          for (const auto& q : eyes) x0 = std::min(x0, q.x()), x1 = std::max(x1, q.x()), y0 = std::min(y0, q.y()), y1 = std::max(y1, q.y());
          const int cx0 = std::max(0, int(x0 - 8)), cy0 = std::max(0, int(0.5f * (y0 + y1) - 0.15f * (x1 - x0) - 4));
          const int cw = std::min(size - cx0, int(x1 - x0 + 16)), ch = std::min(size - cy0, int(0.3f * (x1 - x0) + 8));
          fxr::Image crop(cw, ch);
          for (int y = 0; y < ch; ++y) std::copy_n(f.image.at(cx0, cy0 + y), size_t(cw) * 3, crop.at(0, y));
          fxr::Image big = fxr::resized(crop, 4 * cw, 4 * ch);
          auto moved = [&](std::vector<Eigen::Vector2f> v) {
            for (auto& q : v) q = 4.0f * (q - Eigen::Vector2f(float(cx0), float(cy0)));
            return v;
          };
          const auto e = moved(eyes), ir = moved(irises);
          fxr::draw_points(big, e, {0, 220, 0}, 2);
          fxr::draw_points(big, ir, {255, 0, 0}, 3);
          tiles.push_back(fxr::resized(big, 320, 320 * big.height / big.width));
          char cap[96];
          std::snprintf(cap, sizeof cap, "h %+.2f v %+.2f blink %.2f yaw %+.0f", s.horizontal, s.vertical, s.blink,
                        s.pose.yaw_deg);
          captions.push_back(cap);
        }
      }
      samples.push_back(s);
      if ((i + 1) % 50 == 0) std::fprintf(stderr, "eyes: %d/%d renders\n", i + 1, n);
    }
    if (argc > 5 && std::string(argv[5]) != "-") {
      std::ofstream csv(argv[5]);
      csv << "horizontal,vertical,blink,yaw,pitch,roll,est_yaw,est_pitch,found,open_l,open_r,h_l,v_l,h_r,v_r\n";
      for (const Sample& s : samples) {
        csv << s.horizontal << ',' << s.vertical << ',' << s.blink << ',' << s.pose.yaw_deg << ',' << s.pose.pitch_deg
            << ',' << s.pose.roll_deg << ',' << s.estimated.yaw_deg << ',' << s.estimated.pitch_deg << ',' << s.found
            << ',' << s.openness[0] << ',' << s.openness[1];
        for (size_t e = 0; e < 2; ++e) {
          if (s.offset[e]) {
            csv << ',' << s.offset[e]->horizontal << ',' << s.offset[e]->vertical;
          } else {
            csv << ",,";
          }
        }
        csv << '\n';
      }
    }
    if (argc > 6 && !tiles.empty()) {
      for (auto& t : tiles) t = fxr::resized(t, 320, tiles.front().height);
      fxr::write_png(fxr::contact_sheet(tiles, captions, 4, "eyes: truth (h + subject's left, v + up) and what fxr reads"),
                     argv[6]);
    }
    std::vector<Sample> train, test;
    for (size_t i = 0; i < samples.size(); ++i) (i % 2 ? test : train).push_back(samples[i]);
    size_t found = 0;
    for (const Sample& s : samples) found += s.found ? 1 : 0;
    const Priors shipped, fitted = fit(train);
    std::printf("eyes: %zu renders (%zu faces found), %d px, |yaw| <= %.0f deg, |pitch| <= 10; fit on %zu, scored on %zu\n",
                samples.size(), found, size, max_yaw, train.size(), test.size());
    std::printf("fitted priors: lid open %.3f shut %.3f, follows a look down %.3f; gaze zero h %.4f v %.4f; range in %.4f "
                "out %.4f up %.4f down %.4f; parallax h %.4f v %.4f\n",
                fitted.blink.prior_open, fitted.blink.prior_closed, fitted.blink.lid_follows_down, fitted.gaze.zero.horizontal,
                fitted.gaze.zero.vertical, fitted.gaze.in_range, fitted.gaze.out_range, fitted.gaze.up_range,
                fitted.gaze.down_range, fitted.gaze.parallax.horizontal, fitted.gaze.parallax.vertical);
    auto name = [](size_t i) { return i < 8 ? fxr::kEyeLookNames[i / 4][i % 4] : fxr::kEyeBlinkNames[i - 8]; };
    const auto a = score(test, shipped, false), b = score(test, fitted, false), one = score(test, shipped, false, false);
    const auto a_b = score(test, shipped, true), b_b = score(test, fitted, true);
    std::printf("| output | r, shipped | r, fitted | r, shipped, each eye alone | r with blinks, shipped | r with blinks, "
                "fitted |\n|---|---|---|---|---|---|\n");
    for (size_t i = 0; i < 10; ++i) {
      std::printf("| %s | %.3f | %.3f | %.3f | %.3f | %.3f |\n", name(i), a[i], b[i], one[i], a_b[i], b_b[i]);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eyes: %s\n", e.what());
    return 1;
  }
  return 0;
}
