#include "train/conventions.hpp"

#include <Eigen/Dense>
#include <climits>
#include <cmath>
#include <nlohmann/json.hpp>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/hash.hpp"
#include "face/align.hpp"
#include "train/metrics.hpp"
#include "train/run_meta.hpp"

namespace fxr::train {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

constexpr int kFormat = 1;
constexpr double kPoseUnit = 30.0;  // degrees: pose features are in units of 30 deg, about +-1.5
constexpr int kColumns = static_cast<int>(kLandmarkFloats);  // Eigen indexes with signed ints

// Exponents (a, b, c) of yaw^a pitch^b roll^c with 1 <= a+b+c <= degree, by degree.
std::vector<std::array<int, 3>> monomials(int degree) {
  std::vector<std::array<int, 3>> out;
  for (int d = 1; d <= degree; ++d)
    for (int a = d; a >= 0; --a)
      for (int b = d - a; b >= 0; --b) out.push_back({a, b, d - a - b});
  return out;
}

// Mean point distance of 136-float rows (px).
double mean_distance(const Eigen::MatrixXd& r) {
  double s = 0;
  for (Eigen::Index i = 0; i < r.rows(); ++i)
    for (int j = 0; j < 68; ++j) s += std::hypot(r(i, 2 * j), r(i, 2 * j + 1));
  return r.rows() ? s / static_cast<double>(r.rows() * 68) : 0.0;
}

// Least squares W minimising |X W - R|^2 (a tiny ridge keeps it well posed).
Eigen::MatrixXd solve(const Eigen::MatrixXd& x, const Eigen::MatrixXd& r) {
  Eigen::MatrixXd a = x.transpose() * x;
  a.diagonal().array() += 1e-6 * static_cast<double>(x.rows());
  return a.ldlt().solve(x.transpose() * r);
}

std::vector<float> floats(const Eigen::MatrixXd& m) {  // row-major
  std::vector<float> v(static_cast<size_t>(m.size()));
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) v[static_cast<size_t>(i * m.cols() + j)] = static_cast<float>(m(i, j));
  return v;
}

}  // namespace

std::string character_hash(const Dataset& d) {
  const std::string h = record_hash(d.character);
  return h.empty() ? d.character : h;
}

std::string template_hash(const Dataset& d) {
  std::string bytes(reinterpret_cast<const char*>(d.template_points.data()), d.template_points.size() * sizeof(float));
  bytes += std::to_string(d.align_size);
  return hex(fnv1a(bytes));
}

std::vector<double> Conventions::features(const float* projected, const float* pose) const {
  const double y = static_cast<double>(pose[0]) / kPoseUnit, p = static_cast<double>(pose[1]) / kPoseUnit,
               r = static_cast<double>(pose[2]) / kPoseUnit;
  std::vector<double> f{1.0};
  for (const auto& e : monomials(options_.pose_degree)) f.push_back(std::pow(y, e[0]) * std::pow(p, e[1]) * std::pow(r, e[2]));
  if (options_.pose_degree >= 2) {
    f.push_back(std::abs(y));
    f.push_back(std::abs(y) * p);
  }
  for (int m = 0; m < options_.shape_modes; ++m) {
    double z = 0;
    for (size_t c = 0; c < kLandmarkFloats; ++c) {
      z += static_cast<double>(shape_basis_[static_cast<size_t>(m) * kLandmarkFloats + c]) *
           static_cast<double>(projected[c] - shape_mean_[c]);
    }
    f.push_back(z);
  }
  return f;
}

