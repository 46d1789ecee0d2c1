// Deskewing against the LiDAR simulator's own motion model.
#include <gtest/gtest.h>

#include "sylva/core/error.hpp"
#include "sylva/localization/deskew.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/lidar.hpp"

using namespace sylva;
using namespace sylva::localization;

TEST(SensorMotion, InterpolatesAndExtrapolates) {
  const Pose3 a = Pose3::fromRpy({1, 2, 0}, 0.0, 0.0, 0.1);
  const Pose3 b = Pose3::fromRpy({3, 2, 1}, 0.02, 0.0, 0.5);
  const SensorMotion m(a, 10.0, b, 11.0);
  EXPECT_LT((m.poseAt(10.0).translation - a.translation).norm(), 1e-12);
  EXPECT_LT((m.poseAt(11.0).translation - b.translation).norm(), 1e-12);
  EXPECT_LT(m.poseAt(11.0).rotation.angularDistance(b.rotation), 1e-9);
  EXPECT_NEAR(m.poseAt(12.0).translation.x(), 5.0, 1e-12);  // constant velocity beyond b
  EXPECT_NEAR(m.poseAt(10.5).toPose2().yaw_rad, 0.3, 1e-3);
  const Pose3 rel = m.relative(10.0, 11.0);
  EXPECT_LT((rel.translation - (a.inverse() * b).translation).norm(), 1e-9);
  EXPECT_THROW(SensorMotion(a, 1.0, b, 1.0), InvalidArgument);
  const SensorMotion v = SensorMotion::fromVelocity({1, 0, 0}, {0, 0, 0.5});
  EXPECT_NEAR(v.poseAt(2.0).translation.x(), 2.0, 1e-12);
  EXPECT_NEAR(v.poseAt(2.0).toPose2().yaw_rad, 1.0, 1e-9);
}

TEST(Deskew, UndoesTheSweepMotionOfTheSimulator) {
  sim::ForestConfig fc;
  fc.size_x_m = 24;
  fc.size_y_m = 24;
  fc.applyClutterLevel("none");
  fc.seed = 4;
  const sim::ForestWorld world = sim::ForestWorld::generate(fc);
  sim::LidarModel model = sim::LidarModel::ousterOs1_64();
  model.horizontal_samples = 256;
  model.range_noise_sigma_m = 0.0;
  const sim::LidarSimulator lidar(model);
  // Fast motion over one sweep: 1 m forward and 0.3 rad of turn (a skid-steer spin).
  const double h = world.terrainHeight(12, 12) + 2.0;
  const Pose3 start = Pose3::fromRpy({11.5, 12, h}, 0.0, 0.0, 0.2);
  const Pose3 end = Pose3::fromRpy({12.5, 12.1, h}, 0.01, 0.0, 0.5);
  sim::ScanOptions opt;
  opt.start_time_s = 100.0;
  const sim::LidarScan raw = lidar.scan(world, start, end, 9, opt);
  opt.frame = sim::ScanFrame::World;
  const sim::LidarScan truth = lidar.scan(world, start, end, 9, opt);
  ASSERT_GT(raw.cloud.size(), 5000u);
  ASSERT_EQ(raw.cloud.size(), truth.cloud.size());
  // The simulator moves the pose from start (column 0) to end (last column).
  const double t_end = 100.0 + (1.0 / model.rate_hz) * (model.horizontal_samples - 1) / model.horizontal_samples;
  const SensorMotion motion(start, 100.0, end, t_end);
  const PointCloud deskewed = deskewScan(raw.cloud, motion, 100.0);
  ASSERT_EQ(deskewed.size(), raw.cloud.size());
  ASSERT_EQ(deskewed.intensity.size(), raw.cloud.size());
  double worst = 0.0, worst_raw = 0.0;
  for (std::size_t i = 0; i < raw.cloud.size(); ++i) {
    const Eigen::Vector3d w = truth.cloud.point(i);
    worst = std::max(worst, (start.transform(deskewed.point(i)) - w).norm());
    worst_raw = std::max(worst_raw, (start.transform(raw.cloud.point(i)) - w).norm());
  }
  EXPECT_LT(worst, 1e-6);     // exact up to rounding: the same motion model
  EXPECT_GT(worst_raw, 1.0);  // and the skew was large
  // Reference at the end of the sweep: the cloud in the end frame.
  const PointCloud at_end = deskewScan(raw.cloud, motion, t_end);
  EXPECT_LT((end.transform(at_end.point(0)) - truth.cloud.point(0)).norm(), 1e-6);
  // A static motion leaves the scan unchanged.
  EXPECT_EQ(deskewScan(raw.cloud, SensorMotion(), 100.0).xyz(), raw.cloud.xyz());
}

TEST(Deskew, NeedsTimestamps) {
  PointCloud c(PointMatrix::Zero(4, 3));
  try {
    deskewScan(c, SensorMotion::fromVelocity({1, 0, 0}, {0, 0, 0}), 0.0);
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("timestamps"), std::string::npos);
  }
  c.timestamp = {0.0, 0.1};
  EXPECT_THROW(deskewScan(c, SensorMotion(), 0.0), InvalidArgument);
}
