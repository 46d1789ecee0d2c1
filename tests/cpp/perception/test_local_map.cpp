#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "sylva/core/error.hpp"
#include "sylva/perception/local_map.hpp"

using namespace sylva;
using namespace sylva::perception;

namespace {
// A scene: a wall at x = 5 and a pole at (4, 1.5), as local-frame points.
std::vector<Eigen::Vector3d> scene() {
  std::vector<Eigen::Vector3d> p;
  for (double y = -3; y <= 3; y += 0.05)
    for (double z = 0; z <= 3; z += 0.05) p.emplace_back(5.0 + 0.3 * std::sin(2 * y), y, z);
  for (double z = 0; z <= 3; z += 0.02)
    for (double a = 0; a < 6.28; a += 0.2) p.emplace_back(4 + 0.15 * std::cos(a), 1.5 + 0.15 * std::sin(a), z);
  for (double x = 1; x <= 5; x += 0.1)
    for (double y = -3; y <= 3; y += 0.1) p.emplace_back(x, y, 0.05 * x);
  return p;
}
PointCloud toSensor(const std::vector<Eigen::Vector3d>& world, const Eigen::Isometry3d& local_T_sensor) {
  PointMatrix m(static_cast<Eigen::Index>(world.size()), 3);
  Eigen::Isometry3d inv = local_T_sensor.inverse();
  for (std::size_t i = 0; i < world.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = (inv * world[i]).transpose();
  return PointCloud(std::move(m));
}
}  // namespace

TEST(LocalMapAssembler, StitchesFromJointStates) {
  LocalMapAssemblerConfig cfg;
  cfg.voxel_size_m = 0.0;
  cfg.cabin_crop_box_m.clear();
  LocalMapAssembler a(cfg);
  Eigen::Isometry3d ext = Eigen::Isometry3d::Identity();
  ext.translation() = Eigen::Vector3d(0.5, 0.3, 0.8);
  ext.linear() = Eigen::AngleAxisd(1.5708, Eigen::Vector3d::UnitX()).toRotationMatrix();  // rolled 90 deg
  a.setSensorExtrinsic("tilted", ext);
  auto world = scene();
  std::vector<SweepScan> scans;
  for (double yaw : {-0.52, 0.0, 0.52}) {
    SweepScan s;
    s.sensor = "tilted";
    s.chassis_roll_rad = 0.05;
    s.chassis_pitch_rad = -0.08;
    s.cabin_yaw_rad = yaw;
    s.points = toSensor(world, a.sensorPose("tilted", 0.05, -0.08, yaw));
    scans.push_back(s);
  }
  LocalMapReport rep;
  PointCloud map = a.assemble(scans, &rep);
  ASSERT_EQ(map.size(), 3 * world.size());
  for (std::size_t i = 0; i < world.size(); i += 97) {
    EXPECT_LT((map.point(i) - world[i]).norm(), 1e-9);
    EXPECT_LT((map.point(2 * world.size() + i) - world[i]).norm(), 1e-9);
  }
  EXPECT_EQ(rep.scans_by_icp, 0u);
  EXPECT_THROW(a.sensorPose("other", 0, 0, 0), InvalidArgument);
}

TEST(LocalMapAssembler, IcpPlacesScanWithoutYawReading) {
  LocalMapAssemblerConfig cfg;
  cfg.voxel_size_m = 0.0;
  cfg.cabin_crop_box_m.clear();
  cfg.icp_max_iterations = 100;
  LocalMapAssembler a(cfg);
  a.setSensorExtrinsic("lidar", Eigen::Isometry3d::Identity());
  auto world = scene();
  std::vector<SweepScan> scans(2);
  scans[0].sensor = scans[1].sensor = "lidar";
  scans[0].cabin_yaw_rad = 0.0;
  scans[0].points = toSensor(world, a.sensorPose("lidar", 0, 0, 0.0));
  scans[1].points = toSensor(world, a.sensorPose("lidar", 0, 0, 0.06));  // the true yaw, not reported
  LocalMapReport rep;
  PointCloud map = a.assemble(scans, &rep);
  EXPECT_EQ(rep.scans_by_icp, 1u);
  // Without ICP the scan would sit where the last yaw (0) puts it: ~0.3 m off at 5 m range.
  Eigen::Isometry3d wrong = a.sensorPose("lidar", 0, 0, 0.0);
  double worst = 0, worst_guess = 0;
  for (std::size_t i = 0; i < world.size(); i += 31) {
    worst = std::max(worst, (map.point(world.size() + i) - world[i]).norm());
    Eigen::Vector3d guess = wrong * scans[1].points.point(i);
    worst_guess = std::max(worst_guess, (guess - world[i]).norm());
  }
  EXPECT_GT(worst_guess, 0.25);
  EXPECT_LT(worst, 0.3 * worst_guess);
  std::vector<SweepScan> bad(1);
  bad[0].sensor = "lidar";
  EXPECT_THROW(a.assemble(bad), InvalidArgument);
}

TEST(LocalMapAssembler, CropsToArmReachInCabinFrame) {
  LocalMapAssemblerConfig cfg;
  cfg.cabin_crop_box_m = {0.0, -2.0, -3.0, 4.6, 2.0, 5.0};
  cfg.voxel_size_m = 0.0;
  LocalMapAssembler a(cfg);
  a.setSensorExtrinsic("lidar", Eigen::Isometry3d::Identity());
  std::vector<SweepScan> scans(1);
  scans[0].sensor = "lidar";
  scans[0].cabin_yaw_rad = 0.0;
  scans[0].points = toSensor(scene(), a.sensorPose("lidar", 0, 0, 0.0));
  PointCloud map = a.assemble(scans);
  ASSERT_GT(map.size(), 0u);
  for (std::size_t i = 0; i < map.size(); ++i) {
    EXPECT_LE(map.point(i).x(), 4.6 + 1e-9);
    EXPECT_LE(std::abs(map.point(i).y()), 2.0 + 1e-9);
  }
  LocalMapAssemblerConfig bad;
  bad.cabin_joint_xyz_m = {1.0};
  EXPECT_THROW(LocalMapAssembler{bad}, InvalidArgument);
}

TEST(SelfFilter, RemovesPointsOnTheMachine) {
  SelfFilter f;
  Eigen::Isometry3d arm = Eigen::Isometry3d::Identity();
  arm.translation() = Eigen::Vector3d(2, 0, 1);
  arm.linear() = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  f.setShapes({BodyShape::box("boom", arm, Eigen::Vector3d(1.0, 0.2, 0.2)),
               BodyShape::cylinder("leg", Eigen::Vector3d(-1, 1, 0), Eigen::Vector3d(-1, 1, 1), 0.3)});
  PointMatrix m(5, 3);
  m << 2, 0, 1,      // inside the boom
      2.8, 0.45, 1,  // along the rotated boom axis, inside
      -1, 1.35, 0.5, // inside the padded leg
      0, 0, 3,       // free
      -1, 2, 0.5;    // free
  PointCloud c(m);
  SelfFilterResult r = f.filter(c);
  EXPECT_EQ(r.removed, 3u);
  ASSERT_EQ(r.cloud.size(), 2u);
  EXPECT_EQ(r.removed_per_shape[0], 2u);
  EXPECT_EQ(r.removed_per_shape[1], 1u);
  auto mask = f.keepMask(c);
  EXPECT_TRUE(mask[3]);
  EXPECT_FALSE(mask[0]);
  EXPECT_THROW(BodyShape::cylinder("x", Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 0.1), InvalidArgument);
  SelfFilterConfig bad;
  bad.padding_m = -1;
  EXPECT_THROW(SelfFilter{bad}, InvalidArgument);
}
