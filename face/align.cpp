#include "face/align.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace fxr::face {

Similarity fit_similarity(std::span<const Vec2> from, std::span<const Vec2> to, std::span<const int> use) {
  if (from.size() != to.size()) throw Error("fit_similarity: point counts differ");
  std::vector<int> idx(use.begin(), use.end());
  if (idx.empty()) {
    for (int i = 0; i < static_cast<int>(from.size()); ++i) idx.push_back(i);
  }
  const double n = static_cast<double>(idx.size());
  Eigen::Vector2d mf = Eigen::Vector2d::Zero(), mt = Eigen::Vector2d::Zero();
  for (int i : idx) {
    mf += from[size_t(i)].cast<double>();
    mt += to[size_t(i)].cast<double>();
  }
  mf /= n;
  mt /= n;
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  double var = 0;
  for (int i : idx) {
    const Eigen::Vector2d a = from[size_t(i)].cast<double>() - mf, b = to[size_t(i)].cast<double>() - mt;
    cov += b * a.transpose();
    var += a.squaredNorm();
  }
  cov /= n;
  var /= n;
  if (var <= 1e-12) throw Error("fit_similarity: the points coincide");
  // Umeyama: R = U S V^T with S fixing reflections, scale = tr(D S) / var.
  const Eigen::JacobiSVD<Eigen::Matrix2d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix2d s = Eigen::Matrix2d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) s(1, 1) = -1;
  Similarity t;
  t.rotation = svd.matrixU() * s * svd.matrixV().transpose();
  t.scale = (svd.singularValues().asDiagonal() * s).trace() / var;
  t.translation = mt - t.scale * t.rotation * mf;
  return t;
}

std::span<const int> rigid_landmarks() {
  static constexpr int kRigid[] = {0, 16, 27, 28, 29, 30, 31, 33, 35, 36, 39, 42, 45};
  return kRigid;
}

AlignmentTemplate make_template(const Character& c, int size, double margin, bool fit_all_points) {
  AlignmentTemplate t;
  t.size = size;
  Eigen::AlignedBox2d box;
  Points68 raw{};
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    const Vec3& p = c.neutral[c.landmarks[i]];
    raw[i] = Vec2(p.x(), -p.y());  // frontal view, image y down
  }
  // A head whose landmarks fxr placed on a mesh that is not mirror-exact
  // (another topology): the template is made symmetric about its mean x, so
  // the symmetric network can mirror it. ICT's landmarks are symmetric to
  // well under 0.1 mm and stay as they are.
  const auto& mirror = mirror_points();
  double cx = 0, asymmetry = 0;
  for (const auto& q : raw) cx += double(q.x()) / double(kNumLandmarks);
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    const Vec2& m = raw[size_t(mirror[i])];
    asymmetry = std::max({asymmetry, std::abs(double(raw[i].x() + m.x()) - 2 * cx), double(std::abs(raw[i].y() - m.y()))});
  }
  if (asymmetry > 1e-4) {
    Points68 sym{};
    for (size_t i = 0; i < kNumLandmarks; ++i) {
      const Vec2& m = raw[size_t(mirror[i])];
      sym[i] = Vec2(static_cast<float>(cx + 0.5 * (double(raw[i].x()) - double(m.x()))), 0.5f * (raw[i].y() + m.y()));
    }
    raw = sym;
  }
  for (const auto& q : raw) box.extend(q.cast<double>());
  const double inner = size * (1 - 2 * margin);
  const double scale = inner / std::max(box.sizes().x(), box.sizes().y());
  const Eigen::Vector2d centre = box.center();
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    const Eigen::Vector2d q = (raw[i].cast<double>() - centre) * scale + Eigen::Vector2d::Constant(size / 2.0 - 0.5);
    t.points[i] = q.cast<float>();
  }
  if (fit_all_points) {
    for (int i = 0; i < kNumLandmarks; ++i) t.fit_indices.push_back(i);
  } else {
    const auto r = rigid_landmarks();
    t.fit_indices.assign(r.begin(), r.end());
  }
  return t;
}

float eye_corner_distance(const Points68& p) { return (p[kOuterEyeCorner[1]] - p[kOuterEyeCorner[0]]).norm(); }

Points68 points_from(const float* xy) {
  Points68 out;
  for (size_t j = 0; j < out.size(); ++j) out[j] = {xy[2 * j], xy[2 * j + 1]};
  return out;
}

void write_points(const Points68& points, float* xy) {
  for (size_t j = 0; j < points.size(); ++j) {
    xy[2 * j] = points[j].x();
    xy[2 * j + 1] = points[j].y();
  }
}

Points68 align(const Points68& points, const AlignmentTemplate& t) {
  const Similarity s = fit_similarity(points, t.points, t.fit_indices);
  Points68 out{};
  for (size_t i = 0; i < kNumLandmarks; ++i) out[i] = s.apply(points[i]);
  return out;
}

}  // namespace fxr::face
