#pragma once
// What a run's network is fed: the landmarks of the configured source
// (dataset, projected or mapped), aligned the way real footage is (a
// similarity fitted on the points themselves), with the training noise.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/dataset.hpp"
#include "core/random.hpp"
#include "face/align.hpp"
#include "train/conventions.hpp"
#include "train/train_config.hpp"

namespace fxr::train {

// Throws fxr::Error naming `what` and the sample (index / per_sample) at the
// first NaN or infinity in v.
void check_finite(std::span<const float> v, const std::string& what, size_t per_sample);

// Streams of the evaluation noise of mapped points (validation, test).
inline constexpr uint64_t kValStream = 1ULL << 42, kTestStream = 1ULL << 43;

class RunInputs {
 public:
  // `conventions` must outlive this and be non-null for LandmarkSource::Mapped.
  RunInputs(const Dataset& d, const TrainConfig& cfg, const face::AlignmentTemplate& t, const Conventions* conventions);

  // Inputs to score samples with (validation, test): no training noise.
  // Mapped points carry one draw of the detector's noise that depends only
  // on (seed, stream, sample), as real detector points carry theirs.
  std::vector<float> evaluation(const std::vector<size_t>& samples, uint64_t stream) const;
  // One epoch's training inputs for the samples in `order` (136 floats each
  // into out), noise drawn in order from `rng`.
  void training(const std::vector<size_t>& order, Rng& rng, float* out) const;
  // Per-coordinate mean and std (136 each) of the noise-free inputs of
  // `samples`; a std below 1e-3 px is raised to it.
  void statistics(const std::vector<size_t>& samples, std::vector<float>& mean, std::vector<float>& std) const;

 private:
  // Sample i before noise: for dataset and projected already aligned, for
  // mapped in the detector's conventions, to be aligned after the noise.
  const float* base(size_t i) const { return &base_[i * kLandmarkFloats]; }
  void finish(float* p, bool noisy, Rng& rng) const;

  const TrainConfig& cfg_;
  const face::AlignmentTemplate tmpl_;  // a copy: callers pass temporaries
  const Conventions* conventions_;
  std::vector<float> own_;  // realigned projected points (projected, mapped)
  std::vector<float> base_;
};

}  // namespace fxr::train
