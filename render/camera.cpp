#include "render/camera.hpp"

#include <cmath>
#include <numbers>

namespace fxr::render {

namespace {
double rad(double deg) { return deg * std::numbers::pi / 180.0; }
}  // namespace

Eigen::Matrix3d pose_rotation(const Pose& p) {
  using Eigen::AngleAxisd;
  using Eigen::Vector3d;
  return (AngleAxisd(rad(p.yaw_deg), Vector3d::UnitY()) *
          AngleAxisd(-rad(p.pitch_deg), Vector3d::UnitX()) *
          AngleAxisd(rad(p.roll_deg), Vector3d::UnitZ()))
      .toRotationMatrix();
}

Eigen::Isometry3d pose_transform(const Pose& pose, const Eigen::Vector3d& centre) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = pose_rotation(pose);
  t.translation() = centre - t.linear() * centre;
  return t;
}

Camera::Camera(int width, int height, double fov_y_deg, const Eigen::Isometry3d& world_from_camera)
    : width_(width),
      height_(height),
      f_(0.5 * height / std::tan(0.5 * rad(fov_y_deg))),
      cx_(0.5 * width - 0.5),
      cy_(0.5 * height - 0.5),
      world_from_camera_(world_from_camera),
      camera_from_world_(world_from_camera.inverse()) {}

Camera Camera::looking_at(int width, int height, double fov_y_deg, const Eigen::Vector3d& eye,
                          const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - eye).normalized();  // forward
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitY()).normalized();  // right
  const Eigen::Vector3d y = z.cross(x);  // down
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear().col(0) = x;
  t.linear().col(1) = y;
  t.linear().col(2) = z;
  t.translation() = eye;
  return Camera(width, height, fov_y_deg, t);
}

Camera Camera::in_frame(const Eigen::Isometry3d& world_from_frame) const {
  Camera c = *this;
  c.world_from_camera_ = world_from_frame.inverse() * world_from_camera_;
  c.camera_from_world_ = c.world_from_camera_.inverse();
  return c;
}

Eigen::Vector2d Camera::project(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d q = camera_from_world_ * p;
  return {f_ * q.x() / q.z() + cx_, f_ * q.y() / q.z() + cy_};
}

double Camera::depth(const Eigen::Vector3d& p) const { return (camera_from_world_ * p).z(); }

Eigen::Vector3d Camera::direction(double px, double py) const {
  const Eigen::Vector3d d((px - cx_) / f_, (py - cy_) / f_, 1.0);
  return (world_from_camera_.linear() * d).normalized();
}

}  // namespace fxr::render
