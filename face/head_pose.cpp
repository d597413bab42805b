#include "face/head_pose.hpp"

#include <cmath>
#include <numbers>
#include <opencv2/calib3d.hpp>

namespace fxr::face {

render::Pose pose_from_rotation(const Eigen::Matrix3d& r) {
  // R = Ry(a) Rx(b) Rz(c): R(1,2) = -sin b, R(0,2)/R(2,2) = tan a, R(1,0)/R(1,1) = tan c.
  const double b = std::asin(std::clamp(-r(1, 2), -1.0, 1.0));
  const double a = std::atan2(r(0, 2), r(2, 2));
  const double c = std::atan2(r(1, 0), r(1, 1));
  const double deg = 180.0 / std::numbers::pi;
  return {a * deg, -b * deg, c * deg};
}

std::optional<render::Pose> estimate_pose(const Points68& points, const Character& c, const PinholeIntrinsics& k) {
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (int i : rigid_landmarks()) {
    const Vec3& p = c.neutral[c.landmarks[size_t(i)]];
    object.emplace_back(p.x(), p.y(), p.z());
    image.emplace_back(points[size_t(i)].x(), points[size_t(i)].y());
  }
  const cv::Matx33d cam(k.focal, 0, k.cx, 0, k.focal, k.cy, 0, 0, 1);
  cv::Vec3d rvec, tvec;
  if (!cv::solvePnP(object, image, cam, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_ITERATIVE)) {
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
