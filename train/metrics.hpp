#pragma once
// Test-split metrics for predicted blendshape weights, and the non-learned
// least-squares baseline every learned model is compared with.
#include <memory>
#include <string>
#include <vector>

#include "core/character.hpp"
#include "core/dataset.hpp"
#include "face/align.hpp"

namespace fxr::train {

struct Metrics {
  size_t samples = 0;
  double mse_all = 0;     // mean over samples and targets of (pred - truth)^2
  double mse_active = 0;  // the same over entries whose truth is > 0
  std::vector<double> per_target;  // mean squared error per target
  // R2 = 1 - MSE / variance of the truth on these samples (0: no better than
  // predicting their mean; NaN for a target that never varies), the median
  // over targets, and the "learned" targets: R2 > kLearnedR2.
  std::vector<double> per_target_r2;
  double median_r2 = 0;
  int learned = 0;
  // Landmark reprojection error (px^2 in the align frame): the sample's face
  // at its pose with the predicted and with the true weights, both projected
  // and aligned to the template, mean squared point distance. The synthetic
  // counterpart of the paper's landmark-similarity metric. -1 when not computed.
  double reprojection = -1;
  std::vector<double> reprojection_per_region;  // same, per landmark region (regions.yaml order)
};

// A target counts as learned when its R2 on the test split is above this.
inline constexpr double kLearnedR2 = 0.5;

// The mean of each target's weight over the samples (K values; zeros when
// there are none).
std::vector<double> mean_weights(const Dataset& d, const std::vector<size_t>& samples);

// The alignment a dataset was made with (its template and fit points: all 68
// when its align_all_points setting is on, else face::rigid_landmarks()).
face::AlignmentTemplate dataset_template(const Dataset& d);

// Weight errors of `pred` (samples.size() x K) against the dataset's weights.
// Throws fxr::Error when pred has another size. The median R2 skips NaN targets
// (0 when all are).
Metrics weight_errors(const Dataset& d, const std::vector<size_t>& samples, const std::vector<float>& pred);
// The same for any weights: `truth` and `pred` both samples x k, row-major
// (the reprojection is not computed). Throws fxr::Error when their sizes differ.
Metrics weight_errors(const std::vector<float>& truth, const std::vector<float>& pred, size_t k);

// Adds the reprojection error to `e`. `character` must be the one the
// dataset was made with (its identity modes rebuild each sample's face).
// `regions` are point lists for the per-region figures. Requires: pred of
// samples.size() x K, region points in [0, 68). Throws fxr::Error when the
// character lacks one of the dataset's blendshapes (matched by name), has no
// identity modes for a dataset of random identities, or the recorded config
// does not parse. Ensures: the figures do not depend on `threads`.
void add_reprojection(Metrics& e, const Dataset& d, const std::vector<size_t>& samples,
                      const std::vector<float>& pred, const Character& character,
                      const std::vector<std::vector<int>>& regions, unsigned threads = 0);

// Box-constrained least squares of the weights to aligned landmarks with the
// character's own linear landmark model: its 3D landmark vertices plus each
// target's displacement of them, seen by a scaled orthographic camera fitted
// jointly (so head pose is explained by the camera, not by blendshapes).
// Alternates the camera fit (affine least squares, projected onto a scaled
// rotation) and the weights (exact coordinate descent, weights in [0,1]).
// The jaw contour (0-16) is left out: on a turned head it is a silhouette,
// not fixed vertices. Identity is unknown to it, as to the network, unless
// it is made with identity modes (below).
//
// With a prior (retarget's MAP refinement) it minimises, from the prior's
// weights, 1/2 |residual|^2 + strength/2 |w - prior|^2 + the L1 term: the
// fit that gives a network's reading the size the landmarks show, while a
// target the landmarks do not see stays where the network put it.
struct FitPrior {
  const float* weights = nullptr;  // K, the character's target order: the start and the pull's centre
  double strength = 0;             // px^2 of the 128 frame per unit weight^2, > 0
  const double* strengths = nullptr;  // K: per target instead of `strength` (a huge one holds a target)
  double sparsity = -1;            // L1 weight (px^2 per unit weight); < 0: the baseline's
  int rounds = 3;                  // camera / weight alternations
  // The face's own shape, with identity modes: each coefficient (in the
  // modes' standard deviations, start 0) is drawn towards 0 by
  // identity_strength/2 c^2 (px^2 of the 128 frame), within +-3, no L1.
  // 0: the modes are held at 0 (the character's own face).
  double identity_strength = 0;
};

class LeastSquaresBaseline {
 public:
  // `chin`: the chin's contour points (6-10) are fitted too: they tell how
  // far the jaw dropped, which the lips alone do not (jawOpen with
  // mouthClose parts them as little as a smaller jawOpen).
  // `identity_modes`: the character's first that many identity modes join
  // the fit as free shape (FitPrior::identity_strength); throws fxr::Error
  // when the character has fewer.
  explicit LeastSquaresBaseline(const Character& character, bool chin = false, size_t identity_modes = 0);
  // aligned: 68*2 floats -> K weights, each in [0, 1], in the character's target
  // order. Thread-safe (const, no shared state).
  std::vector<float> solve(const float* aligned) const;
  std::vector<float> solve(const float* aligned, const FitPrior& prior) const;
  // The model's inner landmarks (17-67) at weights `w` (K, character order),
  // seen by the camera fitted to `aligned`: 68*2 floats, the points not
  // fitted copied from `aligned`.
  std::vector<float> project(const float* aligned, const float* w) const;
  size_t targets() const { return k_; }
  // `landmarks`: 136 floats per dataset sample, indexed by `samples` -> samples.size()
  // x K. Throws fxr::Error unless d's blendshapes are the character's, in order.
  std::vector<float> solve_all(const Dataset& d, const std::vector<float>& landmarks,
                               const std::vector<size_t>& samples) const;

 private:
  size_t k_;
  size_t m_ = 0;                          // identity modes, columns k_ .. k_ + m_ - 1
  std::vector<std::string> names_;        // the character's targets
  std::vector<Eigen::Vector3d> points_;  // the fitted landmarks of the neutral (ids_)
  std::vector<Eigen::Vector3d> deltas_;  // [column * points + j]: the targets', then the modes'
  std::vector<size_t> ids_;              // the landmark of each point
  // sum_j D_aj D_bj^T, [a * (k + m) + b]: the weight gram under any camera C is
  // sum of (C^T C) .* these, independent of the point count.
  std::vector<Eigen::Matrix3d> second_moments_;
};

}  // namespace fxr::train
