#include "datagen/samplers.hpp"

#include <algorithm>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "datagen/pose_bank.hpp"

namespace fxr::datagen {
namespace {

double truncated_normal(Rng& rng, const AxisSpec& a) {
  if (a.sigma == 0 || a.limit == 0) return a.mean;
  for (int i = 0; i < 1000; ++i) {
    const double x = rng.normal(0, a.sigma);
    if (std::abs(x) <= a.limit) return a.mean + x;
  }
  return a.mean;  // limit far below sigma: practically never reached
}

double clamp_axis(double v, const AxisSpec& a) { return std::clamp(v, a.mean - a.limit, a.mean + a.limit); }

}  // namespace

PoseSampler::PoseSampler(const PoseSpec& spec) : spec_(spec) {
  if (spec.source == PoseSource::Bank) {
    if (spec.bank.empty()) throw Error("datagen: pose.source is bank but pose.bank is not set");
    bank_ = read_pose_bank(spec.bank);
  }
}

render::Pose PoseSampler::sample(Rng& rng) const {
  if (bank_.empty()) return {truncated_normal(rng, spec_.yaw), truncated_normal(rng, spec_.pitch), truncated_normal(rng, spec_.roll)};
  const render::Pose& b = bank_[std::min(bank_.size() - 1, static_cast<size_t>(rng.uniform() * double(bank_.size())))];
  const double j = spec_.bank_jitter_deg;
  return {clamp_axis(b.yaw_deg + rng.normal(0, j), spec_.yaw), clamp_axis(b.pitch_deg + rng.normal(0, j), spec_.pitch),
          clamp_axis(b.roll_deg + rng.normal(0, j), spec_.roll)};
}

ExpressionSampler::ExpressionSampler(const ExpressionSpec& spec, const ReasonableArray& reasonable,
                                     std::vector<size_t> boost, std::vector<std::vector<size_t>> together)
    : spec_(spec), reasonable_(reasonable), boost_(std::move(boost)), together_(std::move(together)) {
  for (const std::vector<size_t>& set : together_) {
    if (set.size() > static_cast<size_t>(spec.max_active)) {
      throw Error("datagen: expression.together: a set of " + std::to_string(set.size()) + " is more than max_active");
    }
    for (size_t a = 0; a < set.size(); ++a) {
      for (size_t b = a + 1; b < set.size(); ++b) {
        if (set[a] == set[b] || !reasonable.allowed(set[a], set[b])) {
          throw Error("datagen: expression.together: a set names a target twice or a pair the Reasonable Array forbids");
        }
      }
    }
  }
  double total = 0;
  for (double w : spec.count_weights) count_cdf_.push_back(total += w);
  for (double& c : count_cdf_) c /= total;
  // The largest count with non-zero probability must be reachable.
  int top = 0;
  for (int n = 1; n <= spec.max_active; ++n) {
    if (spec.count_weights[size_t(n - 1)] > 0) top = n;
  }
  const size_t possible = reasonable.max_compatible();
  if (possible < static_cast<size_t>(top)) {
    throw Error("datagen: the Reasonable Array allows at most " + std::to_string(possible) +
                " targets together, but expression.count_weights asks for " + std::to_string(top));
  }
}

Weights ExpressionSampler::sample(Rng& rng) const {
  const size_t k = reasonable_.size();
  std::vector<size_t> chosen;
  std::vector<float> w(k, 0.0f);
  // No draw without a boost or a set: datasets made before them keep their bytes.
  if (!together_.empty() && spec_.together_fraction > 0 && rng.uniform() < spec_.together_fraction) {
    const auto& set = together_[std::min(together_.size() - 1, static_cast<size_t>(rng.uniform() * double(together_.size())))];
    const double base = rng.uniform(spec_.min_value, 1.0);
    for (size_t t : set) {
      chosen.push_back(t);
      w[t] = static_cast<float>(std::max(spec_.min_value, base * rng.uniform(spec_.together_spread, 1.0)));
    }
  }
  if (chosen.empty() && !boost_.empty() && spec_.boost_fraction > 0 && rng.uniform() < spec_.boost_fraction) {
    chosen.push_back(boost_[std::min(boost_.size() - 1, static_cast<size_t>(rng.uniform() * double(boost_.size())))]);
  }
  if (chosen.empty() && rng.uniform() < spec_.neutral_fraction) return {};
  const double u = rng.uniform();
  int n = 1;
  while (n < spec_.max_active && u >= count_cdf_[size_t(n - 1)]) ++n;
  std::vector<size_t> candidates;
  for (int j = static_cast<int>(chosen.size()); j < n; ++j) {
    candidates.clear();
    for (size_t t = 0; t < k; ++t) {
      if (std::find(chosen.begin(), chosen.end(), t) != chosen.end()) continue;
      if (std::all_of(chosen.begin(), chosen.end(), [&](size_t c) { return reasonable_.allowed(c, t); })) {
        candidates.push_back(t);
      }
    }
    if (candidates.empty()) break;
    chosen.push_back(candidates[std::min(candidates.size() - 1, static_cast<size_t>(rng.uniform() * double(candidates.size())))]);
  }
  for (size_t t : chosen) {
    if (w[t] == 0) w[t] = static_cast<float>(rng.uniform(spec_.min_value, 1.0));
  }
  // Dependencies: weight(dep) <= weight(req). A missing requirement is added
  // (if it fits and is reasonable with the rest), else the dependent goes.
  for (const auto& [dep, req] : reasonable_.requires_rules()) {
    if (w[dep] == 0) continue;
    if (w[req] > 0) {
      w[req] = std::max(w[req], w[dep]);
      continue;
    }
    size_t active = 0;
    bool fits = true;
    for (size_t t = 0; t < k; ++t) {
      if (w[t] > 0) {
        ++active;
        fits = fits && reasonable_.allowed(t, req);
      }
    }
    if (fits && active < static_cast<size_t>(spec_.max_active)) {
      w[req] = static_cast<float>(rng.uniform(w[dep], 1.0));
      if (w[req] < w[dep]) w[req] = w[dep];
    } else {
      w[dep] = 0;
    }
  }
  Weights out;
  for (size_t t = 0; t < k; ++t) {
    if (w[t] > 0) out.emplace_back(t, w[t]);
  }
  return out;
}

}  // namespace fxr::datagen
