#include "rig/identity.hpp"

#include <cmath>

namespace fxr::rig {
namespace {

// 1 inside radius r of the centre, falling smoothly to 0 at 2r.
float falloff(const Vec3& p, const Vec3& centre, float r) {
  const float d = (p - centre).norm() / r;
  if (d <= 1) return 1;
  if (d >= 2) return 0;
  const float t = d - 1;
  return 1 - t * t * (3 - 2 * t);
}

// 0 above y0, 1 below y1 (y1 < y0), smooth between.
float below(float y, float y0, float y1) {
  const float t = std::clamp((y0 - y) / (y0 - y1), 0.0f, 1.0f);
  return t * t * (3 - 2 * t);
}

}  // namespace

std::vector<std::vector<Vec3>> geometric_identity_modes(const Character& c) {
  auto lm = [&](int i) { return c.neutral[c.landmarks[static_cast<size_t>(i)]]; };
  auto mean = [&](std::initializer_list<int> ids) {
    Vec3 s = Vec3::Zero();
    for (int i : ids) s += lm(i);
    return Vec3(s / static_cast<float>(ids.size()));
  };
  const Vec3 eye_l = mean({42, 43, 44, 45, 46, 47}), eye_r = mean({36, 37, 38, 39, 40, 41});
  const Vec3 brow_l = mean({22, 23, 24, 25, 26}), brow_r = mean({17, 18, 19, 20, 21});
  const Vec3 nose = lm(30), mouth = mean({48, 54, 51, 57}), chin = lm(8);
  const float mid_x = 0.5f * (eye_l.x() + eye_r.x());
  const Vec3 centre = c.head_centre;
  const size_t n = c.vertex_count();
  std::vector<std::vector<Vec3>> modes(kGeometricIdentityModes, std::vector<Vec3>(n, Vec3::Zero()));
  for (size_t v = 0; v < n; ++v) {
    const Vec3 p = c.neutral[v];
    const float side = p.x() >= mid_x ? 1.0f : -1.0f;
    const Vec3& eye = side > 0 ? eye_l : eye_r;
    const Vec3& brow = side > 0 ? brow_l : brow_r;
    const float lower = below(p.y(), nose.y(), mouth.y());  // the lower face
    const float jaw = below(p.y(), mouth.y(), chin.y());
    // Face width (4%), lower-face height (5%), jaw width (6% at the jaw line).
    modes[0][v] = Vec3(0.04f * (p.x() - mid_x), 0, 0);
    modes[1][v] = Vec3(0, 0.05f * lower * (p.y() - nose.y()), 0);
    modes[2][v] = Vec3(0.06f * jaw * (p.x() - mid_x), 0, 0);
    // Eye spacing and height (2 mm each), the eyeballs with the lids.
    const float e = falloff(p, eye, 0.014f);
    modes[3][v] = Vec3(side * 0.002f * e, 0, 0);
    modes[4][v] = Vec3(0, 0.002f * e, 0);
    // Nose: longer and further out (3 mm at the tip).
    const float nz = falloff(p, nose, 0.012f);
    modes[5][v] = Vec3(0, -0.002f * nz, 0.003f * nz);
    // Mouth width (7% about its centre) and lip thickness (12% about the mouth line).
    const float m = falloff(p, mouth, 0.016f);
    modes[6][v] = Vec3(0.07f * m * (p.x() - mouth.x()), 0, 0);
    modes[7][v] = Vec3(0, 0.12f * m * (p.y() - mouth.y()), 0);
    // Brow height (2.5 mm), chin length (4 mm at the chin).
    modes[8][v] = Vec3(0, 0.0025f * falloff(p, brow, 0.014f), 0);
    modes[9][v] = Vec3(0, -0.004f * below(p.y(), mouth.y() - 0.01f, chin.y()), 0);
    // Face depth (4% front to back about the head's pivot), cheeks (2 mm out).
    modes[10][v] = Vec3(0, 0, 0.04f * (p.z() - centre.z()));
    const Vec3 cheek = Vec3(eye.x() + side * 0.01f, nose.y() - 0.005f, nose.z() - 0.03f);
    modes[11][v] = Vec3(side * 0.002f * falloff(p, cheek, 0.018f), 0, 0);
  }
  return modes;
}

}  // namespace fxr::rig