Conventions Conventions::fit(const Dataset& d, const ConventionsOptions& o) {
  if (o.pose_degree < 0 || o.pose_degree > 4) throw Error("conventions: pose degree must be in [0,4]");
  if (o.shape_modes < 0 || o.shape_modes > kColumns) throw Error("conventions: shape modes must be in [0,136]");
  if (!(o.holdout >= 0 && o.holdout < 1)) throw Error("conventions: holdout must be in [0,1)");
  if (d.landmark_source != "detector") {
    throw Error("it has no detector landmarks: its /landmarks are '" + d.landmark_source +
                "', and conventions fit needs the detector's /landmarks beside /landmarks_projected "
                "(make it with fxr datagen --landmarks detector)");
  }
  if (d.count < 200) throw Error("it has " + std::to_string(d.count) + " samples; conventions fit needs >= 200");
  Conventions c;
  c.options_ = o;
  c.character_hash_ = character_hash(d);
  c.template_hash_ = template_hash(d);
  const face::AlignmentTemplate tmpl = dataset_template(d);
  const auto n = static_cast<Eigen::Index>(d.count);

  // Both sets on their own points: how each is aligned when it is the input.
  Eigen::MatrixXd proj(n, kColumns), resid(n, kColumns);
  for (Eigen::Index i = 0; i < n; ++i) {
    float own[kLandmarkFloats];
    face::write_points(face::align(face::points_from(&d.landmarks_projected[static_cast<size_t>(i) * kLandmarkFloats]), tmpl), own);
    for (int c2 = 0; c2 < kColumns; ++c2) {
      proj(i, c2) = own[c2];
      resid(i, c2) = static_cast<double>(d.landmarks[static_cast<size_t>(i) * kLandmarkFloats + static_cast<size_t>(c2)]) -
                     static_cast<double>(own[c2]);
    }
  }
  // Held-out identity blocks, spread evenly (golden-ratio sequence).
  const size_t every = identity_block(d);
  std::vector<bool> held(d.count);
  size_t n_held = 0;
  for (size_t i = 0; i < d.count; ++i) {
    const double u = std::fmod(static_cast<double>(i / every) * 0.6180339887498949, 1.0);
    held[i] = u < o.holdout;
    n_held += held[i];
  }
  if (o.holdout > 0 && (n_held == 0 || n_held == d.count)) throw Error("too few identity blocks to hold some out");

  if (o.shape_modes > 0) {  // principal components of the projected shapes
    const Eigen::RowVectorXd mean = proj.colwise().mean();
    const Eigen::MatrixXd centred = proj.rowwise() - mean;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(centred.transpose() * centred / static_cast<double>(n));
    c.shape_mean_.assign(kLandmarkFloats, 0.f);
    for (int j = 0; j < kColumns; ++j) c.shape_mean_[static_cast<size_t>(j)] = static_cast<float>(mean(j));
    c.shape_basis_.assign(static_cast<size_t>(o.shape_modes) * kLandmarkFloats, 0.f);
    for (int m = 0; m < o.shape_modes; ++m) {
      const Eigen::Index col = 135 - m;  // eigenvalues ascend
      const double sd = std::sqrt(std::max(es.eigenvalues()(col), 1e-12));
      for (int j = 0; j < kColumns; ++j) c.shape_basis_[static_cast<size_t>(m) * kLandmarkFloats + static_cast<size_t>(j)] = static_cast<float>(es.eigenvectors()(j, col) / sd);
    }
  }
  c.feature_names_ = {"1"};
  for (const auto& e : monomials(o.pose_degree)) {
    std::string name;
    const char* axis[3] = {"yaw", "pitch", "roll"};
    for (int a = 0; a < 3; ++a) {
      for (int k = 0; k < e[static_cast<size_t>(a)]; ++k) {
        if (!name.empty()) name += '*';
        name += axis[a];
      }
    }
    c.feature_names_.push_back(name);
  }
  if (o.pose_degree >= 2) {
    c.feature_names_.emplace_back("|yaw|");
    c.feature_names_.emplace_back("|yaw|*pitch");
  }
  for (int m = 0; m < o.shape_modes; ++m) c.feature_names_.push_back("shape" + std::to_string(m));

  std::vector<float> row(kLandmarkFloats);
  const auto nf = static_cast<Eigen::Index>(c.feature_names_.size());
  Eigen::MatrixXd x(n, nf);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (int j = 0; j < kColumns; ++j) row[static_cast<size_t>(j)] = static_cast<float>(proj(i, j));
    const std::vector<double> f = c.features(row.data(), &d.pose[static_cast<size_t>(i) * 3]);
    for (Eigen::Index j = 0; j < nf; ++j) x(i, j) = f[static_cast<size_t>(j)];
  }
  auto rows = [&](bool want_held) {
    std::vector<Eigen::Index> idx;
    for (size_t i = 0; i < d.count; ++i)
      if (held[i] == want_held) idx.push_back(static_cast<Eigen::Index>(i));
    return idx;
  };
  if (n_held > 0) {
    const auto fit_rows = rows(false), test_rows = rows(true);
    const Eigen::MatrixXd w = solve(x(fit_rows, Eigen::all), resid(fit_rows, Eigen::all));
    c.report_.held_out_before_px = mean_distance(resid(test_rows, Eigen::all));
    c.report_.held_out_after_px =
        mean_distance(resid(test_rows, Eigen::all) - x(test_rows, Eigen::all) * w);
  }
  // The file's model uses every sample.
  const Eigen::MatrixXd w = solve(x, resid);
  const Eigen::MatrixXd after = resid - x * w;
  c.report_.samples = d.count;
  c.report_.held_out = n_held;
  c.report_.before_px = mean_distance(resid);
  c.report_.after_px = mean_distance(after);
  c.coefficients_ = floats(w);
  // Noise: a Gaussian with the residuals' full covariance (points move
  // together: a lip contour read too low is read too low as a whole), less
  // the part linear in the true weights: the detector's under-response to
  // the renders' expression, which real faces do not share.
  Eigen::MatrixXd noise = after;
  Eigen::Index dof = std::max<Eigen::Index>(1, n - nf);
  if (o.expression_free_noise) {
    const auto k = static_cast<Eigen::Index>(d.targets);
    Eigen::MatrixXd wts(n, k);
    for (Eigen::Index i = 0; i < n; ++i)
      for (Eigen::Index t = 0; t < k; ++t) wts(i, t) = d.weights[static_cast<size_t>(i * k + t)];
    wts = wts.rowwise() - wts.colwise().mean();
    noise = after - wts * solve(wts, after);
    dof = std::max<Eigen::Index>(1, dof - k);
    c.report_.expression_px = std::sqrt((after - noise).squaredNorm() / static_cast<double>(n) / 68.0);
  }
  const Eigen::MatrixXd cov = noise.transpose() * noise / static_cast<double>(dof);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(cov);
  const Eigen::MatrixXd factor =
      es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
  c.noise_factor_ = floats(factor);
  c.report_.noise_px = std::sqrt(cov.trace() / 68.0);
  c.data_ = d.character;
  return c;
}

