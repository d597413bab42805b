#pragma once
// The 68-point landmark layout every module shares (iBUG 300-W order).
#include <array>
#include <cstddef>

namespace fxr {

inline constexpr int kNumLandmarks = 68;
// The floats of one landmark set: x then y of each point (x0 y0 x1 y1 ...).
inline constexpr size_t kLandmarkFloats = 2 * kNumLandmarks;

// Each point's mirror image (the subject's left and right swapped).
inline const std::array<int, 68>& mirror_points() {
  static constexpr std::array<int, 68> kMirror = [] {
    std::array<int, 68> m{};
    for (int j = 0; j < 68; ++j) m[static_cast<size_t>(j)] = j;
    auto pair = [&](int a, int b) {
      m[static_cast<size_t>(a)] = b;
      m[static_cast<size_t>(b)] = a;
    };
    for (int j = 0; j < 8; ++j) pair(j, 16 - j);       // jaw contour
    for (int j = 0; j < 5; ++j) pair(17 + j, 26 - j);  // brows
    pair(31, 35);                                       // nostrils
    pair(32, 34);
    pair(36, 45);  // eyes: outer corners, upper lids, inner corners, lower lids
    pair(37, 44);
    pair(38, 43);
    pair(39, 42);
    pair(40, 47);
    pair(41, 46);
    pair(48, 54);  // outer lip
    pair(49, 53);
    pair(50, 52);
    pair(55, 59);
    pair(56, 58);
    pair(60, 64);  // inner lip
    pair(61, 63);
    pair(65, 67);
    return m;
  }();
  return kMirror;
}

}  // namespace fxr
