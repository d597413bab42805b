#pragma once
// The 68-point landmark layout every module shares (iBUG 300-W order).
#include <cstddef>

namespace fxr {

inline constexpr int kNumLandmarks = 68;
// The floats of one landmark set: x then y of each point (x0 y0 x1 y1 ...).
inline constexpr size_t kLandmarkFloats = 2 * kNumLandmarks;

}  // namespace fxr
