#include "train/inputs.hpp"

#include <cmath>

#include "core/error.hpp"

namespace fxr::train {

void check_finite(std::span<const float> v, const std::string& what, size_t per_sample) {
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) {
      throw Error(what + ": sample " + std::to_string(i / per_sample) + " has a non-finite value (NaN or inf)");
    }
  }
}

RunInputs::RunInputs(const Dataset& d, const TrainConfig& cfg, const face::AlignmentTemplate& t,
                     const Conventions* conventions)
    : cfg_(cfg), tmpl_(t), conventions_(conventions) {
  if (cfg.landmarks == LandmarkSource::Dataset) {
    base_ = d.landmarks;
    return;
  }
  if (cfg.landmarks == LandmarkSource::Mapped && !conventions) throw Error("train: mapped landmarks need conventions");
  // Projected points are stored through the detector's similarity in a
  // detector dataset; fitted on themselves they are what an input would be.
  base_.resize(d.count * kLandmarkFloats);
  for (size_t i = 0; i < d.count; ++i) {
    face::write_points(face::align(face::points_from(&d.landmarks_projected[i * kLandmarkFloats]), t), &base_[i * kLandmarkFloats]);
    if (cfg.landmarks == LandmarkSource::Mapped) conventions->map(&base_[i * kLandmarkFloats], &d.pose[i * 3], &base_[i * kLandmarkFloats]);
  }
}

// Noise (when `noisy`) and alignment: detector-convention noise for mapped
// points, then isotropic noise of noise_iod x the outer eye-corner distance
// (in the aligned frame and re-aligned: the same distribution as before
// alignment, since alignment is a similarity fit), then the fit.
void RunInputs::finish(float* p, bool noisy, Rng& rng) const {
  const bool mapped = cfg_.landmarks == LandmarkSource::Mapped;
  if (noisy && mapped) conventions_->add_noise(p, cfg_.conventions_noise, rng);
  const bool iso = noisy && cfg_.noise_iod > 0;
  if (iso) {
    // face::eye_corner_distance on the flat floats (hypot: the bits runs have).
    const size_t r = 2 * face::kOuterEyeCorner[0], l = 2 * face::kOuterEyeCorner[1];
    const double iod = std::hypot(p[l] - p[r], p[l + 1] - p[r + 1]);
    const double sigma = cfg_.noise_iod * iod;
    for (size_t c = 0; c < kLandmarkFloats; ++c) p[c] += static_cast<float>(rng.normal(0.0, sigma));
  }
  if (iso || mapped) face::write_points(face::align(face::points_from(p), tmpl_), p);
}

std::vector<float> RunInputs::evaluation(const std::vector<size_t>& samples, uint64_t stream) const {
  std::vector<float> out(samples.size() * kLandmarkFloats);
  const bool mapped = cfg_.landmarks == LandmarkSource::Mapped;
  for (size_t s = 0; s < samples.size(); ++s) {
    float* p = &out[s * kLandmarkFloats];
    std::copy_n(base(samples[s]), kLandmarkFloats, p);
    if (mapped) {
      Rng rng(cfg_.seed, stream + samples[s]);
      conventions_->add_noise(p, cfg_.conventions_noise, rng);
      face::write_points(face::align(face::points_from(p), tmpl_), p);
    }
  }
  return out;
}

void RunInputs::training(const std::vector<size_t>& order, Rng& rng, float* out) const {
  for (size_t s = 0; s < order.size(); ++s) {
    float* p = out + s * kLandmarkFloats;
    std::copy_n(base(order[s]), kLandmarkFloats, p);
    finish(p, true, rng);
  }
}

void RunInputs::statistics(const std::vector<size_t>& samples, std::vector<float>& mean, std::vector<float>& std) const {
  std::vector<double> s(kLandmarkFloats, 0.0), s2(kLandmarkFloats, 0.0);
  Rng unused(0);
  for (size_t i : samples) {
    float p[kLandmarkFloats];
    std::copy_n(base(i), kLandmarkFloats, p);
    finish(p, false, unused);
    for (size_t c = 0; c < kLandmarkFloats; ++c) {
      const auto v = static_cast<double>(p[c]);
      s[c] += v;
      s2[c] += v * v;
    }
  }
  const auto n = static_cast<double>(std::max<size_t>(1, samples.size()));
  mean.resize(kLandmarkFloats);
  std.resize(kLandmarkFloats);
  for (size_t c = 0; c < kLandmarkFloats; ++c) {
    const double m = s[c] / n;
    mean[c] = static_cast<float>(m);
    std[c] = static_cast<float>(std::max(1e-3, std::sqrt(std::max(0.0, s2[c] / n - m * m))));
  }
}

}  // namespace fxr::train
