#include "train/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/error.hpp"
#include "core/parallel.hpp"
#include "datagen/config.hpp"
#include "datagen/generator.hpp"
#include "render/face_renderer.hpp"

namespace fxr::train {

face::AlignmentTemplate dataset_template(const Dataset& d) {
  face::AlignmentTemplate t;
  t.size = static_cast<int>(d.align_size);
  t.points = face::points_from(d.template_points.data());
  const auto it = d.settings.find("align_all_points");
  if (it != d.settings.end() && it->second > 0.5) {
    for (int j = 0; j < kNumLandmarks; ++j) t.fit_indices.push_back(j);
  } else {
    const auto rigid = face::rigid_landmarks();
    t.fit_indices.assign(rigid.begin(), rigid.end());
  }
  return t;
}

std::vector<double> mean_weights(const Dataset& d, const std::vector<size_t>& samples) {
  const size_t k = d.targets;
  std::vector<double> mean(k, 0.0);
  for (size_t s : samples)
    for (size_t t = 0; t < k; ++t) mean[t] += static_cast<double>(d.weights[s * k + t]);
  for (double& m : mean) m /= static_cast<double>(std::max<size_t>(1, samples.size()));
  return mean;
}

Metrics weight_errors(const std::vector<float>& truth, const std::vector<float>& pred, size_t k) {
  if (k == 0 || pred.size() != truth.size() || truth.size() % k) {
    throw Error("evaluate: prediction count does not match the samples");
  }
  const size_t count = truth.size() / k;
  Metrics e;
  e.samples = count;
  e.per_target.assign(k, 0.0);
  double all = 0, active = 0;
  size_t n_active = 0;
  std::vector<double> mean(k, 0.0);
  for (size_t s = 0; s < count; ++s) {
    for (size_t t = 0; t < k; ++t) {
      const double y = static_cast<double>(truth[s * k + t]);
      const double err = static_cast<double>(pred[s * k + t]) - y;
      all += err * err;
      e.per_target[t] += err * err;
      mean[t] += y;
      if (y > 0) {
        active += err * err;
        ++n_active;
      }
    }
  }
  const double n = static_cast<double>(std::max<size_t>(1, count));
  e.mse_all = all / (n * static_cast<double>(k));
  e.mse_active = n_active ? active / static_cast<double>(n_active) : 0.0;
  for (double& x : e.per_target) x /= n;
  for (double& x : mean) x /= n;
  std::vector<double> var(k, 0.0);
  for (size_t s = 0; s < count; ++s)
    for (size_t t = 0; t < k; ++t) var[t] += std::pow(static_cast<double>(truth[s * k + t]) - mean[t], 2) / n;
  std::vector<double> finite;
  for (size_t t = 0; t < k; ++t) {
    e.per_target_r2.push_back(var[t] > 0 ? 1.0 - e.per_target[t] / var[t] : std::nan(""));
    if (var[t] > 0) finite.push_back(e.per_target_r2.back());
    if (var[t] > 0 && e.per_target_r2.back() > kLearnedR2) ++e.learned;
  }
  if (!finite.empty()) {
    std::sort(finite.begin(), finite.end());
    const size_t m = finite.size() / 2;
    e.median_r2 = finite.size() % 2 ? finite[m] : 0.5 * (finite[m - 1] + finite[m]);
  }
  return e;
}

Metrics weight_errors(const Dataset& d, const std::vector<size_t>& samples, const std::vector<float>& pred) {
  const size_t k = d.targets;
  if (pred.size() != samples.size() * k) throw Error("evaluate: prediction count does not match the samples");
  std::vector<float> truth(samples.size() * k);
  for (size_t s = 0; s < samples.size(); ++s) std::copy_n(&d.weights[samples[s] * k], k, &truth[s * k]);
  return weight_errors(truth, pred, k);
}

void add_reprojection(Metrics& e, const Dataset& d, const std::vector<size_t>& samples,
                      const std::vector<float>& pred, const Character& character,
                      const std::vector<std::vector<int>>& regions, unsigned threads) {
  const size_t k = d.targets;
  const std::vector<size_t> target = target_indices(character, d.blendshape_names, "dataset");
  // The camera comes from the recorded config; seed, identity and size from
  // the file's own attributes (they hold even for datasets made in code).
  datagen::DatagenConfig cfg = datagen::parse_datagen_config(d.config, "the dataset's config", d.config_dir);
  cfg.seed = d.seed;
  const auto sigma = d.settings.find("identity_sigma");
  cfg.identity.sigma = sigma != d.settings.end() ? sigma->second : 0.0;
  const face::AlignmentTemplate tmpl = dataset_template(d);
  if (cfg.identity.sigma > 0 && character.identity_modes.empty()) {
    throw Error("evaluate: the dataset has random identities but the character has no identity modes");
  }
  // Samples sorted by identity block, so each worker rebuilds a face once a block.
  std::vector<size_t> order(samples.size());
  for (size_t s = 0; s < order.size(); ++s) order[s] = s;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return d.identity[samples[a]] < d.identity[samples[b]];
  });
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  const size_t chunks = std::min<size_t>(threads, std::max<size_t>(1, order.size()));
  std::vector<double> per_sample(samples.size()), per_region(samples.size() * regions.size());
  WorkerPool pool(static_cast<unsigned>(chunks));
  render::RenderConfig rc = cfg.render;
  rc.threads = 1;
  rc.width = rc.height = static_cast<int>(d.image_size);
  pool.parallel_for(chunks, [&](size_t c) {
    render::FaceRenderer renderer(character, rc);
    int64_t face_block = -1;
    const size_t lo = order.size() * c / chunks, hi = order.size() * (c + 1) / chunks;
    for (size_t o = lo; o < hi; ++o) {
      const size_t s = order[o], i = samples[s];
      if (cfg.identity.sigma > 0 && face_block != static_cast<int64_t>(d.identity[i])) {
        face_block = d.identity[i];
        renderer.set_face(identity_face(
            character, datagen::identity_coefficients(cfg, d.identity[i], character.identity_modes.size())));
      }
      const render::Pose pose{d.pose[3 * i], d.pose[3 * i + 1], d.pose[3 * i + 2]};
      auto aligned = [&](const float* w) {
        return face::align(renderer.project_landmarks(sparse_weights(w, k, target), pose).points, tmpl);
      };
      const face::Points68 a = aligned(&pred[s * k]), b = aligned(&d.weights[i * k]);
      double sum = 0;
      for (size_t j = 0; j < a.size(); ++j) sum += static_cast<double>((a[j] - b[j]).squaredNorm());
      per_sample[s] = sum / static_cast<double>(a.size());
      for (size_t r = 0; r < regions.size(); ++r) {
        double rs = 0;
        for (int j : regions[r]) rs += static_cast<double>((a[static_cast<size_t>(j)] - b[static_cast<size_t>(j)]).squaredNorm());
        per_region[s * regions.size() + r] = rs / static_cast<double>(std::max<size_t>(1, regions[r].size()));
      }
    }
  });
  double total = 0;
  for (double x : per_sample) total += x;
  e.reprojection = total / static_cast<double>(std::max<size_t>(1, samples.size()));
  e.reprojection_per_region.assign(regions.size(), 0.0);
  for (size_t s = 0; s < samples.size(); ++s)
    for (size_t r = 0; r < regions.size(); ++r) e.reprojection_per_region[r] += per_region[s * regions.size() + r];
  for (double& x : e.reprojection_per_region) x /= static_cast<double>(std::max<size_t>(1, samples.size()));
}

