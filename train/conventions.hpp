#pragma once
// The detector's conventions: where dlib puts the 68 points on a face,
// relative to the mesh's exactly projected landmark vertices. A detector on
// our renders responds to little of an expression (design brief), while the
// projected points keep all of it but follow the mesh's conventions (a jaw
// contour ~7% narrower, lips ~1 px off), which real faces read as expression.
// Mapped landmarks are the projected points moved into the detector's
// conventions, plus noise with the detector's residual statistics: the
// expression of the mesh in the frame real footage is seen in.
//
// Fitted on a dataset that holds both sets (detector /landmarks and
// /landmarks_projected, e.g. a few thousand detector samples), applied to
// any dataset of the same character and alignment template (e.g. a fast
// projected-only one).
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/dataset.hpp"
#include "core/random.hpp"

namespace fxr::train {

struct ConventionsOptions {
  // The offset of each coordinate is a polynomial of this degree in the head
  // pose (yaw, pitch, roll), plus |yaw| and |yaw| pitch from degree 2: the
  // jaw contour moves with the side the head turns to.
  int pose_degree = 3;
  // And linear in this many principal components of the projected shape (0:
  // pose only). The detector's under-response to expression on renders is
  // learned along with it, so this trades fidelity to the renders against
  // the mesh's full expression (docs/training.md, "Landmark sources").
  int shape_modes = 0;
  double holdout = 0.2;  // identity blocks held out to report the residual honestly
  // The noise's covariance: of the whole residual (false), or of what is left
  // of it once the true weights explain what they can (true). dlib on our
  // renders barely follows the expression, so the whole residual holds some
  // of it (0.94 of 3.13 px RMS on data/calibration.h5). Measured
  // (docs/training.md): true raises the test split (47-48 learned targets,
  // median R2 0.83-0.84 against 46 / 0.78) but not the real footage's
  // amplitude, within the spread of training seeds; hence off.
  bool expression_free_noise = false;
};

struct ConventionsReport {
  size_t samples = 0, held_out = 0;
  // Mean distance, px of the 128 frame, detector vs projected points (both
  // aligned on their own points): before mapping and after, on the fitted
  // and on the held-out identity blocks.
  double before_px = 0, after_px = 0, held_out_before_px = 0, held_out_after_px = 0;
  double noise_px = 0;  // RMS length of a noise draw per point
  double expression_px = 0;  // RMS per point of the residual's part the true weights explain
};

class Conventions {
 public:
  // Throws fxr::Error naming what is missing when `d` lacks detector
  // landmarks beside the projected ones.
  static Conventions fit(const Dataset& d, const ConventionsOptions& o);
  // Throws fxr::Error naming the file when it is not a conventions file.
  static Conventions load(const std::filesystem::path& file);
  void save(const std::filesystem::path& file) const;  // atomic

  // Refuses (fxr::Error, `what` first) a dataset of another character or
  // alignment template than the one fitted on.
  void check_dataset(const Dataset& d, const std::string& what) const;

  // projected: 136 floats aligned on their own points (align()); pose: yaw,
  // pitch, roll in degrees. out: where the detector would put them (in the
  // same frame; not re-aligned).
  void map(const float* projected, const float* pose, float* out) const;
  // Adds scale x one draw of the residual noise (136 floats).
  void add_noise(float* points, double scale, Rng& rng) const;

  const ConventionsReport& report() const { return report_; }
  const ConventionsOptions& options() const { return options_; }
  // What a training run keys on (the file's content).
  std::string fingerprint() const;

 private:
  std::vector<double> features(const float* projected, const float* pose) const;

  ConventionsOptions options_;
  std::string character_hash_, template_hash_, data_;
  std::vector<std::string> feature_names_;
  std::vector<float> shape_mean_;   // 136
  std::vector<float> shape_basis_;  // shape_modes x 136, rows scaled to unit variance
  std::vector<float> coefficients_; // features x 136
  std::vector<float> noise_factor_; // 136 x 136: noise = factor * z, z ~ N(0, I)
  ConventionsReport report_;
};

// The character's content hash recorded in a dataset ("name#fnv1a=HEX" ->
// "HEX"), and the alignment template's.
std::string character_hash(const Dataset& d);
std::string template_hash(const Dataset& d);

}  // namespace fxr::train
