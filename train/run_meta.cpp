#include "train/run_meta.hpp"

#include <climits>
#include <cmath>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/hash.hpp"
#include "core/landmarks.hpp"
#include "train/train_config.hpp"

namespace fxr::train {

namespace fs = std::filesystem;
using json = nlohmann::json;

json read_json(const fs::path& file) {
  try {
    return json::parse(read_file(file));
  } catch (const json::exception& e) {
    throw Error(file.string() + ": not valid JSON (" + e.what() + ")");
  }
}

void write_json(const fs::path& file, const json& j) { write_file_atomic(file, j.dump(1) + "\n"); }

// One list of fields: model.json's "network" entry.
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(NetworkSizes, conv1, conv2, kernel, hidden, head_hidden, mlp_hidden, context, symmetric)

json sizes_json(const NetworkSizes& s) { return s; }

int whole_number(const json& v, const std::string& what, int64_t lo, int64_t hi) {
  const bool whole = v.is_number_integer() && (v.is_number_unsigned() ? v.get<uint64_t>() <= uint64_t(INT64_MAX) : true);
  if (!whole || v.get<int64_t>() < lo || v.get<int64_t>() > hi) {
    throw Error(what + " must be a whole number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  }
  return static_cast<int>(v.get<int64_t>());
}

NetworkSizes sizes_from(const json& j) {
  for (const char* key : {"conv1", "conv2", "kernel", "hidden", "head_hidden", "mlp_hidden", "context"}) {
    whole_number(j.at(key), std::string("network ") + key, INT_MIN, INT_MAX);  // then sizes_problem's bounds
  }
  const auto s = j.get<NetworkSizes>();
  if (const std::string problem = sizes_problem(s); !problem.empty()) throw Error("network " + problem);
  return s;
}

json template_json(const face::AlignmentTemplate& t) {
  json pts = json::array();
  for (const auto& p : t.points) pts.push_back({p.x(), p.y()});
  return {{"size", t.size}, {"points", pts}, {"fit_indices", t.fit_indices}};
}

face::AlignmentTemplate template_from(const json& j) {
  face::AlignmentTemplate t;
  t.size = whole_number(j.at("size"), "alignment size", 16, 4096);
  if (j.at("points").size() != t.points.size()) throw Error("alignment needs 68 points");
  for (size_t i = 0; i < t.points.size(); ++i) {
    const json& p = j.at("points").at(i);
    if (p.size() != 2) throw Error("alignment points are [x, y] pairs");
    t.points[i] = face::Vec2(p.at(0).get<float>(), p.at(1).get<float>());
    if (!t.points[i].allFinite()) throw Error("alignment points must be finite");
  }
  // A similarity needs two points; an index names one of the 68.
  const json& fit = j.at("fit_indices");
  if (!fit.is_array() || fit.size() < 2) throw Error("alignment fit_indices needs at least 2 landmarks");
  for (const json& i : fit) t.fit_indices.push_back(whole_number(i, "alignment fit_indices", 0, kNumLandmarks - 1));
  return t;
}

int64_t integer_entry(const json& meta, const char* key) {
  return meta.is_object() && meta.contains(key) && meta[key].is_number_integer() ? meta[key].get<int64_t>() : 0;
}

CheckpointHashes checkpoint_hashes_from(const json& meta, const fs::path& file) {
  if (!meta.is_object() || !meta.contains("checkpoints")) return {};
  const json& c = meta["checkpoints"];
  const std::string bad = file.string() + ": 'checkpoints' must map checkpoint names to hashes";
  if (!c.is_object()) throw Error(bad);
  CheckpointHashes out;
  for (const auto& [name, hash] : c.items()) {
    if (!hash.is_string()) throw Error(bad);
    out[name] = hash.get<std::string>();
  }
  return out;
}

std::string checkpoint_hash(const std::string& bytes) { return hex(fnv1a(bytes)); }

std::string read_checkpoint(const fs::path& file, const CheckpointHashes& hashes) {
  std::string bytes = read_file(file);
  const auto it = hashes.find(file.filename().string());
  if (it != hashes.end() && it->second != checkpoint_hash(bytes)) {
    throw Error(file.string() + ": not the checkpoint model.json records (corrupt, or replaced since training; "
                "restore it or train again)");
  }
  return bytes;
}

RunMeta read_run_meta(const RunFiles& files) {
  const fs::path& run = files.dir;
  if (!fs::is_directory(run)) throw Error(run.string() + ": no such run directory (made by fxr train)");
  if (!fs::exists(files.model())) throw Error(run.string() + ": no model.json (not a run directory made by fxr train)");
  const json meta = read_json(files.model());
  const std::string file = files.model().string();
  if (!meta.is_object()) throw Error(file + ": not a run's model.json (not an object)");
  if (const int64_t format = integer_entry(meta, "format"); format != kRunFormat) {
    throw Error(run.string() + ": a run of an older fxr (run format " + std::to_string(format) +
                ", this fxr reads " + std::to_string(kRunFormat) + "); train it again");
  }
  RunMeta m;
  std::string regions_yaml;
  // An entry missing, mistyped (json's errors) or out of range (the parts'
  // own errors) is the file's.
  try {
    m.variant = parse_variant(meta.at("variant"));
    m.output = parse_output(meta.at("output"));
    m.names = meta.at("blendshape_names").get<std::vector<std::string>>();
    m.alignment = template_from(meta.at("alignment"));
    regions_yaml = meta.at("regions_yaml");
    m.sizes = sizes_from(meta.at("network"));
    m.data_hash = meta.at("data_hash");
    m.character = meta.value("character", "");
    if (meta.contains("character_file") && meta["character_file"].is_string()) {
      m.character_file = meta["character_file"].get<std::string>();
    }
    if (meta.contains("conventions") && meta["conventions"].is_string()) {
      m.conventions_file = files.dir / meta["conventions"].get<std::string>();
    }
    m.landmarks = parse_landmark_source(meta.value("landmarks", "dataset"));
    if (meta.contains("seed")) {
      // Not get<>() on any number: a double past uint64's range is undefined
      // behaviour (whole_number's note above).
      if (!meta["seed"].is_number_unsigned()) throw Error("seed must be a whole number >= 0");
      m.seed = meta["seed"].get<uint64_t>();
    }
    m.config_yaml = meta.value("config_yaml", "");
  } catch (const json::exception& e) {
    throw Error(file + ": " + e.what());
  } catch (const Error& e) {
    throw Error(file + ": " + e.what());
  }
  m.checkpoints = checkpoint_hashes_from(meta, files.model());
  m.regions = parse_region_map(regions_yaml, file + " regions", m.names);  // its errors name it
  if (fs::exists(files.split())) {
    const json s = read_json(files.split());
    auto indices = [&](const char* part) {
      const json& a = s.at(part);
      if (!a.is_array()) throw Error(std::string(part) + " is not a list");
      std::vector<size_t> out;
      for (const json& i : a) out.push_back(static_cast<size_t>(whole_number(i, "a sample index", 0, INT_MAX)));
      return out;
    };
    try {
      m.split = {indices("train"), indices("val"), indices("test")};
    } catch (const json::exception& e) {
      throw Error(files.split().string() + ": not a run's split (" + e.what() + ")");
    } catch (const Error& e) {
      throw Error(files.split().string() + ": not a run's split (" + e.what() + ")");
    }
  }
  return m;
}

}  // namespace fxr::train
