#include "datagen/dataset_stats.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>

#include "core/error.hpp"
#include "face/align.hpp"

namespace fxr::datagen {
namespace {

// printf onto a string (the report keeps fixed formats), whatever its length:
// blendshape names and paths come from the user's files.
[[gnu::format(printf, 2, 3)]] void appendf(std::string& s, const char* format, ...) {
  va_list args, again;
  va_start(args, format);
  va_copy(again, args);
  const int n = std::vsnprintf(nullptr, 0, format, args);
  va_end(args);
  if (n > 0) {
    const size_t at = s.size();
    s.resize(at + static_cast<size_t>(n) + 1);  // vsnprintf writes the terminating 0 too
    std::vsnprintf(s.data() + at, static_cast<size_t>(n) + 1, format, again);
    s.resize(at + static_cast<size_t>(n));
  }
  va_end(again);
}

}  // namespace

DatasetStats dataset_stats(const Dataset& d) {
  const size_t n = d.count, k = d.targets;
  if (n == 0) throw Error("dataset statistics: the dataset has no samples");
  DatasetStats st;
  for (uint8_t a : d.attempts) st.draws += a;
  double err = 0, iod = 0;
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = 0; j < kNumLandmarks; ++j) {
      err += double((landmark(d.image_landmarks, i, j) - landmark(d.image_landmarks_projected, i, j)).norm());
    }
    iod += double(face::eye_corner_distance(face::points_from(&d.image_landmarks_projected[i * kLandmarkFloats])));
  }
  st.landmark_error_px = err / double(n * kNumLandmarks);
  st.landmark_error_iod = err / double(kNumLandmarks) / std::max(1e-9, iod);
  st.active_hist.assign(k + 1, 0);
  st.active.assign(k, 0);
  for (size_t i = 0; i < n; ++i) {
    size_t c = 0;
    for (size_t t = 0; t < k; ++t) {
      if (d.weights[i * k + t] > 0) {
        ++c;
        ++st.active[t];
      }
    }
    ++st.active_hist[c];
  }
  for (size_t a = 0; a < 3; ++a) {
    double lo = 1e9, hi = -1e9, mean = 0, sq = 0;
    for (size_t i = 0; i < n; ++i) {
      const double v = d.pose[i * 3 + a];
      lo = std::min(lo, v);
      hi = std::max(hi, v);
      mean += v;
      sq += v * v;
    }
    mean /= double(n);
    st.pose[a] = {lo, hi, mean, std::sqrt(std::max(0.0, sq / double(n) - mean * mean))};
  }
  return st;
}

std::string dataset_report(const Dataset& d, const std::string& name) {
  const size_t n = d.count, k = d.targets;
  std::string s = name;
  appendf(s, ": %zu samples (samples %llu-%llu of %llu), %zu blendshapes\n", n,
          static_cast<unsigned long long>(d.first_sample),
          static_cast<unsigned long long>(d.first_sample + n) - (n ? 1 : 0),
          static_cast<unsigned long long>(d.total_count), k);
  appendf(s, "landmarks: %s, face box: %s, image %lld px, alignment %lld px, seed %llu, character ",
          d.landmark_source.c_str(), d.face_box_source.c_str(), static_cast<long long>(d.image_size),
          static_cast<long long>(d.align_size), static_cast<unsigned long long>(d.seed));
  s += d.character + "\n";
  if (!d.crop_names.empty()) {
    s += "crops:";
    for (const auto& c : d.crop_names) s += " " + c;
    appendf(s, " (%lld x %lld grey, /crops)\n", static_cast<long long>(d.crop_size), static_cast<long long>(d.crop_size));
  }
  s += "settings:";
  for (const auto& [key, value] : d.settings) appendf(s, " %s=%g", key.c_str(), value);
  s += "\n";
  if (n == 0) return s;
  const DatasetStats st = dataset_stats(d);
  appendf(s, "detector: %zu misses in %zu draws (%.2f%%), replaced by new draws\n", st.draws - n, st.draws,
          100.0 * double(st.draws - n) / double(st.draws));
  appendf(s, "landmarks vs projected: mean %.2f px in the image (%.1f%% of the eye-corner distance)\n",
          st.landmark_error_px, 100.0 * st.landmark_error_iod);
  s += "active targets per sample:";
  for (size_t c = 0; c <= k; ++c) {
    if (st.active_hist[c]) appendf(s, "  %zu: %.1f%%", c, 100.0 * double(st.active_hist[c]) / double(n));
  }
  s += "\n";
  const char* axis[3] = {"yaw", "pitch", "roll"};
  for (size_t a = 0; a < 3; ++a) {
    const AxisStats& p = st.pose[a];
    appendf(s, "%-5s  min %6.1f  max %6.1f  mean %6.2f  sd %5.2f\n", axis[a], p.min, p.max, p.mean, p.sd);
  }
  s += "activation rate per blendshape:\n";
  for (size_t t = 0; t < k; ++t) {
    appendf(s, "  %-20s %5.1f%%%s", d.blendshape_names[t].c_str(), 100.0 * double(st.active[t]) / double(n),
            t % 3 == 2 || t + 1 == k ? "\n" : "");
  }
  return s;
}

}  // namespace fxr::datagen
