#pragma once
// The synthetic dataset generator. Sample i depends only on (seed, i): its
// draws come from Rng(seed, i) (and a fresh stream per replacement attempt),
// its identity from its block i / identity.every. Blocks of samples are the
// unit of work, of resume (one part file each) and of sharding.
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/character.hpp"
#include "core/dataset.hpp"
#include "core/image.hpp"
#include "datagen/config.hpp"

namespace fxr::datagen {

struct RunOptions {
  std::filesystem::path out;
  int shard = 0, shards = 1;      // --shard K/M
  bool resume = false;
  std::filesystem::path save_images;  // empty: none
  unsigned threads = 0;           // 0: all cores
  bool quiet = false;             // no progress output (tests)
};

struct RunReport {
  size_t samples = 0, generated = 0, resumed = 0;
  size_t failed_attempts = 0;     // detector misses replaced by new draws
  double seconds = 0;
  // Time split (seconds summed over workers).
  double t_render = 0, t_detect = 0, t_predict = 0, t_align = 0, t_write = 0;
};

class Generator {
 public:
  // `character_file` is recorded in the dataset (name + content hash).
  // Requires: `c` outlives the generator and was loaded from character_file (the
  // Blender backend imports the file). Throws fxr::Error for an invalid config, an
  // unreadable file or rules, identity.sigma > 0 without identity modes, or (detector
  // landmarks) no landmark model.
  Generator(const Character& c, const std::filesystem::path& character_file, DatagenConfig cfg);
  ~Generator();

  // Generates this run's share of samples into opts.out (atomically; part
  // files beside it make --resume possible after a kill). A shard is a range of
  // whole blocks. Throws fxr::Error for a bad shard, an unwritable out, a save_images
  // that is not a folder, an <out>.parts left without opts.resume or in use, a part
  // of another config, or a sample with no face in max_attempts draws. Ensures: on success
  // <out>.parts is gone; on failure the finished blocks' parts stay.
  RunReport run(const RunOptions& opts);

  // One sample, exactly as run() makes it; the image too (for `dataset show`).
  // Builds a renderer each call (slow: not for loops). Throws as run() on no face.
  struct Sample {
    Dataset data;  // count 1
    Image image;   // empty in projected-only mode
  };
  Sample sample(uint64_t index);

  // ceil(count / identity.every).
  size_t blocks() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The identity block of sample i, and the ICT identity coefficients of a
// block (all zero when identity.sigma is 0): how a sample's face is rebuilt
// outside the generator (the landmark reprojection metric).
// Requires: a validated cfg (identity.every >= 1). The coefficients are `modes`
// values fixed by (cfg.seed, identity.sigma, block).
uint64_t identity_block(const DatagenConfig& cfg, uint64_t sample);
std::vector<double> identity_coefficients(const DatagenConfig& cfg, uint64_t block, size_t modes);

// Concatenates shard files (any order) into the dataset one run would write.
// Throws fxr::Error when none is given, one is unreadable or from another run (config,
// seed, character, count or sources differ), or samples are missing or repeated.
void merge_shards(const std::vector<std::filesystem::path>& shards, const std::filesystem::path& out);

// Parses "K/M". Throws fxr::Error unless both are integers with 0 <= K < M.
std::pair<int, int> parse_shard(const std::string& text);

}  // namespace fxr::datagen
