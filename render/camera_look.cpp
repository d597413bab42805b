#include "render/camera_look.hpp"

#include <algorithm>
#include <cmath>

namespace fxr::render {

Vec3 Backdrop::at(float u, float v) const {
  Vec3 c = base * (1.0f + gradient * (v - 0.5f));
  for (const Shape& s : shapes) {
    const float dx = (u - s.cx) / s.rx, dy = (v - s.cy) / s.ry;
    if (std::abs(dx) >= 1 || std::abs(dy) >= 1) continue;  // outside: a = 0 (most pixels, most shapes)
    // Soft edges (a tenth of the size) as an out-of-focus background has.
    const float d = s.bar ? std::max(std::abs(dx), std::abs(dy)) : std::sqrt(dx * dx + dy * dy);
    const float a = std::clamp((1.0f - d) * 10.0f, 0.0f, 1.0f);
    c = (1 - a) * c + a * s.colour;
  }
  return c.cwiseMax(0.0f);
}

CameraLook draw_camera_look(const CameraRealismSpec& spec, Rng& rng) {
  CameraLook l;
  const double exposure = std::exp2(rng.uniform(-spec.exposure_stops, spec.exposure_stops));
  const double r = 1 + rng.uniform(-spec.white_balance, spec.white_balance);
  const double b = 1 + rng.uniform(-spec.white_balance, spec.white_balance);
  l.gain = Vec3(static_cast<float>(exposure * r), static_cast<float>(exposure), static_cast<float>(exposure * b));
  l.noise_sigma = rng.uniform(spec.noise[0], spec.noise[1]);
  l.blur_sigma = rng.uniform(spec.blur[0], spec.blur[1]);
  l.jpeg_quality = static_cast<int>(std::lround(rng.uniform(spec.jpeg_quality[0], spec.jpeg_quality[1])));
  return l;
}

Backdrop draw_backdrop(const Vec3& base, int shapes, Rng& rng) {
  Backdrop d;
  d.base = base;
  if (shapes <= 0) return d;
  d.gradient = static_cast<float>(rng.uniform(-0.4, 0.4));
  for (int i = 0; i < shapes; ++i) {
    Backdrop::Shape s;
    s.cx = static_cast<float>(rng.uniform());
    s.cy = static_cast<float>(rng.uniform());
    s.rx = static_cast<float>(rng.uniform(0.05, 0.4));
    s.ry = static_cast<float>(rng.uniform(0.05, 0.4));
    s.bar = rng.uniform() < 0.5;
    const float grey = static_cast<float>(rng.uniform(0.02, 0.7));
    const Vec3 tint(static_cast<float>(rng.uniform(0.7, 1.3)), 1.0f, static_cast<float>(rng.uniform(0.7, 1.3)));
    s.colour = (grey * tint).cwiseMin(1.0f);
    d.shapes.push_back(s);
  }
  return d;
}

void apply_camera_look(Image& img, const CameraLook& look, uint64_t seed) {
  blur(img, look.blur_sigma);
  if (look.noise_sigma > 0) {
    // Four 16-bit uniforms a draw, summed: near-normal (variance 4/12) and
    // cheap enough for every pixel of every sample.
    Rng rng(seed, 0xC0A1);
    const float scale = static_cast<float>(look.noise_sigma * std::sqrt(3.0) / 65536.0);
    for (uint8_t& px : img.rgb) {
      const uint64_t u = rng.next_u64();
      const float sum = float(u & 0xFFFF) + float((u >> 16) & 0xFFFF) + float((u >> 32) & 0xFFFF) + float(u >> 48);
      const float v = float(px) + (sum - 2.0f * 65535.0f) * scale;
      // Rounds as lround does on [0, 255] (halves up), without its libm call.
      px = static_cast<uint8_t>(std::clamp(v, 0.0f, 255.0f) + 0.5f);
    }
  }
  if (look.jpeg_quality < 100) jpeg_roundtrip(img, look.jpeg_quality);
}

}  // namespace fxr::render
