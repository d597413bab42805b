#pragma once
// The grouping ablation (none / conv / full on one dataset and seed, plus the
// least-squares and mean-weights references) and the domain study (`full`
// trained on datasets that differ in one factor, tested on unseen identities).
#include <filesystem>

#include "train/trainer.hpp"

namespace fxr::train {

struct AblationOptions {
  std::filesystem::path data, out, character;
  TrainConfig config;       // variant is set per run
  bool resume = false;      // reuse finished runs, continue unfinished ones
  unsigned parallel = 2;    // runs trained at once (each on one torch thread)
  // scripts/reference_train.py: its plain-MLP reference (PyTorch) is trained
  // on the same split and landmark source and joins the table; empty: none.
  std::filesystem::path reference_script;
};

// Trains OUT/none, OUT/conv, OUT/full (and the reference into
// OUT/mlp_reference.json) and writes OUT/ablation.md, OUT/ablation.csv and
// OUT/curves.png.
void run_ablation(const AblationOptions& opts);

struct DomainOptions {
  std::filesystem::path data;       // the reference dataset (detector landmarks, random identities)
  std::filesystem::path same_face;  // the same settings with identity sigma 0 (empty: row skipped)
  std::filesystem::path unseen;     // test set: other identity seeds
  std::filesystem::path conventions;  // for a 'mapped' row (empty: row skipped)
  std::filesystem::path out, character;
  TrainConfig config;
  bool resume = false;
  unsigned parallel = 2;
};

// Trains OUT/<factor> runs and writes OUT/domain.md and OUT/domain.csv.
void run_domain(const DomainOptions& opts);

}  // namespace fxr::train
