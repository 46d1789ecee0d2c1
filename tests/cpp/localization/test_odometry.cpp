// LiDAR odometry on a simulated walk: beats the drifting prior, works without a prior,
// rejects bad input; the ATE helper.
#include <gtest/gtest.h>

#include "map_building_fixture.hpp"
#include "sylva/core/error.hpp"
#include "sylva/localization/lidar_odometry.hpp"
#include "sylva/localization/map_builder.hpp"

using namespace sylva;
using namespace sylva::localization;

TEST(LidarOdometry, BeatsTheDriftingPrior) {
  const sim::ForestWorld world = sim::ForestWorld::generate(test::smallMappingStand());
  sim::ScanSequenceConfig sc = test::smallMappingSequence(16.0);
  sc.odometry_yaw_bias_rad_per_m = 0.01;  // a bad prior: ~0.6 deg of heading drift per metre
  const sim::ScanSequence seq = sim::simulateScanSequence(world, sc);
  LidarOdometry odo;
  std::size_t registered = 0;
  for (std::size_t k = 0; k < seq.scans.size(); ++k) {
    const OdometryStep s = odo.addScan(seq.scans[k], seq.time_s[k], seq.odometry[k]);
    registered += s.registered ? 1 : 0;
    if (k > 0 && s.registered) {
      EXPECT_LT(s.rmse_m, 0.1);
      EXPECT_GT(s.source_points, 200u);
    }
  }
  EXPECT_GE(registered, seq.scans.size() - 2);
  ASSERT_EQ(odo.poses().size(), seq.scans.size());
  const double ate_prior = absoluteTrajectoryError(seq.odometry, seq.ground_truth, false);
  const double ate_odo = absoluteTrajectoryError(odo.poses(), seq.ground_truth, false);
  EXPECT_LT(ate_odo, 0.08) << "prior " << ate_prior;
  EXPECT_LT(ate_odo, 0.5 * ate_prior);
  // The first pose is the prior's.
  EXPECT_LT((odo.poses()[0].translation - seq.odometry[0].translation).norm(), 1e-12);
}

TEST(LidarOdometry, WorksWithoutAPrior) {
  const sim::ForestWorld world = sim::ForestWorld::generate(test::smallMappingStand());
  const sim::ScanSequence seq = sim::simulateScanSequence(world, test::smallMappingSequence(8.0));
  LidarOdometry odo;
  for (std::size_t k = 0; k < seq.scans.size(); ++k) odo.addScan(seq.scans[k], seq.time_s[k]);
  // Frame of the first scan: compare relative motions.
  std::vector<Pose3> truth_rel;
  for (const Pose3& p : seq.ground_truth) truth_rel.push_back(seq.ground_truth[0].inverse() * p);
  EXPECT_LT(absoluteTrajectoryError(odo.poses(), truth_rel, false), 0.08);
  EXPECT_LE(odo.failures(), 1u);
}

TEST(LidarOdometry, RejectsBadInput) {
  LidarOdometry odo;
  EXPECT_THROW(odo.addScan(PointCloud(), 0.0), InvalidArgument);
  PointCloud no_time(PointMatrix::Constant(50, 3, 2.0));
  EXPECT_THROW(odo.addScan(no_time, 0.0), InvalidArgument);
  PointCloud c(PointMatrix::Random(200, 3) * 10.0);
  c.timestamp.assign(200, 1.0);
  odo.addScan(c, 1.0);
  EXPECT_THROW(odo.addScan(c, 0.5), InvalidArgument);  // time goes backwards
  LidarOdometryConfig bad;
  bad.max_range_m = 0.5;
  EXPECT_THROW(LidarOdometry{bad}, InvalidArgument);
}

TEST(TrajectoryError, AlignmentRemovesARigidOffset) {
  std::vector<Pose3> truth, est;
  const Pose3 offset = Pose3::fromRpy({3.0, -1.0, 0.5}, 0.0, 0.0, 0.7);
  for (int i = 0; i < 20; ++i) {
    truth.push_back(Pose3::fromRpy({i * 1.0, std::sin(i * 0.3), 0.1 * i}, 0, 0, 0));
    est.push_back(offset * truth.back());
  }
  EXPECT_LT(absoluteTrajectoryError(est, truth, true), 1e-9);
  EXPECT_GT(absoluteTrajectoryError(est, truth, false), 1.0);
  est[5].translation.x() += 1.0;
  EXPECT_NEAR(absoluteTrajectoryError(est, est, true), 0.0, 1e-12);
  EXPECT_THROW(absoluteTrajectoryError(est, std::vector<Pose3>(3), true), InvalidArgument);
}
