#include "train/train_config.hpp"

#include <cmath>
#include <numbers>
#include <sstream>
#include <type_traits>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/yaml_util.hpp"

namespace fxr::train {
namespace {

namespace fs = std::filesystem;

// Reads one setting of any type the list holds (enums by name; paths
// relative to base_dir).
template <typename T>
void read_setting(YamlMap& m, const std::string& key, T& out, const fs::path& base_dir) {
  if constexpr (std::is_same_v<T, fs::path>) m.get_path(key, out, base_dir);
  else if constexpr (std::is_same_v<T, Variant>) m.get_enum(key, out, parse_variant);
  else if constexpr (std::is_same_v<T, Output>) m.get_enum(key, out, parse_output);
  else if constexpr (std::is_same_v<T, LandmarkSource>) m.get_enum(key, out, parse_landmark_source);
  else if constexpr (std::is_same_v<T, InputNorm>) m.get_enum(key, out, parse_input_norm);
  else if constexpr (std::is_same_v<T, LrSchedule>) m.get_enum(key, out, parse_lr_schedule);
  else m.get(key, out);
}

template <typename T>
void write_setting(std::ostream& s, const T& v) {
  if constexpr (std::is_same_v<T, Variant>) s << variant_name(v);
  else if constexpr (std::is_same_v<T, Output>) s << output_name(v);
  else if constexpr (std::is_same_v<T, LandmarkSource>) s << landmark_source_name(v);
  else if constexpr (std::is_same_v<T, InputNorm>) s << input_norm_name(v);
  else if constexpr (std::is_same_v<T, LrSchedule>) s << lr_schedule_name(v);
  else if constexpr (std::is_same_v<T, fs::path>) s << v.string();
  else s << v;
}

}  // namespace

LandmarkSource parse_landmark_source(const std::string& name) {
  if (name == "dataset") return LandmarkSource::Dataset;
  if (name == "projected") return LandmarkSource::Projected;
  if (name == "mapped") return LandmarkSource::Mapped;
  throw Error("unknown landmark source '" + name + "' (dataset, projected or mapped)");
}

std::string landmark_source_name(LandmarkSource s) {
  switch (s) {
    case LandmarkSource::Dataset: return "dataset";
    case LandmarkSource::Projected: return "projected";
    case LandmarkSource::Mapped: return "mapped";
  }
  return "?";
}

InputNorm parse_input_norm(const std::string& name) {
  if (name == "standardise") return InputNorm::Standardise;
  if (name == "scaled") return InputNorm::Scaled;
  throw Error("unknown input normalisation '" + name + "' (standardise or scaled)");
}

std::string input_norm_name(InputNorm n) { return n == InputNorm::Standardise ? "standardise" : "scaled"; }

LrSchedule parse_lr_schedule(const std::string& name) {
  if (name == "step") return LrSchedule::Step;
  if (name == "cosine") return LrSchedule::Cosine;
  throw Error("unknown learning-rate schedule '" + name + "' (step or cosine)");
}

std::string lr_schedule_name(LrSchedule s) { return s == LrSchedule::Step ? "step" : "cosine"; }

double learning_rate(const TrainConfig& c, int epoch) {
  if (c.lr_schedule == LrSchedule::Step) return c.lr * std::pow(0.5, epoch / c.lr_halve_every);
  return c.lr * 0.5 * (1.0 + std::cos(std::numbers::pi * epoch / c.epochs));
}

TrainConfig default_train_config() { return TrainConfig{}; }

TrainConfig parse_train_config(const std::string& text, const std::string& name, const fs::path& base_dir) {
  TrainConfig c;
  YamlSections doc(YamlMap::parse(text, name));
  for_each_setting(c, [&](const std::string& key, auto& member, bool) {
    auto [m, leaf] = doc.leaf(key);
    read_setting(m, leaf, member, base_dir);
  });
  doc.finish();
  c.source_text = text;
  try {
    validate(c);
  } catch (const Error& e) {
    throw Error(name + ": " + e.what());
  }
  return c;
}

TrainConfig load_train_config(const fs::path& file) {
  require_file(file, "config file");
  return parse_train_config(read_file(file), file.filename().string(), fs::absolute(file).parent_path());
}

void validate(const TrainConfig& c) {
  auto need = [](bool ok, const std::string& what) {
    if (!ok) throw Error("train config: " + what);
  };
  need(c.epochs >= 1, "epochs must be >= 1");
  need(c.batch >= 1, "batch must be >= 1");
  need(c.accumulate >= 1 && c.accumulate <= 4096, "accumulate must be in [1, 4096]");
  need(c.lr > 0, "lr must be > 0");
  need(c.lr_halve_every >= 1, "lr_halve_every must be >= 1");
  need(c.beta1 >= 0 && c.beta1 < 1 && c.beta2 >= 0 && c.beta2 < 1, "adam betas must be in [0,1)");
  need(c.eps > 0 && c.weight_decay >= 0 && c.decoupled_weight_decay >= 0 && c.decoupled_weight_decay * c.lr < 1,
       "adam eps must be > 0, weight_decay and decoupled_weight_decay >= 0 (and lr x decoupled < 1)");
  need(c.loss_all >= 0 && c.loss_active >= 0 && c.loss_all + c.loss_active > 0, "loss weights must be >= 0, not both 0");
  need(c.noise_iod >= 0 && c.noise_iod < 1, "noise_iod must be in [0,1)");
  need(c.landmarks != LandmarkSource::Mapped || !c.conventions.empty(),
       "landmarks: mapped needs the key 'conventions' (a file made by fxr conventions fit)");
  need(c.conventions_noise >= 0 && c.conventions_noise <= 10, "conventions_noise must be in [0,10]");
  need(c.val_fraction > 0 && c.test_fraction > 0 && c.val_fraction + c.test_fraction < 1,
       "split fractions must be > 0 and leave training data");
  need(c.threads >= 1 && c.threads <= 256, "threads must be in [1,256]");
  const std::string sizes = sizes_problem(c.sizes);
  need(sizes.empty(), "network." + sizes);
}

std::string sizes_problem(const NetworkSizes& s) {
  // The bounds keep a typo (hidden: 640000) from asking for gigabytes.
  for (const int v : {s.conv1, s.conv2, s.hidden, s.head_hidden, s.mlp_hidden}) {
    if (v < 1 || v > kMaxWidth) return "sizes (conv1, conv2, hidden, head_hidden, mlp_hidden) must be in [1, " + std::to_string(kMaxWidth) + "]";
  }
  if (s.kernel < 1 || s.kernel > 15 || s.kernel % 2 == 0) return "kernel must be odd and in [1, 15]";
  if (s.context < 0 || s.context > kMaxWidth) return "context must be in [0, " + std::to_string(kMaxWidth) + "]";
  return "";
}

std::string settings_key(const TrainConfig& c) {
  std::ostringstream s;
  s.precision(17);
  for_each_setting(c, [&](const std::string& key, const auto& member, bool keyed) {
    if (!keyed) return;
    s << key << '=';
    write_setting(s, member);
    s << '|';
  });
  if (c.lr_schedule == LrSchedule::Cosine) s << "epochs=" << c.epochs;  // the schedule's length
  return s.str();
}

std::string loss_label(const TrainConfig& c) {
  std::ostringstream s;
  s << "loss (";
  if (c.loss_all != 1) s << c.loss_all << ' ';
  s << "MSE";
  if (c.loss_active > 0) s << " + " << c.loss_active << " active MSE";
  s << ')';
  return s.str();
}

}  // namespace fxr::train