void Conventions::map(const float* projected, const float* pose, float* out) const {
  const std::vector<double> f = features(projected, pose);
  for (size_t c = 0; c < kLandmarkFloats; ++c) {
    double v = projected[c];
    for (size_t j = 0; j < f.size(); ++j) v += f[j] * static_cast<double>(coefficients_[j * kLandmarkFloats + c]);
    out[c] = static_cast<float>(v);
  }
}

void Conventions::add_noise(float* points, double scale, Rng& rng) const {
  if (scale <= 0) return;
  double z[kLandmarkFloats];
  for (double& v : z) v = rng.normal();
  for (size_t r = 0; r < kLandmarkFloats; ++r) {
    double s = 0;
    for (size_t j = 0; j < kLandmarkFloats; ++j) s += static_cast<double>(noise_factor_[r * kLandmarkFloats + j]) * z[j];
    points[r] += static_cast<float>(scale * s);
  }
}

void Conventions::check_dataset(const Dataset& d, const std::string& what) const {
  if (character_hash(d) != character_hash_) {
    throw Error(what + ": made with another character (" + d.character + ") than the conventions file (" +
                character_hash_ + ")");
  }
  if (template_hash(d) != template_hash_) {
    throw Error(what + ": its alignment template differs from the conventions file's (another character or "
                "alignment settings)");
  }
}

std::string Conventions::fingerprint() const {
  std::string s = character_hash_ + template_hash_;
  auto add = [&](const std::vector<float>& v) { s.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float)); };
  add(coefficients_);
  add(noise_factor_);
  add(shape_mean_);
  add(shape_basis_);
  s += std::to_string(options_.pose_degree) + "," + std::to_string(options_.shape_modes);
  return hex(fnv1a(s));
}

