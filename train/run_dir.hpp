#pragma once
// The run directory fxr train writes and Model reads (internal to train/):
// model.json's training parts (run_meta.hpp: the rest), the checkpoints (last.pt: model and Adam;
// best.pt: the model) and rank 0's check before a run starts or resumes.
// Errors name the file at fault.
#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "core/dataset.hpp"
#include "face/align.hpp"
#include "train/checkpoint.hpp"
#include "train/metrics.hpp"
#include "train/network.hpp"
#include "train/run_meta.hpp"
#include "train/trainer.hpp"

namespace fxr::train {

// model.json's training entries.
nlohmann::json log_json(const std::vector<EpochLog>& log);
std::vector<EpochLog> log_from(const nlohmann::json& a);
// log.csv, curves.png and metrics.json.
std::string log_csv(const std::vector<EpochLog>& log);
void write_curves(const std::filesystem::path& file, const std::vector<EpochLog>& log, const std::string& title,
                  const std::string& loss);
nlohmann::json evaluation_json(const Metrics& e, const std::vector<std::string>& names,
                               const std::vector<std::string>& region_names);

// Checkpoints. The loaders throw fxr::Error naming `file` when the bytes are
// not the ones `hashes` records (read_checkpoint), not a torch archive, or do
// not fit the network.
std::string archive_bytes(torch::serialize::OutputArchive& a);
void load_archive(torch::serialize::InputArchive& a, const std::filesystem::path& file, const CheckpointHashes& hashes);
void load_net(LandmarkNet& net, torch::serialize::InputArchive& a, const std::filesystem::path& file,
              const std::string& variant);
// Model and optimizer state, as last.pt holds it.
std::string state_bytes(LandmarkNet& net, const FusedAdam& adam);
void load_state(const std::string& bytes, const std::filesystem::path& file, const std::string& variant,
                LandmarkNet& net, FusedAdam& adam);

// What rank 0 found in the run directory, for the others.
struct RunStart {
  nlohmann::json meta;               // model.json of the run resumed; null when new
  std::string state;        // last.pt's bytes when resumed
};

// Rank 0's check of the run directory: one run per directory, resumed only
// with the same variant, data, config and parts per step (ranks x accumulate).
// A new run gets the directory made and its model.json checked writable.
RunStart open_run(const RunFiles& files, const TrainOptions& opts, const std::string& variant,
                  const std::string& data_hash, const std::string& key, int parts);

// The character for the reprojection metric and the run's record: the one
// given, else the dataset's own (by name and hash) beside the dataset or in
// data/characters; none found: empty, with a warning.
std::filesystem::path run_character(const TrainOptions& opts, const Dataset& d);

}  // namespace fxr::train