namespace {
constexpr size_t kFirstInner = 17;  // the jaw contour 0-16 is not fitted
// but for the chin with `chin`: it alone tells a dropped jaw from parted lips.
constexpr int kFirstChin = 6, kLastChin = 10;
// L1 penalty on the weights (px^2 of the 128 frame, half-squared residual).
// Without it the many near-collinear targets explain the camera model's
// ~1 px perspective error with large weights of targets that barely move a
// landmark (eyeLook*, the brow pairs); expressions are sparse anyway.
constexpr double kSparsity = 5.0;
}

LeastSquaresBaseline::LeastSquaresBaseline(const Character& character, bool chin, size_t identity_modes)
    : k_(character.targets.size()), m_(identity_modes) {
  if (m_ > character.identity_modes.size()) {
    throw Error("least squares: " + std::to_string(m_) + " identity modes asked, the character has " +
                std::to_string(character.identity_modes.size()));
  }
  for (const auto& t : character.targets) names_.push_back(t.name);
  if (chin) {
    for (int i = kFirstChin; i <= kLastChin; ++i) ids_.push_back(static_cast<size_t>(i));
  }
  for (size_t i = kFirstInner; i < kNumLandmarks; ++i) ids_.push_back(i);
  const size_t n = ids_.size();
  std::vector<int> slot(character.neutral.size(), -1);
  for (size_t j = 0; j < n; ++j) {
    const uint32_t v = character.landmarks[ids_[j]];
    points_.push_back(character.neutral[v].cast<double>());
    slot[v] = static_cast<int>(j);
  }
  const size_t cols = k_ + m_;
  deltas_.assign(cols * n, Eigen::Vector3d::Zero());
  for (size_t c = 0; c < k_; ++c) {
    const SparseTarget& t = character.targets[c];
    for (size_t i = 0; i < t.indices.size(); ++i) {
      const int j = slot[t.indices[i]];
      if (j >= 0) deltas_[c * n + static_cast<size_t>(j)] = t.deltas[i].cast<double>();
    }
  }
  for (size_t i = 0; i < m_; ++i) {
    const auto& mode = character.identity_modes[i];
    for (size_t j = 0; j < n; ++j) deltas_[(k_ + i) * n + j] = mode[character.landmarks[ids_[j]]].cast<double>();
  }
  second_moments_.assign(cols * cols, Eigen::Matrix3d::Zero());
  for (size_t a = 0; a < cols; ++a) {
    for (size_t b = a; b < cols; ++b) {
      Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
      for (size_t j = 0; j < n; ++j) m += deltas_[a * n + j] * deltas_[b * n + j].transpose();
      second_moments_[a * cols + b] = m;
      second_moments_[b * cols + a] = m.transpose();
    }
  }
}

