#include "render/render_config.hpp"

#include <array>
#include <string>

#include "core/yaml_util.hpp"

namespace fxr::render {
namespace {

void get_vec3(YamlMap& m, const std::string& key, Vec3& out) {
  if (!m.has(key)) return;
  std::array<float, 3> v{};
  std::vector<float> raw;
  m.get(key, raw);
  if (raw.size() != 3) throw Error(m.where() + "." + key + ": expected [r, g, b] / [x, y, z]");
  std::copy(raw.begin(), raw.end(), v.begin());
  out = Vec3(v[0], v[1], v[2]);
}

}  // namespace

void read_render_config(YamlMap& root, RenderConfig& c) {
  YamlMap image = root.map("image");
  image.get("width", c.width);
  image.get("height", c.height);
  image.get("supersample", c.supersample);
  image.finish();
  if (c.width < 16 || c.height < 16 || c.width > 8192 || c.height > 8192) {
    throw Error(image.where() + ": width/height must be in [16, 8192]");
  }
  if (c.supersample < 1 || c.supersample > 4) throw Error(image.where() + ".supersample: must be 1-4");
  root.get("threads", c.threads);
  root.get("backend", c.backend);
  if (c.backend != "embree" && c.backend != "blender") {
    throw Error(root.where() + ".backend: '" + c.backend + "' is not embree or blender");
  }
  YamlMap blender = root.map("blender");
  blender.get("executable", c.blender.executable);
  blender.get("samples", c.blender.samples);
  blender.finish();
  if (c.blender.samples < 1 || c.blender.samples > 4096) throw Error(blender.where() + ".samples: must be 1-4096");

  YamlMap cam = root.map("camera");
  cam.get("fov_y_deg", c.fov_y_deg);
  cam.get("distance", c.distance);
  get_vec3(cam, "target_offset", c.target_offset);
  cam.finish();
  if (c.fov_y_deg <= 1 || c.fov_y_deg >= 120) throw Error(cam.where() + ".fov_y_deg: must be in (1, 120)");
  if (c.distance <= 0.2) throw Error(cam.where() + ".distance: must exceed 0.2 m");

  YamlMap light = root.map("lighting");
  light.get("ambient", c.ambient);
  if (!(c.ambient >= 0)) throw Error(light.where() + ".ambient: must be >= 0");
  get_vec3(light, "background", c.background);
  if (light.has("occlusion")) {
    YamlMap ao = light.map("occlusion");
    ao.get("samples", c.occlusion_samples);
    ao.get("distance", c.occlusion_distance);
    ao.finish();
    if (c.occlusion_samples < 0 || c.occlusion_samples > 256) throw Error(ao.where() + ".samples: must be 0-256");
    if (!(c.occlusion_distance > 0)) throw Error(ao.where() + ".distance: must be > 0 (metres)");
  }
  if (light.has("lights")) {
    c.lights.clear();
    for (YamlMap& l : light.list("lights")) {
      LightSpec s;
      l.get("azimuth_deg", s.azimuth_deg);
      l.get("elevation_deg", s.elevation_deg);
      l.get("intensity", s.intensity);
      l.get("shadows", s.shadows);
      l.get("angle_deg", s.angle_deg);
      l.finish();
      if (s.intensity < 0) throw Error(l.where() + ".intensity: must be >= 0");
      if (!(s.angle_deg >= 0 && s.angle_deg <= 90)) throw Error(l.where() + ".angle_deg: must be in [0, 90]");
      c.lights.push_back(s);
    }
  }
  light.finish();

  YamlMap pal = root.map("palette");
  for (size_t i = 0; i < static_cast<size_t>(Material::Count); ++i) {
    get_vec3(pal, material_name(static_cast<Material>(i)), c.palette.albedo[i]);
  }
  get_vec3(pal, "skin_dark", c.skin_dark);
  pal.get("lash_opacity", c.lash_opacity);
  if (!(c.lash_opacity >= 0 && c.lash_opacity <= 1)) throw Error(pal.where() + ".lash_opacity: must be in [0, 1]");
  pal.finish();

  YamlMap rnd = root.map("randomize");
  rnd.get("enabled", c.randomize.enabled);
  rnd.get("light_azimuth_deg", c.randomize.light_azimuth_deg);
  rnd.get("light_elevation_deg", c.randomize.light_elevation_deg);
  rnd.get("intensity", c.randomize.intensity);
  rnd.get("skin_tone", c.randomize.skin_tone);
  rnd.get("background", c.randomize.background);
  if (rnd.has("camera")) {
    YamlMap cam_look = rnd.map("camera");
    CameraRealismSpec& k = c.randomize.camera;
    cam_look.get("enabled", k.enabled);
    cam_look.get("exposure_stops", k.exposure_stops);
    cam_look.get("white_balance", k.white_balance);
    auto range = [&](const char* key, std::array<double, 2>& out, double lo, double hi, const char* unit) {
      if (!cam_look.has(key)) return;
      std::vector<double> v;
      cam_look.get(key, v);
      if (v.size() != 2 || !(v[0] >= lo && v[0] <= v[1] && v[1] <= hi)) {
        throw Error(cam_look.where() + "." + key + ": must be [lo, hi] with " + std::to_string(int(lo)) +
                    " <= lo <= hi <= " + std::to_string(int(hi)) + " (" + unit + ")");
      }
      out = {v[0], v[1]};
    };
    range("noise", k.noise, 0, 64, "8-bit levels");
    range("blur", k.blur, 0, 8, "pixels");
    range("jpeg_quality", k.jpeg_quality, 1, 100, "100 = no compression");
    cam_look.get("backdrop_shapes", k.backdrop_shapes);
    cam_look.finish();
    if (!(k.exposure_stops >= 0 && k.exposure_stops <= 3)) throw Error(cam_look.where() + ".exposure_stops: must be in [0, 3]");
    if (!(k.white_balance >= 0 && k.white_balance < 1)) throw Error(cam_look.where() + ".white_balance: must be in [0, 1)");
    if (k.backdrop_shapes < 0 || k.backdrop_shapes > 64) throw Error(cam_look.where() + ".backdrop_shapes: must be 0-64");
  }
  rnd.finish();
  // Jitter past these would turn lights around or make them negative.
  if (!(c.randomize.light_azimuth_deg >= 0 && c.randomize.light_azimuth_deg <= 180) ||
      !(c.randomize.light_elevation_deg >= 0 && c.randomize.light_elevation_deg <= 90)) {
    throw Error(rnd.where() + ": light_azimuth_deg must be in [0, 180] and light_elevation_deg in [0, 90]");
  }
  if (!(c.randomize.intensity >= 0 && c.randomize.intensity <= 1)) {
    throw Error(rnd.where() + ".intensity: must be in [0, 1] (a relative jitter)");
  }

  YamlMap gaze = root.map("gaze");
  gaze.get("max_horizontal_deg", c.gaze.max_horizontal_deg);
  gaze.get("max_up_deg", c.gaze.max_up_deg);
  gaze.get("max_down_deg", c.gaze.max_down_deg);
  gaze.finish();
  for (const double a : {c.gaze.max_horizontal_deg, c.gaze.max_up_deg, c.gaze.max_down_deg}) {
    if (!(a >= 0 && a <= 60)) throw Error(gaze.where() + ": the maximum gaze angles must be in [0, 60] degrees");
  }
}

RenderConfig load_render_config(const std::filesystem::path& file) {
  RenderConfig c;
  YamlMap root = YamlMap::load(file);
  read_render_config(root, c);
  root.finish();
  return c;
}

}  // namespace fxr::render
