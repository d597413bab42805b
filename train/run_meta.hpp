#pragma once
// A run directory's files and what its model.json (and split.json) say, read
// and checked without torch (internal to train/): the network to build, the
// frame and names of its inputs and outputs. Errors name the file at fault.
#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "face/align.hpp"
#include "train/regions.hpp"
#include "train/trainer.hpp"
#include "train/variant.hpp"

namespace fxr::train {

// 2: input statistics and the output function (format 1 runs scaled inputs
// by a constant and had no such buffers).
inline constexpr int kRunFormat = 2;

struct RunFiles {
  std::filesystem::path dir;
  std::filesystem::path model() const { return dir / "model.json"; }
  std::filesystem::path split() const { return dir / "split.json"; }
  std::filesystem::path last() const { return dir / "last.pt"; }
  std::filesystem::path best() const { return dir / "best.pt"; }
  std::filesystem::path log() const { return dir / "log.csv"; }
  std::filesystem::path curves() const { return dir / "curves.png"; }
  std::filesystem::path metrics() const { return dir / "metrics.json"; }
  std::filesystem::path per_target() const { return dir / "per_target.csv"; }
  std::filesystem::path conventions() const { return dir / "conventions.json"; }
  // A checkpoint of epoch `epochs` (epochs done) written before model.json
  // says so, renamed onto `file` after (see Training::checkpoint).
  std::filesystem::path staged(const std::filesystem::path& file, size_t epochs) const {
    return dir / (staged_prefix(file) + std::to_string(epochs));
  }
  // The name every stage of `file` starts with.
  static std::string staged_prefix(const std::filesystem::path& file) {
    std::string name = ".";  // appended, not "." + ...: GCC 12's -Wrestrict misfires on that
    name += file.filename().string();
    name += ".epoch-";
    return name;
  }
};

// An integer entry of model.json, or 0 when it is missing, of another type or
// the file is not an object (an older fxr's run, or an edited one).
int64_t integer_entry(const nlohmann::json& meta, const char* key);

// A JSON number as an int in [lo, hi], or fxr::Error "`what` must be a whole
// number in [lo, hi]". nlohmann's get<int> casts any number: it cuts a
// fraction, and a double past int's range is undefined behaviour (fuzz
// run_model_json found one), so every int fxr reads from a user's JSON comes
// through here.
int whole_number(const nlohmann::json& v, const std::string& what, int64_t lo, int64_t hi);

// model.json and its parts. read_json: one line naming a file that is not JSON.
nlohmann::json read_json(const std::filesystem::path& file);
void write_json(const std::filesystem::path& file, const nlohmann::json& j);  // atomically
nlohmann::json sizes_json(const NetworkSizes& s);
NetworkSizes sizes_from(const nlohmann::json& j);  // checked (sizes_problem)
nlohmann::json template_json(const face::AlignmentTemplate& t);
face::AlignmentTemplate template_from(const nlohmann::json& j);  // checked: finite points, fit indices in range

// model.json's record of its checkpoints' bytes (file name -> FNV-1a hex,
// written as an epoch commits), so that a corrupt or replaced checkpoint is
// refused before libtorch's parser sees it (tests/fuzz/known: that parser can
// allocate gigabytes for a few corrupt bytes). Empty for runs of an fxr that
// recorded none: their checkpoints are read unchecked.
using CheckpointHashes = std::map<std::string, std::string>;
// Throws fxr::Error naming the file unless `checkpoints` is absent or an
// object of strings.
CheckpointHashes checkpoint_hashes_from(const nlohmann::json& meta, const std::filesystem::path& file);
std::string checkpoint_hash(const std::string& bytes);
// The checkpoint's bytes. Throws fxr::Error naming the file when `hashes`
// records another hash for it.
std::string read_checkpoint(const std::filesystem::path& file, const CheckpointHashes& hashes);

// What Model needs of a run before its checkpoint.
struct RunMeta {
  Variant variant{};
  Output output{};
  std::vector<std::string> names;
  face::AlignmentTemplate alignment;
  RegionMap regions;
  NetworkSizes sizes;
  std::string data_hash, character;
  std::filesystem::path character_file;
  // The detector's conventions the run was trained in (mapped landmarks;
  // empty otherwise): its conventions.json, as model.json records it.
  std::filesystem::path conventions_file;
  // What its trainer fed the network (Model::inputs): the landmark source,
  // the seed and the config's text (model.json's landmarks, seed, config_yaml).
  LandmarkSource landmarks = LandmarkSource::Dataset;
  uint64_t seed = 1;
  std::string config_yaml;
  Split split;  // empty when the run has no split.json
  CheckpointHashes checkpoints;
};
// Throws fxr::Error naming the run or the file: no run there, a run of another
// format, a model.json whose entries are missing, mistyped or out of range, a
// split.json that is not index lists.
RunMeta read_run_meta(const RunFiles& files);

}  // namespace fxr::train
