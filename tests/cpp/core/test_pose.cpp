#include <gtest/gtest.h>

#include "sylva/core/pose.hpp"

using namespace sylva;

TEST(Pose2, ComposeWithInverseIsIdentity) {
  const Pose2 a(1.0, -2.0, 0.7);
  const Pose2 id = a * a.inverse();
  EXPECT_NEAR(id.x, 0.0, 1e-12);
  EXPECT_NEAR(id.y, 0.0, 1e-12);
  EXPECT_NEAR(id.yaw_rad, 0.0, 1e-12);
}

TEST(Pose2, TransformRotatesThenTranslates) {
  const Pose2 a(1.0, 0.0, M_PI / 2);
  const Eigen::Vector2d p = a.transform({1.0, 0.0});
  EXPECT_NEAR(p.x(), 1.0, 1e-12);
  EXPECT_NEAR(p.y(), 1.0, 1e-12);
}

TEST(Pose2, WrapAngleRange) {
  EXPECT_NEAR(wrapAngle(3 * M_PI), M_PI, 1e-12);
  EXPECT_NEAR(wrapAngle(-M_PI), M_PI, 1e-12);
  EXPECT_NEAR(wrapAngle(0.5), 0.5, 1e-12);
  EXPECT_NEAR(wrapAngle(-7.0), -7.0 + 2 * M_PI, 1e-12);
}

TEST(Pose3, RpyRoundTrip) {
  const Pose3 p = Pose3::fromRpy({1, 2, 3}, 0.1, -0.2, 2.5);
  const Eigen::Vector3d rpy = p.rpy();
  EXPECT_NEAR(rpy.x(), 0.1, 1e-12);
  EXPECT_NEAR(rpy.y(), -0.2, 1e-12);
  EXPECT_NEAR(rpy.z(), 2.5, 1e-12);
  const Pose3 q = p * p.inverse();
  EXPECT_NEAR(q.translation.norm(), 0.0, 1e-12);
  EXPECT_NEAR(q.rotation.angularDistance(Eigen::Quaterniond::Identity()), 0.0, 1e-9);
}
