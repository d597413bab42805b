#pragma once
// What a real camera adds to a picture, drawn per sample: exposure and white
// balance, blur, sensor noise, JPEG compression, and a cluttered backdrop
// instead of a flat one. Detector datasets see these so that dlib meets the
// same kind of image on a render as on a webcam frame.
#include <array>
#include <cstdint>
#include <vector>

#include "core/character.hpp"
#include "core/image.hpp"
#include "core/random.hpp"

namespace fxr::render {

// Ranges (configs/render.yaml, randomize.camera); every range is [lo, hi].
struct CameraRealismSpec {
  bool enabled = true;                       // only with randomize.enabled
  double exposure_stops = 0.4;               // +- stops of exposure
  double white_balance = 0.08;               // +- relative gain of red and blue against green
  std::array<double, 2> noise{0.0, 3.0};     // sensor noise sigma, 8-bit levels
  std::array<double, 2> blur{0.0, 0.8};      // Gaussian blur sigma, pixels
  std::array<double, 2> jpeg_quality{40, 100};  // 100: no compression
  int backdrop_shapes = 6;                   // soft shapes behind the head (0: flat)
};

// Behind the head: a base colour, a gentle vertical gradient, and soft-edged
// ellipses and bars (furniture, doors, a window) of other colours.
struct Backdrop {
  struct Shape {
    float cx = 0, cy = 0, rx = 0, ry = 0;  // in image fractions
    bool bar = false;                      // a rectangle rather than an ellipse
    Vec3 colour = Vec3::Zero();
  };
  Vec3 base = Vec3::Zero();  // linear RGB
  float gradient = 0;        // relative brightness change top to bottom
  std::vector<Shape> shapes;
  // Linear RGB at image fractions (u, v) in [0, 1]: the flat base when there
  // are no shapes and no gradient.
  Vec3 at(float u, float v) const;
};

// One sample's camera.
struct CameraLook {
  Vec3 gain = Vec3::Ones();  // exposure x white balance, linear
  double noise_sigma = 0, blur_sigma = 0;
  int jpeg_quality = 100;
};

// Draws from `rng` (the spec's ranges). Ensures: the same draws for the same rng state.
CameraLook draw_camera_look(const CameraRealismSpec& spec, Rng& rng);
Backdrop draw_backdrop(const Vec3& base, int shapes, Rng& rng);

// The 8-bit steps of a look, in a camera's order: blur, noise (seeded), JPEG.
// The gain is the caller's (it applies in linear light).
void apply_camera_look(Image& img, const CameraLook& look, uint64_t seed);

}  // namespace fxr::render
