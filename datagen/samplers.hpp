#pragma once
// Random draws for one synthetic sample: a natural head pose and a reasonable
// expression. Pure functions of an Rng, so sample i depends only on (seed, i).
#include <vector>

#include "core/character.hpp"
#include "core/random.hpp"
#include "datagen/config.hpp"
#include "datagen/reasonable.hpp"
#include "render/camera.hpp"

namespace fxr::datagen {

class PoseSampler {
 public:
  // Loads the bank when spec.source is Bank; throws on a bad CSV.
  explicit PoseSampler(const PoseSpec& spec);
  render::Pose sample(Rng& rng) const;
  size_t bank_size() const { return bank_.size(); }

 private:
  PoseSpec spec_;
  std::vector<render::Pose> bank_;
};

class ExpressionSampler {
 public:
  // Throws when the Reasonable Array cannot give max_active compatible targets.
  // `boost`: spec.boost's target indices (boost_fraction of the samples start
  // from one of them).
  // `together`: spec.together's sets as target indices (each pairwise
  // reasonable and at most max_active; throws otherwise).
  ExpressionSampler(const ExpressionSpec& spec, const ReasonableArray& reasonable, std::vector<size_t> boost = {},
                    std::vector<std::vector<size_t>> together = {});
  // Active targets with weights in (0, 1], at most max_active, pairwise
  // reasonable, dependencies satisfied; sorted by target index.
  Weights sample(Rng& rng) const;

 private:
  ExpressionSpec spec_;
  const ReasonableArray& reasonable_;
  std::vector<double> count_cdf_;
  std::vector<size_t> boost_;
  std::vector<std::vector<size_t>> together_;
};

}  // namespace fxr::datagen
