#include "face/head_pose.hpp"

#include <cmath>
#include <numbers>
#include <opencv2/calib3d.hpp>

#include "face/detector.hpp"
#include "render/face_renderer.hpp"

namespace fxr::face {

render::Pose pose_from_rotation(const Eigen::Matrix3d& r) {
  // R = Ry(a) Rx(b) Rz(c): R(1,2) = -sin b, R(0,2)/R(2,2) = tan a, R(1,0)/R(1,1) = tan c.
  const double b = std::asin(std::clamp(-r(1, 2), -1.0, 1.0));
  const double a = std::atan2(r(0, 2), r(2, 2));
  const double c = std::atan2(r(1, 0), r(1, 1));
  const double deg = 180.0 / std::numbers::pi;
  return {a * deg, -b * deg, c * deg};
}

Model68 vertex_landmarks(const Character& c) {
  Model68 m;
  for (size_t i = 0; i < kNumLandmarks; ++i) m[i] = c.neutral[c.landmarks[i]];
  return m;
}

Model68 detector_landmarks(const Character& c, const FaceDetector& detector, const LandmarkPredictor& predictor) {
  render::RenderConfig cfg;
  cfg.width = cfg.height = 256;
  render::FaceRenderer r(c, cfg);
  Model68 sum;
  sum.fill(Vec3::Zero());
  std::array<int, kNumLandmarks> hits{};
  for (const render::Pose pose : {render::Pose{0, 0, 0}, render::Pose{-20, 0, 0}, render::Pose{20, 0, 0},
                                  render::Pose{0, 10, 0}, render::Pose{0, -10, 0}}) {
    const render::Frame f = r.render({}, pose);
    const auto box = detector.detect(f.image);
    if (!box) continue;
    const Points68 pts = predictor.predict(f.image, *box);
    const render::Camera cam = r.camera(pose);  // in the model frame: hits are model points
    const Eigen::Vector3f o = cam.origin().cast<float>();
    for (size_t i = 0; i < kNumLandmarks; ++i) {
      const Eigen::Vector3f d = cam.direction(pts[i].x(), pts[i].y()).cast<float>();
      const auto hit = r.tracer().intersect(o, d);
      // A jaw point off the silhouette misses or lands far behind: skip it.
      if (!hit || std::abs(hit->t - static_cast<float>(cam.depth(c.neutral[c.landmarks[i]].cast<double>()))) > 0.03f) continue;
      sum[i] += o + hit->t * d;
      ++hits[i];
    }
  }
  Model68 m = vertex_landmarks(c);
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    if (hits[i]) m[i] = sum[i] / static_cast<float>(hits[i]);
  }
  return m;
}

std::optional<render::Pose> estimate_pose(const Points68& points, const Model68& model, const PinholeIntrinsics& k) {
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  // Eye corners and nose: expressions hardly move them, and unlike the jaw
  // contour (0, 16) they are fixed points of the face whatever the view.
  static constexpr int kPosePoints[] = {27, 28, 29, 30, 31, 33, 35, 36, 39, 42, 45};
  for (int i : kPosePoints) {
    const Vec3& p = model[size_t(i)];
    object.emplace_back(p.x(), p.y(), p.z());
    image.emplace_back(points[size_t(i)].x(), points[size_t(i)].y());
  }
  const cv::Matx33d cam(k.focal, 0, k.cx, 0, k.focal, k.cy, 0, 0, 1);
  // Start from a frontal head at the distance its eye-corner spacing implies:
  // without a guess the iterative solver can settle on a head facing away.
  const auto [r, l] = kOuterEyeCorner;
  const double eyes_3d = double((model[r] - model[l]).norm());
  const double eyes_px = double(eye_corner_distance(points));
  if (!(eyes_px > 1)) return std::nullopt;
  const Eigen::Vector2d mid = 0.5 * (points[r] + points[l]).cast<double>();
  const double z = k.focal * eyes_3d / eyes_px;
  const Eigen::Vector3d centre = 0.5 * (model[r] + model[l]).cast<double>();
  // camera_from_model = diag(1,-1,-1) (a half turn about X) for a frontal head.
  cv::Vec3d rvec(std::numbers::pi, 0, 0);
  cv::Vec3d tvec((mid.x() - k.cx) * z / k.focal - centre.x(), (mid.y() - k.cy) * z / k.focal + centre.y(),
                 z + centre.z());
  if (!cv::solvePnP(object, image, cam, cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE)) {
    return std::nullopt;
  }
  cv::Matx33d rm;
  cv::Rodrigues(rvec, rm);
  Eigen::Matrix3d camera_from_model;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) camera_from_model(i, j) = rm(i, j);
  // Our camera looks down world -Z with image y down: camera = diag(1,-1,-1) world.
  const Eigen::Matrix3d world_from_camera = Eigen::Vector3d(1, -1, -1).asDiagonal();
  return pose_from_rotation(world_from_camera * camera_from_model);
}

}  // namespace fxr::face