void Conventions::save(const fs::path& file) const {
  const json j = {{"format", kFormat},
                  {"what", "fxr detector conventions: offset of each coordinate (dataset frame, px) = features x "
                           "coefficients; noise = noise_factor x N(0, I)"},
                  {"character_hash", character_hash_},
                  {"template_hash", template_hash_},
                  {"fitted_on_character", data_},
                  {"pose_degree", options_.pose_degree},
                  {"shape_modes", options_.shape_modes},
                  {"pose_unit_deg", kPoseUnit},
                  {"features", feature_names_},
                  {"shape_mean", shape_mean_},
                  {"shape_basis", shape_basis_},
                  {"coefficients", coefficients_},
                  {"noise_factor", noise_factor_},
                  {"report",
                   {{"samples", report_.samples},
                    {"held_out", report_.held_out},
                    {"before_px", report_.before_px},
                    {"after_px", report_.after_px},
                    {"held_out_before_px", report_.held_out_before_px},
                    {"held_out_after_px", report_.held_out_after_px},
                    {"noise_px", report_.noise_px},
                    {"expression_px", report_.expression_px},
                    {"expression_free_noise", options_.expression_free_noise}}}};
  write_file_atomic(file, j.dump() + "\n");
}

Conventions Conventions::load(const fs::path& file) {
  json j;
  try {
    j = json::parse(read_file(file));
  } catch (const json::exception&) {
    throw Error(file.string() + ": not a conventions file (not JSON; made by fxr conventions fit?)");
  }
  Conventions c;
  try {
    auto whole = [&](const json& v, const char* what) {
      try {
        return whole_number(v, what, 0, INT_MAX);
      } catch (const Error& e) {
        throw Error(file.string() + ": not a conventions file (" + e.what() + ")");
      }
    };
    if (whole(j.at("format"), "format") != kFormat) {
      throw Error(file.string() + ": conventions format is not " + std::to_string(kFormat));
    }
    c.character_hash_ = j.at("character_hash");
    c.template_hash_ = j.at("template_hash");
    c.data_ = j.at("fitted_on_character");
    c.options_.pose_degree = whole(j.at("pose_degree"), "pose_degree");
    c.options_.shape_modes = whole(j.at("shape_modes"), "shape_modes");
    c.feature_names_ = j.at("features").get<std::vector<std::string>>();
    c.shape_mean_ = j.at("shape_mean").get<std::vector<float>>();
    c.shape_basis_ = j.at("shape_basis").get<std::vector<float>>();
    c.coefficients_ = j.at("coefficients").get<std::vector<float>>();
    c.noise_factor_ = j.at("noise_factor").get<std::vector<float>>();
    const json& r = j.at("report");
    c.report_ = {static_cast<size_t>(whole(r.at("samples"), "report samples")),
                 static_cast<size_t>(whole(r.at("held_out"), "report held_out")), r.at("before_px"), r.at("after_px"),
                 r.at("held_out_before_px"), r.at("held_out_after_px"), r.at("noise_px"), r.value("expression_px", 0.0)};
    c.options_.expression_free_noise = r.value("expression_free_noise", false);
  } catch (const json::exception& e) {
    throw Error(file.string() + ": not a conventions file (" + std::string(e.what()) + ")");
  }
  // The arrays must fit the features (a hand-edited or truncated file).
  const int deg = c.options_.pose_degree, modes = c.options_.shape_modes;
  const size_t nf = deg < 0 || deg > 4 || modes < 0 || modes > kColumns
                        ? 0
                        : 1 + monomials(deg).size() + (deg >= 2 ? 2 : 0) + static_cast<size_t>(modes);
  if (nf == 0 || c.shape_basis_.size() != static_cast<size_t>(modes) * kLandmarkFloats ||
      c.shape_mean_.size() != (modes > 0 ? 136u : 0u) || c.feature_names_.size() != nf ||
      c.coefficients_.size() != nf * kLandmarkFloats || c.noise_factor_.size() != kLandmarkFloats * kLandmarkFloats) {
    throw Error(file.string() + ": a conventions file whose arrays do not fit its features (corrupt?)");
  }
  return c;
}

}  // namespace fxr::train
