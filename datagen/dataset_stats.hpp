#pragma once
// What `fxr dataset info` reports of a dataset: its record, and what its
// samples hold (detector misses and agreement, active targets, pose ranges).
#include <array>
#include <string>
#include <vector>

#include "core/dataset.hpp"

namespace fxr::datagen {

struct AxisStats {
  double min = 0, max = 0, mean = 0, sd = 0;
};

struct DatasetStats {
  size_t draws = 0;                // detector draws; misses = draws - count
  double landmark_error_px = 0;    // mean |detector - projected| point distance, image pixels
  double landmark_error_iod = 0;   // that over the mean outer eye-corner distance
  std::vector<size_t> active_hist;  // samples with c active targets, c = 0..targets
  std::vector<size_t> active;       // samples in which each target is active
  std::array<AxisStats, 3> pose;    // yaw, pitch, roll (degrees)
};

// Requires: d.count > 0 (throws fxr::Error otherwise).
DatasetStats dataset_stats(const Dataset& d);

// The report, lines ending in '\n'; `name` is how the file is named in it.
// A dataset with no samples gets its record only.
std::string dataset_report(const Dataset& d, const std::string& name);

}  // namespace fxr::datagen
