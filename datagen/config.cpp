#include "datagen/config.hpp"

#include <type_traits>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/yaml_util.hpp"
#include "face/crops.hpp"

namespace fxr::datagen {
namespace {

// Where a recorded config's command-line overrides begin (recorded_config_text).
constexpr char kOverrides[] = "\n# fxr datagen overrides\n";

// Reads one setting of any type the list holds (enums by name; paths
// relative to base_dir).
template <typename T>
void read_setting(YamlMap& m, const std::string& key, T& out, const std::filesystem::path& base_dir) {
  if constexpr (std::is_same_v<T, std::filesystem::path>) m.get_path(key, out, base_dir);
  else if constexpr (std::is_same_v<T, PointSource>) m.get_enum(key, out, parse_point_source);
  else if constexpr (std::is_same_v<T, PoseSource>) m.get_enum(key, out, parse_pose_source);
  else m.get(key, out);
}

}  // namespace

DatagenConfig default_datagen_config() {
  DatagenConfig c;
  c.render.width = c.render.height = c.image_size;
  c.render.randomize.enabled = true;
  // Datasets keep hard shadows, though the renderer's key light casts soft
  // ones: calibrated on soft-shadowed renders, runs/full read franck's jaw at
  // r 0.92-0.93 and amplitude 0.71-0.72, against 0.945-0.949 and 0.80-0.85 on
  // hard ones (two calibration seeds each; docs/datasets.md, "Soft shadows").
  for (render::LightSpec& l : c.render.lights) l.angle_deg = 0;
  return c;
}

std::string point_source_name(PointSource s) { return s == PointSource::Detector ? "detector" : "projected"; }

PointSource parse_point_source(const std::string& text) {
  if (text == "detector") return PointSource::Detector;
  if (text == "projected") return PointSource::Projected;
  throw Error("must be detector or projected, not '" + text + "'");
}

PoseSource parse_pose_source(const std::string& text) {
  if (text == "parametric") return PoseSource::Parametric;
  if (text == "bank") return PoseSource::Bank;
  throw Error("must be parametric or bank, not '" + text + "'");
}

void validate(const DatagenConfig& c) {
  if (c.count < 1) throw Error("datagen: count must be >= 1");
  if (c.image_size < 64 || c.image_size > 2048) throw Error("datagen: image_size must be in [64, 2048]");
  if (c.max_attempts < 1 || c.max_attempts > 64) throw Error("datagen: max_attempts must be in [1, 64]");
  if (c.detect_face_px < 80 || c.detect_face_px > 400) throw Error("datagen: detect_face_px must be in [80, 400]");
  const auto& e = c.expression;
  if (e.max_active < 1) throw Error("datagen: expression.max_active must be >= 1");
  if (e.count_weights.size() != static_cast<size_t>(e.max_active)) {
    throw Error("datagen: expression.count_weights needs one weight per count 1.." + std::to_string(e.max_active));
  }
  double total = 0;
  for (double w : e.count_weights) {
    if (w < 0) throw Error("datagen: expression.count_weights must be >= 0");
    total += w;
  }
  if (total <= 0 && e.neutral_fraction < 1) throw Error("datagen: expression.count_weights are all zero");
  if (e.neutral_fraction < 0 || e.neutral_fraction > 1) throw Error("datagen: expression.neutral_fraction must be in [0,1]");
  if (e.min_value <= 0 || e.min_value > 1) throw Error("datagen: expression.min_value must be in (0,1]");
  for (const auto& [name, a] : {std::pair{"yaw", c.pose.yaw}, {"pitch", c.pose.pitch}, {"roll", c.pose.roll}}) {
    if (a.sigma < 0 || a.limit < 0 || a.limit > 90) {
      throw Error(std::string("datagen: pose.") + name + ": need sigma >= 0 and 0 <= limit <= 90");
    }
  }
  if (e.boost_fraction < 0 || e.boost_fraction > 1) throw Error("datagen: expression.boost_fraction must be in [0,1]");
  if (e.boost_fraction > 0 && e.boost.empty()) throw Error("datagen: expression.boost_fraction > 0 needs expression.boost");
  if (e.together_fraction < 0 || e.together_fraction > 1) throw Error("datagen: expression.together_fraction must be in [0,1]");
  if (e.together_fraction > 0 && e.together.empty()) {
    throw Error("datagen: expression.together_fraction > 0 needs expression.together");
  }
  if (e.together_spread < 0 || e.together_spread > 1) throw Error("datagen: expression.together_spread must be in [0,1]");
  try {
    face::parse_crop_list(c.crops);
  } catch (const Error& err) {
    throw Error(std::string("datagen: crops: ") + err.what());
  }
  if (c.crop_size < 16 || c.crop_size > 256) throw Error("datagen: crop_size must be in [16, 256]");
  if (!c.crops.empty() && c.crops != "none" && c.landmarks != PointSource::Detector) {
    throw Error("datagen: crops are cut by the detector's landmarks, as retarget cuts them: they need landmarks: detector");
  }
  if (c.identity.sigma < 0 || c.identity.every < 1 || c.identity.generic_scale < 0 || c.identity.generic_offset < 0) {
    throw Error("datagen: identity: sigma, generic_scale, generic_offset >= 0 and every >= 1");
  }
}

DatagenConfig load_datagen_config(const std::filesystem::path& file) {
  require_file(file, "config file");
  return parse_datagen_config(read_file(file), file.string(),
                              std::filesystem::absolute(file).parent_path());
}

std::string recorded_config_text(const DatagenConfig& c) {
  return c.source_text + kOverrides + "count: " + std::to_string(c.count) + "\nseed: " + std::to_string(c.seed) +
         "\nlandmarks: " + point_source_name(c.landmarks) + "\nface_box: " + point_source_name(c.face_box) + "\n" +
         (c.crops.empty() ? "" : "crops: \"" + c.crops + "\"\n");
}

DatagenConfig parse_datagen_config(const std::string& text, const std::string& name,
                                   const std::filesystem::path& base_dir) {
  DatagenConfig c = default_datagen_config();
  c.source_text = text;
  c.base_dir = base_dir;
  const std::string file = std::filesystem::path(name).filename().string();
  const size_t cut = text.find(kOverrides);
  YamlSections doc(YamlMap::parse(text.substr(0, cut), file));
  for_each_setting(c, [&](const std::string& key, auto& member, const char*) {
    auto [m, leaf] = doc.leaf(key);
    read_setting(m, leaf, member, base_dir);
  });
  YamlMap& root = doc.root();
  c.render.width = c.render.height = c.image_size;
  if (root.has("render")) {
    YamlMap r = root.map("render");
    render::read_render_config(r, c.render);
    r.finish();
    if (c.render.width != c.image_size || c.render.height != c.image_size) {
      throw Error(root.where() + ".render.image: set the size with image_size, not here");
    }
  }
  doc.finish();
  if (cut != std::string::npos) {
    YamlMap o = YamlMap::parse(text.substr(cut), file + " (overrides)");
    o.get("count", c.count);
    o.get("seed", c.seed);
    o.get_enum("landmarks", c.landmarks, parse_point_source);
    o.get_enum("face_box", c.face_box, parse_point_source);
    o.get("crops", c.crops);
    o.finish();
  }
  try {
    validate(c);
  } catch (const Error& e) {
    throw Error(name + ": " + e.what());
  }
  return c;
}

}  // namespace fxr::datagen
