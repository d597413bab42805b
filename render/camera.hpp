#pragma once
// Pinhole camera and head pose.
//
// Conventions (every stage and the datagen files rely on them):
//  - World: metres, +Y up, +X to the image's right, the camera looks along -Z.
//  - Camera frame (OpenCV): x right, y down, z forward.
//  - Pixel (i, j) has its centre at image coordinates (i, j); the image spans
//    [-0.5, w-0.5] x [-0.5, h-0.5] (as dlib and OpenCV report points).
//  - Head pose rotates the head about its centre c: p' = R (p - c) + c with
//    R = Ry(yaw) * Rx(-pitch) * Rz(roll). yaw > 0 turns the face towards the
//    image's right (the subject's left), pitch > 0 tilts the chin up, roll > 0
//    tilts the head counter-clockwise in the image.
#include <Eigen/Geometry>

namespace fxr::render {

struct Pose {
  double yaw_deg = 0, pitch_deg = 0, roll_deg = 0;
};

Eigen::Matrix3d pose_rotation(const Pose& pose);
// world_from_model for a head turning about `centre`.
Eigen::Isometry3d pose_transform(const Pose& pose, const Eigen::Vector3d& centre);

class Camera {
 public:
  // Requires: fov_y_deg in (0, 180). Square pixels; the principal point is the
  // image centre ((w-1)/2, (h-1)/2).
  Camera(int width, int height, double fov_y_deg, const Eigen::Isometry3d& world_from_camera);
  // A camera at `eye` looking at `target`, world +Y up in the image. Requires:
  // eye != target and the view not along world Y (the image's right is undefined).
  static Camera looking_at(int width, int height, double fov_y_deg, const Eigen::Vector3d& eye,
                           const Eigen::Vector3d& target);

  int width() const { return width_; }
  int height() const { return height_; }
  double focal() const { return f_; }
  double cx() const { return cx_; }
  double cy() const { return cy_; }
  const Eigen::Isometry3d& world_from_camera() const { return world_from_camera_; }

  // The same camera seen from a moving object's frame: rays and projections
  // come out in model coordinates (used to pose the head without moving it).
  Camera in_frame(const Eigen::Isometry3d& world_from_frame) const;

  // Pixel coordinates of a point and its depth along the optical axis.
  // project requires depth(p) > 0 (behind the camera the pixel is meaningless).
  Eigen::Vector2d project(const Eigen::Vector3d& p) const;
  double depth(const Eigen::Vector3d& p) const;
  Eigen::Vector3d origin() const { return world_from_camera_.translation(); }
  // Unit direction of the ray through image point (px, py).
  Eigen::Vector3d direction(double px, double py) const;

 private:
  int width_, height_;
  double f_, cx_, cy_;
  Eigen::Isometry3d world_from_camera_, camera_from_world_;
};

}  // namespace fxr::render