namespace {
// A scaled orthographic camera: image = m * X + t.
struct OrthoCamera {
  Eigen::Matrix<double, 2, 3> m;
  Eigen::Vector2d t;
};

// Affine least squares of q on the 3D points y, then the nearest scaled
// rotation (rows orthonormal, one scale).
OrthoCamera fit_camera(const std::vector<Eigen::Vector2d>& q, const std::vector<Eigen::Vector3d>& y) {
  const auto n = static_cast<double>(y.size());
  Eigen::Vector3d y_mean = Eigen::Vector3d::Zero();
  Eigen::Vector2d q_mean = Eigen::Vector2d::Zero();
  for (size_t j = 0; j < y.size(); ++j) {
    y_mean += y[j] / n;
    q_mean += q[j] / n;
  }
  Eigen::Matrix3d yy = Eigen::Matrix3d::Zero();
  Eigen::Matrix<double, 2, 3> qy = Eigen::Matrix<double, 2, 3>::Zero();
  for (size_t j = 0; j < y.size(); ++j) {
    const Eigen::Vector3d a = y[j] - y_mean;
    yy += a * a.transpose();
    qy += (q[j] - q_mean) * a.transpose();
  }
  const Eigen::Matrix<double, 2, 3> affine = qy * yy.inverse();
  // Nearest scaled rotation in closed form: with A = M M^T (2x2),
  // sqrt(A) = (A + sqrt(det A) I) / (s1 + s2) and s1 + s2 = sqrt(tr A + 2 sqrt(det A)),
  // s1, s2 the singular values of M; the rows of sqrt(A)^-1 M are orthonormal.
  const Eigen::Matrix2d gram2 = affine * affine.transpose();
  const double root_det = std::sqrt(std::max(0.0, gram2.determinant()));
  const double sigma_sum = std::sqrt(gram2.trace() + 2 * root_det);
  const Eigen::Matrix2d root = (gram2 + root_det * Eigen::Matrix2d::Identity()) / sigma_sum;
  OrthoCamera c;
  c.m = 0.5 * sigma_sum * (root.inverse() * affine);
  c.t = q_mean - c.m * y_mean;
  return c;
}
}  // namespace

std::vector<float> LeastSquaresBaseline::solve(const float* aligned) const {
  FitPrior none;
  none.rounds = 8;
  return solve(aligned, none);
}

