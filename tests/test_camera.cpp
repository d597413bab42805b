// Camera and pose conventions, checked against the pinhole formulas by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "render/camera.hpp"
#include "render/face_renderer.hpp"
#include "test_util.hpp"

namespace fxr::render {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(Pose, AnglesTurnTheWayTheConventionSays) {
  const Eigen::Vector3d forward(0, 0, 1);
  // yaw > 0: the face turns towards +X (the image's right).
  EXPECT_TRUE((pose_rotation({90, 0, 0}) * forward).isApprox(Eigen::Vector3d(1, 0, 0), 1e-12));
  // pitch > 0: chin up, the face looks up (+Y).
  EXPECT_TRUE((pose_rotation({0, 90, 0}) * forward).isApprox(Eigen::Vector3d(0, 1, 0), 1e-12));
  // roll > 0: +X goes to +Y, counter-clockwise in the image.
  EXPECT_TRUE((pose_rotation({0, 0, 90}) * Eigen::Vector3d(1, 0, 0)).isApprox(Eigen::Vector3d(0, 1, 0), 1e-12));
  // The centre stays put.
  const Eigen::Vector3d c(0.1, 0.2, -0.3);
  EXPECT_TRUE((pose_transform({20, -10, 5}, c) * c).isApprox(c, 1e-12));
}

TEST(Camera, RaysAndProjectionAgree) {
  const Camera cam = Camera::looking_at(320, 240, 30, {0.1, 0.2, 1.5}, {0, 0, 0});
  for (double px : {-0.5, 0.0, 17.25, 159.5, 319.5}) {
    for (double py : {-0.5, 3.0, 119.5, 239.5}) {
      const Eigen::Vector3d p = cam.origin() + 0.8 * cam.direction(px, py);
      const Eigen::Vector2d q = cam.project(p);
      EXPECT_NEAR(q.x(), px, 1e-9);
      EXPECT_NEAR(q.y(), py, 1e-9);
    }
  }
  // The target projects onto the image centre, which is between pixels 159 and 160.
  const Eigen::Vector2d centre = cam.project({0, 0, 0});
  EXPECT_NEAR(centre.x(), 159.5, 1e-9);
  EXPECT_NEAR(centre.y(), 119.5, 1e-9);
  EXPECT_NEAR(cam.focal(), 120.0 / std::tan(15 * kPi / 180), 1e-9);
}

TEST(Camera, KnownPoseMovesTheNoseTipWhereTheMathsSays) {
  const Character& c = test::ict();
  RenderConfig cfg;
  cfg.width = cfg.height = 512;
  FaceRenderer r(c, cfg);
  r.pose_mesh({});
  const Eigen::Vector3d p = c.neutral[c.landmarks[30]].cast<double>();  // nose tip
  const Eigen::Vector3d h = c.head_centre.cast<double>();
  Eigen::Vector3d face_centre = Eigen::Vector3d::Zero();
  for (uint32_t v : c.landmarks) face_centre += c.neutral[v].cast<double>();
  face_centre /= 68;
  const Eigen::Vector3d eye = face_centre + Eigen::Vector3d(0, 0, cfg.distance);
  const double f = 256 / std::tan(cfg.fov_y_deg / 2 * kPi / 180);

  for (double yaw : {-30.0, 0.0, 25.0}) {
    const double a = yaw * kPi / 180;
    // Rotation about +Y through the head centre, written out by hand.
    const Eigen::Vector3d q(h.x() + std::cos(a) * (p.x() - h.x()) + std::sin(a) * (p.z() - h.z()), p.y(),
                            h.z() - std::sin(a) * (p.x() - h.x()) + std::cos(a) * (p.z() - h.z()));
    // Camera on +Z looking down -Z: image x = world x, image y = -world y.
    const double depth = eye.z() - q.z();
    const double u = 255.5 + f * (q.x() - eye.x()) / depth;
    const double v = 255.5 - f * (q.y() - eye.y()) / depth;
    const Landmarks lm = r.landmarks(r.camera({yaw, 0, 0}));
    EXPECT_NEAR(lm.points[30].x(), u, 1e-3) << "yaw " << yaw;
    EXPECT_NEAR(lm.points[30].y(), v, 1e-3) << "yaw " << yaw;
    EXPECT_TRUE(lm.visible[30]);
  }
  // Chin up lifts the nose tip in the image; roll > 0 raises the subject's left eye.
  const Landmarks level = r.landmarks(r.camera({0, 0, 0}));
  EXPECT_LT(r.landmarks(r.camera({0, 15, 0})).points[30].y(), level.points[30].y() - 5);
  const Landmarks rolled = r.landmarks(r.camera({0, 0, 15}));
  EXPECT_LT(rolled.points[45].y(), rolled.points[36].y() - 20);
}

}  // namespace
}  // namespace fxr::render
