#include "retarget/refine.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "core/landmarks.hpp"
#include "face/align.hpp"
#include "retarget/evaluate.hpp"
#include "retarget/pipeline.hpp"

namespace fxr::retarget {
namespace {
constexpr double kHeld = 1e9;  // a pull that keeps the network's weight

// How far target k opens the inner lips at weight 1: the mean over the three
// inner-lip pairs (61-67, 62-66, 63-65) of the upper point's rise less the
// lower's, in the mesh's units (+Y up).
double inner_lip_opening(const Character& c, size_t k) {
  const SparseTarget& t = c.targets[k];
  auto dy = [&](size_t landmark) {
    const uint32_t v = c.landmarks[landmark];
    const auto it = std::lower_bound(t.indices.begin(), t.indices.end(), v);
    return it != t.indices.end() && *it == v ? static_cast<double>(t.deltas[size_t(it - t.indices.begin())].y()) : 0.0;
  };
  return (dy(61) - dy(67) + dy(62) - dy(66) + dy(63) - dy(65)) / 3.0;
}
}

Refiner::Refiner(const Character& character, const std::vector<std::string>& names, train::Conventions conventions,
                 const RefineOptions& options, const std::vector<std::string>& held)
    : fit_(character, true, options.identity_modes),
      target_(target_indices(character, names)),
      names_(names),
      conventions_(std::move(conventions)),
      o_(options),
      rest_sum_(names.size(), 0.0) {
  if (!(o_.strength > 0 && std::isfinite(o_.strength))) throw Error("--refine-strength: a number > 0");
  if (!(o_.sparsity >= 0 && std::isfinite(o_.sparsity))) throw Error("refine sparsity: a number >= 0");
  // Held at the network's reading: the eyes' targets (blink, look, squint,
  // wide: the lids' few points are what the fit reads least reliably on real
  // faces, a squint taken for identity; the eye modules replace blink and
  // gaze anyway) and jawOpen (the network reads it from the whole jaw
  // contour, r 0.93-0.95 with the lip gap on the three videos; the fit sees
  // the chin only and, freed, traded the jaw for the lips: franck's r 0.89).
  // The fit then gives the lips' own shapes the rest of the lips' motion.
  // The character's targets the model lacks stay held at 0, and `held`
  // (the image modules' targets) at their reader's weight.
  strengths_.assign(fit_.targets(), kHeld);
  for (const size_t k : target_) {
    const std::string& n = character.targets[k].name;
    if (!n.starts_with("eye") && n != "jawOpen") strengths_[k] = o_.strength;
  }
  offset_.resize(names.size());
  for (size_t m = 0; m < names.size(); ++m) {
    const bool given = std::find(held.begin(), held.end(), names[m]) != held.end();
    if (given) strengths_[target_[m]] = kHeld;
    offset_[m] = !given && !eye_module_target(names[m]);
  }
}

bool Refiner::refine(const float* aligned, const render::Pose& pose, std::vector<float>& weights, bool learn) {
  // Back from the detector's conventions to the mesh's: p with map(p) = q,
  // by fixed-point steps (the offset is a function of the pose and, with
  // shape modes, varies slowly with the points).
  const float angles[3] = {static_cast<float>(pose.yaw_deg), static_cast<float>(pose.pitch_deg),
                           static_cast<float>(pose.roll_deg)};
  float mesh[kLandmarkFloats], mapped[kLandmarkFloats];
  std::copy_n(aligned, kLandmarkFloats, mesh);
  for (int step = 0; step < 2; ++step) {
    conventions_.map(mesh, angles, mapped);
    for (size_t i = 0; i < kLandmarkFloats; ++i) mesh[i] = aligned[i] - (mapped[i] - mesh[i]);
  }
  // The actor's neutral: a quiet frame's landmarks against the character's
  // neutral under the same camera are identity (and the detector's habits on
  // this face), not expression.
  double share = 0;  // of the refinement kept: 0 with no actor neutral yet
  bool quiet = false;
  if (learn) {
    // Judged on the network's own targets: a module's held reading of a
    // resting face (a moustache read as a raised lip) would otherwise keep
    // every frame from being quiet, and its rest offset from learning it.
    std::vector<float> own;
    double largest = 0;
    for (size_t m = 0; m < weights.size(); ++m) {
      if (!offset_[m]) continue;
      own.push_back(weights[m]);
      largest = std::max(largest, static_cast<double>(weights[m]));
    }
    const double gap = lip_gap(face::points_from(aligned));
    quiet = top5_of(std::move(own)) < o_.quiet_top5 && largest < o_.quiet_max && gap < o_.quiet_lip_gap;
    if (quiet) {
      const std::vector<float> neutral(fit_.targets(), 0.0f);
      const std::vector<float> base = fit_.project(mesh, neutral.data());
      for (size_t i = 0; i < kLandmarkFloats; ++i) neutral_sum_[i] += static_cast<double>(mesh[i] - base[i]);
      quiet_ += 1;
    }
    share = quiet_ / (quiet_ + o_.prior_frames);
    for (size_t i = 0; i < kLandmarkFloats; ++i) {
      mesh[i] -= static_cast<float>(neutral_sum_[i] / (quiet_ + o_.prior_frames));
    }
  } else {
    share = 1;
  }
  std::vector<float> start(fit_.targets(), 0.0f);
  for (size_t m = 0; m < target_.size(); ++m) start[target_[m]] = weights[m];
  train::FitPrior prior;
  prior.weights = start.data();
  prior.strength = o_.strength;
  prior.strengths = strengths_.data();
  prior.sparsity = o_.sparsity;
  if (!learn) prior.identity_strength = o_.identity_strength;
  const std::vector<float> w = fit_.solve(mesh, prior);
  for (size_t m = 0; m < target_.size(); ++m) {
    weights[m] += static_cast<float>(share) * (w[target_[m]] - weights[m]);
  }
  if (learn && o_.rest_offset) {
    for (size_t m = 0; m < weights.size(); ++m) {
      if (quiet) rest_sum_[m] += static_cast<double>(weights[m]);
      if (!offset_[m]) continue;
      weights[m] = static_cast<float>(off_rest(static_cast<double>(weights[m]), rest_sum_[m], quiet_, o_));
    }
  }
  return quiet;
}

std::optional<MouthCloseFold> MouthCloseFold::make(const Character& character, const std::vector<std::string>& names) {
  const auto jaw = index_of(names, "jawOpen"), close = index_of(names, "mouthClose");
  if (!jaw || !close) return std::nullopt;
  const std::vector<size_t> t = target_indices(character, {"jawOpen", "mouthClose"});
  const double open = inner_lip_opening(character, t[0]), shut = inner_lip_opening(character, t[1]);
  if (!(open > 0 && shut < 0)) return std::nullopt;
  MouthCloseFold f;
  f.jaw_ = *jaw;
  f.close_ = *close;
  f.close_per_jaw_ = -shut / open;
  return f;
}

void MouthCloseFold::apply(std::vector<float>& weights) const {
  float& jaw = weights[jaw_];
  float& close = weights[close_];
  jaw = std::max(0.0f, jaw - static_cast<float>(close_per_jaw_) * close);
  close = 0;
}

double off_rest(double w, double rest_sum, double quiet_frames, const RefineOptions& o) {
  const double rest = std::min(0.9, rest_sum / (quiet_frames + o.prior_frames));
  return std::max(0.0, (w - rest) / (1 - rest));
}

train::Conventions refine_conventions(const std::filesystem::path& conventions_file, const std::string& run) {
  if (conventions_file.empty()) {
    throw Error(run + ": --refine map needs the run's conventions.json (train with --landmarks mapped, or with "
                      "--conventions for any source), or pass --refine none");
  }
  return train::Conventions::load(conventions_file);
}

}  // namespace fxr::retarget