std::vector<float> LeastSquaresBaseline::solve(const float* aligned, const FitPrior& prior) const {
  const size_t n = points_.size();
  std::vector<Eigen::Vector2d> q(n);
  for (size_t j = 0; j < n; ++j) q[j] = {aligned[2 * ids_[j]], aligned[2 * ids_[j] + 1]};
  const bool pulled = prior.weights != nullptr;
  const double sparsity = prior.sparsity >= 0 ? prior.sparsity : kSparsity;
  // Columns: the k_ targets in [0, 1], then the m_ identity modes in
  // [-3, 3] (held at 0 without identity_strength), pulled towards 0.
  const size_t m = prior.identity_strength > 0 ? m_ : 0, cols = k_ + m, stride = k_ + m_;
  std::vector<double> strength(cols, pulled ? prior.strength : 0.0);
  if (pulled && prior.strengths) std::copy(prior.strengths, prior.strengths + k_, strength.begin());
  std::vector<double> centre(cols, 0.0), lo(cols, 0.0), hi(cols, 1.0), l1(cols, sparsity);
  for (size_t c = k_; c < cols; ++c) {
    strength[c] = prior.identity_strength;
    lo[c] = -3;
    hi[c] = 3;
    l1[c] = 0;
  }
  std::vector<double> w(cols, 0.0), gram(cols * cols), g(cols);
  if (pulled) {
    for (size_t c = 0; c < k_; ++c) {
      centre[c] = static_cast<double>(prior.weights[c]);
      w[c] = std::clamp(centre[c], 0.0, 1.0);
    }
  }
  std::vector<Eigen::Vector3d> y(n);
  for (int round = 0; round < prior.rounds; ++round) {
    for (size_t j = 0; j < n; ++j) {
      y[j] = points_[j];
      for (size_t c = 0; c < cols; ++c) y[j] += w[c] * deltas_[c * n + j];
    }
    const OrthoCamera cam = fit_camera(q, y);
    // Weights: minimise 1/2 sum_j |q_j - t - C (X_j + sum_c w_c D_cj)|^2
    // + sparsity sum_c w_c (+ strength/2 |w - prior|^2) over w in [0,1]; g is
    // the gradient. The gram is (C^T C) against each pair's second moments.
    const Eigen::Matrix3d ctc = cam.m.transpose() * cam.m;
    std::vector<Eigen::Vector3d> back(n);  // C^T (q_j - t - C X_j)
    for (size_t j = 0; j < n; ++j) back[j] = cam.m.transpose() * (q[j] - cam.t - cam.m * points_[j]);
    for (size_t a = 0; a < cols; ++a) {
      double rhs = 0;
      for (size_t j = 0; j < n; ++j) rhs += deltas_[a * n + j].dot(back[j]);
      for (size_t b = a; b < cols; ++b)
        gram[a * cols + b] = gram[b * cols + a] = ctc.cwiseProduct(second_moments_[a * stride + b]).sum();
      g[a] = -rhs;
    }
    for (size_t a = 0; a < cols; ++a) {
      g[a] += l1[a] + strength[a] * (w[a] - centre[a]);
      for (size_t b = 0; b < cols; ++b) g[a] += gram[a * cols + b] * w[b];
    }
    for (int sweep = 0; sweep < 100; ++sweep) {
      double change = 0;
      for (size_t c = 0; c < cols; ++c) {
        const double gcc = gram[c * cols + c] + strength[c];
        if (gcc <= 1e-12) continue;  // a target that moves no fitted landmark
        const double next = std::clamp(w[c] - g[c] / gcc, lo[c], hi[c]), delta = next - w[c];
        if (delta == 0) continue;
        w[c] = next;
        for (size_t a = 0; a < cols; ++a) g[a] += gram[a * cols + c] * delta;
        g[c] += strength[c] * delta;
        change = std::max(change, std::abs(delta));
      }
      if (change < 1e-6) break;
    }
  }
  return {w.begin(), w.begin() + static_cast<std::ptrdiff_t>(k_)};
}

std::vector<float> LeastSquaresBaseline::project(const float* aligned, const float* w) const {
  const size_t n = points_.size();
  std::vector<Eigen::Vector2d> q(n);
  std::vector<Eigen::Vector3d> y(n);
  for (size_t j = 0; j < n; ++j) {
    q[j] = {aligned[2 * ids_[j]], aligned[2 * ids_[j] + 1]};
    y[j] = points_[j];
    for (size_t c = 0; c < k_; ++c) y[j] += static_cast<double>(w[c]) * deltas_[c * n + j];
  }
  const OrthoCamera cam = fit_camera(q, y);
  std::vector<float> out(aligned, aligned + kLandmarkFloats);
  for (size_t j = 0; j < n; ++j) {
    const Eigen::Vector2d p = cam.m * y[j] + cam.t;
    out[2 * ids_[j]] = static_cast<float>(p.x());
    out[2 * ids_[j] + 1] = static_cast<float>(p.y());
  }
  return out;
}

std::vector<float> LeastSquaresBaseline::solve_all(const Dataset& d, const std::vector<float>& landmarks,
                                                   const std::vector<size_t>& samples) const {
  if (d.blendshape_names != names_) {
    throw Error("least squares: the dataset's blendshapes are not the character's (in name and order)");
  }
  std::vector<float> out(samples.size() * k_);
  WorkerPool pool;
  pool.parallel_for(samples.size(), [&](size_t s) {
    const std::vector<float> w = solve(&landmarks[samples[s] * kLandmarkFloats]);
    std::copy(w.begin(), w.end(), out.begin() + static_cast<std::ptrdiff_t>(s * k_));
  });
  return out;
}

}  // namespace fxr::train
