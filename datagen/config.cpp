#include "datagen/config.hpp"

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/yaml_util.hpp"

namespace fxr::datagen {
namespace {

void read_axis(YamlMap& m, const std::string& key, AxisSpec& a) {
  YamlMap s = m.map(key);
  s.get("mean", a.mean);
  s.get("sigma", a.sigma);
  s.get("limit", a.limit);
  s.finish();
  if (a.sigma < 0 || a.limit < 0 || a.limit > 90) throw Error(s.where() + ": need sigma >= 0 and 0 <= limit <= 90");
}

}  // namespace

DatagenConfig default_datagen_config() {
  DatagenConfig c;
  c.render.width = c.render.height = c.image_size;
  c.render.randomize.enabled = true;
  return c;
}

std::string point_source_name(PointSource s) { return s == PointSource::Detector ? "detector" : "projected"; }

PointSource parse_point_source(const std::string& text, const std::string& what) {
  if (text == "detector") return PointSource::Detector;
  if (text == "projected") return PointSource::Projected;
  throw Error("datagen: " + what + " must be detector or projected, not '" + text + "'");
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
  if (c.pose.source != "parametric" && c.pose.source != "bank") {
    throw Error("datagen: pose.source must be parametric or bank, not '" + c.pose.source + "'");
  }
  if (c.identity.sigma < 0 || c.identity.every < 1 || c.identity.generic_scale < 0 || c.identity.generic_offset < 0) {
    throw Error("datagen: identity: sigma, generic_scale, generic_offset >= 0 and every >= 1");
  }
}

DatagenConfig load_datagen_config(const std::filesystem::path& file) {
  if (!std::filesystem::is_regular_file(file)) throw Error(file.string() + ": no such config file");
  return parse_datagen_config(read_file(file), file.string(),
                              std::filesystem::absolute(file).parent_path());
}

DatagenConfig parse_datagen_config(const std::string& text, const std::string& name,
                                   const std::filesystem::path& base_dir) {
  DatagenConfig c = default_datagen_config();
  c.source_text = text;
  c.base_dir = base_dir;
  YamlMap root = YamlMap::parse(text, std::filesystem::path(name).filename().string());
  root.get("count", c.count);
  root.get("seed", c.seed);
  root.get("image_size", c.image_size);
  std::string landmarks = point_source_name(c.landmarks), face_box = point_source_name(c.face_box);
  root.get("landmarks", landmarks);
  root.get("face_box", face_box);
  c.landmarks = parse_point_source(landmarks, "landmarks");
  c.face_box = parse_point_source(face_box, "face_box");
  root.get("max_attempts", c.max_attempts);
  root.get("detect_face_px", c.detect_face_px);
  YamlMap al = root.map("alignment");
  al.get("size", c.align_size);
  al.get("margin", c.align_margin);
  al.get("all_points", c.align_all_points);
  al.finish();
  YamlMap pose = root.map("pose");
  pose.get("source", c.pose.source);
  read_axis(pose, "yaw", c.pose.yaw);
  read_axis(pose, "pitch", c.pose.pitch);
  read_axis(pose, "roll", c.pose.roll);
  std::string bank;
  pose.get("bank", bank);
  if (!bank.empty()) c.pose.bank = base_dir / bank;
  pose.get("bank_jitter_deg", c.pose.bank_jitter_deg);
  pose.finish();
  YamlMap ex = root.map("expression");
  ex.get("max_active", c.expression.max_active);
  ex.get("neutral_fraction", c.expression.neutral_fraction);
  ex.get("count_weights", c.expression.count_weights);
  ex.get("min_value", c.expression.min_value);
  std::string reasonable;
  ex.get("reasonable", reasonable);
  if (!reasonable.empty()) c.expression.reasonable = base_dir / reasonable;
  ex.finish();
  YamlMap id = root.map("identity");
  id.get("sigma", c.identity.sigma);
  id.get("every", c.identity.every);
  id.get("generic_scale", c.identity.generic_scale);
  id.get("generic_offset", c.identity.generic_offset);
  id.finish();
  c.render.width = c.render.height = c.image_size;
  if (root.has("render")) {
    YamlMap r = root.map("render");
    render::read_render_config(r, c.render);
    r.finish();
    if (c.render.width != c.image_size || c.render.height != c.image_size) {
      throw Error(root.where() + ".render.image: set the size with image_size, not here");
    }
  }
  root.finish();
  try {
    validate(c);
  } catch (const Error& e) {
    throw Error(name + ": " + e.what());
  }
  return c;
}

}  // namespace fxr::datagen
