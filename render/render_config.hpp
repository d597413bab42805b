#pragma once
// Everything about how a frame is rendered, parsed from YAML (configs/render.yaml
// documents every key; the struct defaults are the built-in defaults).
#include <filesystem>
#include <optional>
#include <string>

#include "core/appearance.hpp"
#include "render/camera_look.hpp"

namespace fxr {
class YamlMap;
}

namespace fxr::render {

struct LightSpec {
  double azimuth_deg = 0;    // about +Y; 0 = from the camera, > 0 from the image's right
  double elevation_deg = 0;  // above the horizon
  double intensity = 1;
  bool shadows = true;
  double angle_deg = 0;      // angular diameter of the light: 0 hard shadows, larger softer
};

struct RandomizeSpec {
  bool enabled = false;            // off: the seed changes nothing
  double light_azimuth_deg = 25;   // +- jitter of every light's azimuth
  double light_elevation_deg = 15; // +- jitter of elevation
  double intensity = 0.3;          // relative +- jitter of each intensity and the ambient
  bool skin_tone = true;           // skin albedo between palette.skin_dark and palette.skin
  bool background = true;          // random grey, slightly tinted
  CameraRealismSpec camera;        // exposure, white balance, blur, noise, JPEG, clutter
};

struct GazeSpec {
  double max_horizontal_deg = 30;  // eyeLookIn/Out at 1
  double max_up_deg = 25;          // eyeLookUp at 1
  double max_down_deg = 30;        // eyeLookDown at 1
};

// The headless-Blender backend (render/blender_backend.hpp).
struct BlenderSpec {
  std::string executable = "blender";  // found on PATH unless a path
  int samples = 16;                    // Cycles samples a pixel
};

struct RenderConfig {
  std::string backend = "embree";  // embree | blender
  BlenderSpec blender;
  int width = 512, height = 512;
  int supersample = 1;   // n x n samples a pixel, box-filtered
  unsigned threads = 0;  // 0: all cores
  double fov_y_deg = 16;
  double distance = 1.0;  // metres from the face centre (landmark centroid)
  Vec3 target_offset = Vec3::Zero();
  float ambient = 0.28f;
  int occlusion_samples = 16;       // ambient occlusion rays a vertex (0: off)
  float occlusion_distance = 0.1f;  // metres
  std::vector<LightSpec> lights{{-30, 25, 0.7, true, 12}, {40, 5, 0.4, false, 0}};  // key, fill
  Vec3 background = Vec3(0.18f, 0.19f, 0.2f);
  Palette palette = default_palette();
  Vec3 skin_dark = Vec3(0.16f, 0.085f, 0.055f);
  double lash_opacity = 1.0;  // scales the lashes' cover (their strands; 0: no lashes)
  RandomizeSpec randomize;
  GazeSpec gaze;
};

// Reads a YAML file over the defaults; unknown keys are errors.
RenderConfig load_render_config(const std::filesystem::path& file);
// Reads `root`'s keys over `cfg` (absent keys keep its values) and rejects
// unknown keys in its sub-maps; root.finish() is the caller's (the map may hold
// more). Throws fxr::Error, naming where, for width/height outside [16, 8192],
// supersample outside 1-4, a backend not embree|blender, blender samples outside
// 1-4096, fov_y_deg outside (1, 120), distance <= 0.2, an intensity or the
// ambient < 0, a light's angle_deg outside [0, 90], occlusion samples outside
// 0-256 or distance <= 0, lash_opacity
// outside [0, 1], randomize jitters or camera ranges out of their bounds, gaze
// angles outside [0, 60], or a colour/vector not of 3 numbers.
void read_render_config(YamlMap& root, RenderConfig& cfg);

}  // namespace fxr::render
