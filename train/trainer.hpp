#pragma once
// Training a landmarks-to-weights network on an fxr dataset, the trained model
// ("run directory") and prediction with it. No torch in this header (the
// directory's files and checkpoints: train/run_dir.hpp, internal).
//
// A run directory holds:
//   model.json    variant, output, sizes, regions, blendshape names, alignment
//                 template, input statistics, landmark source, dataset hash,
//                 training config; epochs done, best epoch
//   conventions.json  the detector conventions a mapped run was trained with
//   split.json    the train/val/test sample indices (deterministic by seed)
//   last.pt       model + Adam state after the last finished epoch (--resume)
//   best.pt       the model of the epoch with the lowest validation loss
//   log.csv       one row per epoch; curves.png the same as a picture
//   metrics.json  test-split figures of best.pt (written when training ends)
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/dataset.hpp"
#include "face/align.hpp"
#include "train/metrics.hpp"
#include "train/regions.hpp"
#include "train/train_config.hpp"
#include "train/variant.hpp"

namespace fxr::train {

struct TrainOptions {
  std::filesystem::path data, out;
  // For the reprojection metric and the run's record; empty: the dataset's
  // own, found beside it or in data/characters (none: the metric is skipped).
  std::filesystem::path character;
  bool resume = false;
  bool quiet = false;       // no progress bar (tests, ablation)
  std::string log_prefix;   // prepended to per-epoch log lines
  // Data-parallel over processes (train/distributed.hpp's rendezvous): each
  // rank takes its slice of every global batch of batch x ranks samples and
  // gradients are summed every step; rank 0 alone touches the run directory
  // (its state reaches the others by broadcast). A rank that gets no answer
  // within timeout_s, or whose peer died, throws fxr::Error.
  bool distributed = false;
  int timeout_s = 300;
};

struct EpochLog {
  int epoch = 0;  // 1-based
  double loss = 0, loss_all = 0, loss_active = 0;  // training, mean over batches
  double val_loss = 0, val_mse = 0, lr = 0, samples_per_s = 0, seconds = 0;
};

struct TrainReport {
  std::vector<EpochLog> log;
  int best_epoch = 0;
  int64_t parameters = 0;
  double train_seconds = 0;  // epochs only, summed over runs when resumed
  Metrics test;          // rank 0's (the other ranks neither validate nor test)
  int rank = 0, ranks = 1;
};

// Trains (or resumes) into opts.out; throws fxr::Error with one clear line on
// bad input: blendshapes the regions file does not map, NaN landmarks, a
// conventions file of another character or template, a run of another
// variant, dataset, config or number of ranks in opts.out, or any run
// there without opts.resume.
TrainReport train(const TrainConfig& cfg, const TrainOptions& opts);

// The train/val/test split of a run (or of a dataset and config).
struct Split {
  std::vector<size_t> train, val, test;
};
// Whole identity blocks, fixed by cfg.seed, val_fraction and test_fraction: val
// and test at least one block each, every list ascending, together every sample
// once. Throws fxr::Error when too few blocks are left for a train part.
Split make_split(const Dataset& d, const TrainConfig& cfg);

// libtorch's intra-op threads for Model::predict (benchmarks compare runtimes
// on one thread each). Process-wide: training in the same process sets its own.
void set_torch_threads(int threads);

// A parameter or buffer of a trained network as plain floats (row-major).
struct NamedArray {
  std::string name;
  std::vector<int64_t> shape;
  std::vector<float> values;
};

// A trained model loaded from a run directory (best.pt).
class Model {
 public:
  // Throws fxr::Error when model.json is missing or malformed, or best.pt is
  // missing, unreadable, not the bytes model.json records, or does not fit the
  // network model.json describes.
  explicit Model(const std::filesystem::path& run);
  ~Model();
  Model(Model&&) noexcept;
  // aligned: n x 68 x 2 floats in the template frame -> n x K weights. Throws
  // fxr::Error naming the sample when a coordinate is not finite.
  std::vector<float> predict(const float* aligned, size_t n) const;
  // The inputs its trainer scored its test split with, for samples of `d`
  // (136 floats each, for predict): the run's landmark source (the dataset's
  // /landmarks; its /landmarks_projected realigned; those mapped through the
  // run's conventions with each sample's seeded evaluation noise), so any
  // dataset is read as the run's own test split was. Throws fxr::Error
  // naming `what` (the dataset) when a mapped run's conventions were fitted
  // on another character or alignment, as the trainer refuses it.
  std::vector<float> inputs(const Dataset& d, const std::string& what, const std::vector<size_t>& samples) const;
  const std::vector<std::string>& blendshape_names() const;
  // The frame its inputs must be aligned into (retargeting, ONNX metadata).
  const face::AlignmentTemplate& alignment() const;
  Variant variant() const;
  Output output() const;
  const RegionMap& regions() const;
  const NetworkSizes& sizes() const;
  const std::string& data_hash() const;  // of the dataset it was trained on
  // The character it was trained on: its record ("name#fnv1a=hash", from the
  // dataset) and the file the run found it in (empty when none was found).
  const std::string& character_record() const;
  const std::filesystem::path& character_file() const;
  // Its conventions.json when trained on mapped landmarks, else empty.
  const std::filesystem::path& conventions_file() const;
  // Every parameter and buffer by name (what the ONNX writer exports).
  std::vector<NamedArray> arrays() const;
  // Empty when the run has no split.json.
  const Split& split() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fxr::train
