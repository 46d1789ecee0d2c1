// IcpLocalizer on a simulated machine drive: accuracy against ground truth, and health
// (a ground-only clearing, a crowd of unmapped people) reported instead of jumps.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "localization/localization_test_world.hpp"
#include "sylva/core/error.hpp"
#include "sylva/localization/icp_localizer.hpp"
#include "sylva/sim/lidar.hpp"

using namespace sylva;
using namespace sylva::localization;

TEST(IcpLocalizer, TracksASimulatedDriveWithOdometry) {
  const auto& stand = loctest::testStand();
  const auto& d = stand.drive;
  ASSERT_GE(d.scans.size(), 10u);
  IcpLocalizer loc(stand.map);
  EXPECT_EQ(loc.update(d.scans[0], d.time_s[0]).status, LocalizationStatus::NotInitialized);
  loc.initialize(d.ground_truth[0], d.time_s[0], d.odometry[0]);
  double sum = 0.0, worst = 0.0, odo_worst = 0.0;
  for (std::size_t i = 1; i < d.scans.size(); ++i) {
    const LocalizationResult r = loc.update(d.scans[i], d.time_s[i], d.odometry[i]);
    EXPECT_EQ(r.status, LocalizationStatus::Ok) << "scan " << i << ": " << icpStatusName(r.icp.status);
    const double e = (r.pose.translation - d.ground_truth[i].translation).norm();
    std::printf("scan %zu: err %.3f m (dz %.3f) yaw err %.4f, inliers %.2f, t-info %.3f, r-info %.3f, %d pts, %d it, %.1f ms\n", i, e,
                r.pose.translation.z() - d.ground_truth[i].translation.z(), rotationAngle(r.pose, d.ground_truth[i]),
                r.icp.inlier_ratio, r.icp.translation_eigenvalues(0), r.icp.rotation_eigenvalues(0), r.scan_points_used,
                r.icp.iterations, r.time_ms);
    sum += e;
    worst = std::max(worst, e);
    odo_worst = std::max(odo_worst, (d.odometry[i].translation - d.ground_truth[i].translation).norm());
    EXPECT_LT(rotationAngle(r.pose, d.ground_truth[i]), 0.03) << "scan " << i;
    EXPECT_LE(r.scan_points_used, loc.config().max_scan_points);
    EXPECT_GT(r.covariance(0, 0), 0.0);
  }
  const double mean = sum / static_cast<double>(d.scans.size() - 1);
  // Targets: mean <= 0.05 m, max <= 0.20 m. Measured here 0.029 / 0.132 m with the
  // sweep-motion estimate (0.073 / 0.21 m before it, the error mostly vertical).
  EXPECT_LT(mean, 0.05);
  EXPECT_LT(worst, 0.20);
  EXPECT_GT(odo_worst, 0.05);  // the odometry did drift
}

TEST(IcpLocalizer, ConstantVelocityWithoutOdometry) {
  const auto& stand = loctest::testStand();
  const auto& d = stand.drive;
  IcpLocalizer loc(stand.map);
  // One scan with odometry gives the velocity; from then on constant-velocity prediction
  // (scans are 1 m apart on a straight alley lane).
  loc.initialize(d.ground_truth[0], d.time_s[0], d.odometry[0]);
  ASSERT_TRUE(loc.update(d.scans[1], d.time_s[1], d.odometry[1]).ok());
  double worst = 0.0;
  for (std::size_t i = 2; i < 8; ++i) {
    const LocalizationResult r = loc.update(d.scans[i], d.time_s[i]);
    EXPECT_TRUE(r.ok()) << "scan " << i << ": " << icpStatusName(r.icp.status);
    worst = std::max(worst, (r.pose.translation - d.ground_truth[i].translation).norm());
  }
  EXPECT_LT(worst, 0.2);
}

TEST(IcpLocalizer, CrowdOfUnmappedPeopleIsNeverAWrongSuccess) {
  const auto& stand = loctest::testStand();
  const auto& d = stand.drive;
  const std::size_t k = 5;
  // People (0.25 m radius, 1.8 m tall) packed around the sensor's rear view, not in the map.
  sim::ScanOptions opt;
  opt.start_time_s = d.time_s[k];
  const Pose3& truth = d.ground_truth[k];
  for (int ring = 0; ring < 3; ++ring)
    for (int a = 0; a < 30; ++a) {
      const double az = -M_PI / 2.0 + M_PI * (a + 0.5 * ring) / 30.0;  // inside the FOV (centred on sensor +x)
      const double r = 2.6 + 0.6 * ring;
      const Eigen::Vector3d local(r * std::cos(az), r * std::sin(az), 0.0);
      const Eigen::Vector3d w = truth.transform(local);
      const double g = stand.world.terrainHeight(w.x(), w.y());
      opt.extra_primitives.push_back(sim::Primitive::cylinder({w.x(), w.y(), g}, {w.x(), w.y(), g + 1.8}, 0.25));
    }
  sim::ScanSequenceConfig sc;
  sim::LidarModel model = sim::LidarModel::ousterOs1_64();
  model.horizontal_fov_rad = sc.machine_fov_rad;
  const sim::LidarSimulator lidar(model);
  const sim::LidarScan crowded = lidar.scan(stand.world, truth, d.ground_truth_end[k], 11, opt);
  IcpLocalizer loc(stand.map);
  loc.initialize(d.ground_truth[k - 1], d.time_s[k - 1], d.odometry[k - 1]);
  const LocalizationResult r = loc.update(crowded.cloud, d.time_s[k], d.odometry[k]);
  std::printf("crowd: %zu points, status %s, inliers %.2f, err %.3f\n", crowded.cloud.size(),
              icpStatusName(r.icp.status), r.icp.inlier_ratio, (r.pose.translation - truth.translation).norm());
  EXPECT_LT(r.icp.inlier_ratio, 0.95);  // the crowd hides part of the mapped scene
  if (r.ok()) {
    // Accepted only if right.
    EXPECT_LT((r.pose.translation - truth.translation).norm(), 0.2);
  } else {
    // Flagged: no jump, the reported pose is the odometry prediction.
    EXPECT_LT((r.pose.translation - r.prediction.translation).norm(), 1e-12);
    EXPECT_LT((r.pose.translation - truth.translation).norm(), 0.3);
  }
}

TEST(IcpLocalizer, GroundOnlyClearingIsDegenerate) {
  sim::ForestConfig fc;
  fc.size_x_m = 30;
  fc.size_y_m = 30;
  fc.layout = "uniform";
  fc.density_trees_per_m2 = 1e-6;
  fc.applyClutterLevel("none");
  fc.seed = 2;
  const sim::ForestWorld clearing = sim::ForestWorld::generate(fc);
  ASSERT_LE(clearing.trees().size(), 1u);
  const auto map = loctest::mapFromWalk(clearing, 6.0);
  sim::ScanSequenceConfig sc;
  sc.platform = "machine";
  sc.max_length_m = 4.0;
  sc.seed = 5;
  const sim::ScanSequence d = sim::simulateScanSequence(clearing, sc);
  ASSERT_GE(d.scans.size(), 3u);
  IcpLocalizer loc(map);
  // Start 0.3 m off: on flat ground nothing could pull the pose back, and ICP must not
  // pretend it did.
  Pose3 start = d.ground_truth[0];
  start.translation.x() += 0.3;
  loc.initialize(start, d.time_s[0], d.odometry[0]);
  const LocalizationResult r = loc.update(d.scans[1], d.time_s[1], d.odometry[1]);
  EXPECT_EQ(r.status, LocalizationStatus::LowConfidence) << icpStatusName(r.icp.status);
  EXPECT_TRUE(r.icp.health.degenerate);
  EXPECT_LT(r.icp.translation_eigenvalues(0), loc.config().icp.min_translation_information);
  EXPECT_LT((r.pose.translation - r.prediction.translation).norm(), 1e-12);
  // Repeated failures end in Lost.
  LocalizationResult last = r;
  for (int i = 0; i < loc.config().max_consecutive_failures; ++i) last = loc.update(d.scans[2], d.time_s[2] + 0.1 * (i + 1));
  EXPECT_EQ(last.status, LocalizationStatus::Lost);
}

// Ground and one straight wall along x: the scan fixes y (the wall), z, roll, pitch (the
// ground) and yaw (the wall's extent) but not x, the situation of a sparse stand seen past
// the arm or out of a stand's edge (a few trunks in one direction). The registration is
// right across x; taking none of it (the localizer before Partial) leaves the estimate
// without fixes until the mission declares the localization lost, at a machine standing still.
TEST(IcpLocalizer, ScanConstrainingAllButOneDirectionGivesAPartialFix) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> jitter(-0.02, 0.02);
  auto scene = [&](double step) {
    std::vector<Eigen::Vector3d> pts;
    for (double x = -20.0; x <= 20.0; x += step)
      for (double y = -20.0; y <= 8.0; y += step) pts.emplace_back(x + jitter(rng), y + jitter(rng), 0.1 * std::sin(0.3 * y));
    for (double x = -20.0; x <= 20.0; x += step)
      for (double z = 0.0; z <= 4.0; z += step) pts.emplace_back(x + jitter(rng), 8.0 + jitter(rng), z);
    Eigen::Matrix3Xd m(3, static_cast<Eigen::Index>(pts.size()));
    for (std::size_t i = 0; i < pts.size(); ++i) m.col(static_cast<Eigen::Index>(i)) = pts[i];
    return m;
  };
  const auto map = std::make_shared<const VoxelMap>(VoxelMap::build(scene(0.1)));
  const Pose3 truth = Pose3::fromRpy({1.0, 0.5, 2.5}, 0.0, 0.0, 0.2);
  const Eigen::Matrix3Xd world = scene(0.13);
  const Eigen::Matrix3Xd local =
      (truth.rotation.conjugate().toRotationMatrix() * (world.colwise() - truth.translation));
  PointCloud scan(PointMatrix(local.transpose()));
  // The prediction 0.3 m off along x, 0.15 m across it, 0.02 rad in yaw.
  const Pose3 start = Pose3::fromRpy(truth.translation + Eigen::Vector3d(0.3, -0.15, 0.0), 0.0, 0.0, 0.22);

  IcpLocalizer loc(map);
  loc.initialize(start, 0.0);
  const LocalizationResult r = loc.update(scan, 0.1);
  std::printf("wall: status %s (icp %s), t-info %.4f %.4f %.4f, r-info %.4f, converged %d, last step %.5f m "
              "%.6f rad, direction %.3f %.3f %.3f\n",
              localizationStatusName(r.status), icpStatusName(r.icp.status), r.icp.translation_eigenvalues(0),
              r.icp.translation_eigenvalues(1), r.icp.translation_eigenvalues(2), r.icp.rotation_eigenvalues(0),
              r.icp.health.converged ? 1 : 0, r.icp.last_step_m, r.icp.last_step_rad, r.unconstrained_direction.x(),
              r.unconstrained_direction.y(), r.unconstrained_direction.z());
  ASSERT_EQ(r.status, LocalizationStatus::Partial) << icpStatusName(r.icp.status);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.icp.status, IcpStatus::Degenerate);
  EXPECT_EQ(r.consecutive_failures, 1);  // x (horizontal) only dead-reckons: towards Lost
  EXPECT_GT(std::abs(r.unconstrained_direction.x()), 0.99);
  EXPECT_NEAR(r.unconstrained_direction.norm(), 1.0, 1e-9);
  // Across x the scan's pose, along x the prediction's.
  EXPECT_NEAR(r.pose.translation.y(), truth.translation.y(), 0.02);
  EXPECT_NEAR(r.pose.translation.z(), truth.translation.z(), 0.02);
  EXPECT_LT(rotationAngle(r.pose, truth), 0.003);
  EXPECT_NEAR(r.unconstrained_direction.dot(r.pose.translation - start.translation), 0.0, 1e-9);
  // The variance along x keeps the dead reckoning's, not the fit's.
  EXPECT_GT(r.covariance(0, 0), r.covariance(1, 1));
  // A stream of them ends in Lost, as rejected scans do.
  LocalizationResult last = r;
  for (int i = 1; i < loc.config().max_consecutive_failures; ++i) last = loc.update(scan, 0.1 + 0.1 * i);
  EXPECT_EQ(last.status, LocalizationStatus::Lost);

  // Off, the same scan is only a failure (no information from it at all).
  IcpLocalizerConfig strict;
  strict.partial_when_degenerate = false;
  IcpLocalizer old(map, strict);
  old.initialize(start, 0.0);
  const LocalizationResult o = old.update(scan, 0.1);
  EXPECT_EQ(o.status, LocalizationStatus::LowConfidence);
  EXPECT_LT((o.pose.translation - start.translation).norm(), 1e-12);
}

TEST(IcpLocalizer, BadInput) {
  EXPECT_THROW(IcpLocalizer(nullptr), InvalidArgument);
  IcpLocalizerConfig c;
  c.max_range_m = 1.0;
  try {
    c.validate();
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("max_range_m"), std::string::npos);
  }
  const IcpLocalizerConfig back = configFromYaml<IcpLocalizerConfig>("icp:\n  max_iterations: 9\nscan_voxel_size_m: 0.3\n");
  EXPECT_EQ(back.icp.max_iterations, 9);
  EXPECT_DOUBLE_EQ(back.scan_voxel_size_m, 0.3);
  Eigen::Matrix3Xd p(3, 3);
  p << 1, 5, 50, 0, 0, 0, 0, 0, 0;
  EXPECT_EQ(cropRange(p, 2.0, 40.0).cols(), 1);
  EXPECT_EQ(strideSubsample(Eigen::Matrix3Xd::Zero(3, 100), 10).cols(), 10);
}

// A scan 0.54 m off must not be accepted as Ok (bench_localization met one): the
// simulated machine rocked ~11 deg within one 0.1 s sweep (the sensor 3 m above the axles
// moved 0.46 m), the odometry only knows poses at scan times, so the deskewed scan was
// distorted, ICP slid 0.5 m down in z and stopped at the iteration cap, and a localizer that
// accepts NotConverged results unconditionally takes it. Reproduced here with a rocking
// sweep; that behaviour (no sweep estimate, any NotConverged accepted) is checked to be
// the wrong success, the default must be right or flagged.
TEST(IcpLocalizer, RockingSweepIsNeverAWrongSuccess) {
  const auto& stand = loctest::testStand();
  const auto& d = stand.drive;
  sim::LidarModel model = sim::LidarModel::ousterOs1_64();
  model.horizontal_fov_rad = 2.0 * M_PI;
  const sim::LidarSimulator lidar(model);
  IcpLocalizerConfig old_cfg;
  old_cfg.estimate_sweep_motion = false;
  old_cfg.not_converged_max_step_m = 1e9;
  old_cfg.not_converged_max_step_rad = 1e9;
  int old_wrong = 0;
  for (const std::size_t k : {std::size_t{8}, std::size_t{11}}) {
    const Pose3& start = d.ground_truth[k];
    // Pitch 0.2 rad and roll -0.14 rad about the axles (3 m below, 1.2 m ahead of the sensor) within the sweep.
    const Pose3 sensor_in_base = Pose3::fromRpy({-1.2, 0.0, 3.0}, 0.0, 0.0, 0.0);
    const Pose3 base = start * sensor_in_base.inverse();
    const Pose3 end = base * Pose3::fromRpy({0.0, 0.0, 0.0}, -0.14, 0.2, 0.0) * sensor_in_base;
    sim::ScanOptions opt;
    opt.start_time_s = d.time_s[k];
    const sim::LidarScan rocking = lidar.scan(stand.world, start, end, 17, opt);
    for (int variant = 0; variant < 2; ++variant) {
      IcpLocalizer loc(stand.map, variant == 0 ? old_cfg : IcpLocalizerConfig());
      loc.initialize(d.ground_truth[k - 1], d.time_s[k - 1], d.ground_truth[k - 1]);
      const LocalizationResult r = loc.update(rocking.cloud, d.time_s[k], d.ground_truth[k]);
      const double e = (r.pose.translation - start.translation).norm();
      std::printf("rocking scan %zu, %s: %s/%s err %.3f m, inliers %.2f, rmse %.3f, sweep %d\n", k,
                  variant == 0 ? "old" : "new", localizationStatusName(r.status), icpStatusName(r.icp.status), e,
                  r.icp.inlier_ratio, r.icp.rmse_m, r.sweep_estimated ? 1 : 0);
      if (variant == 0) {
        old_wrong += (r.ok() && e > 0.2) ? 1 : 0;
      } else {
        // Never a wrong success; here the sweep estimate recovers the scan.
        EXPECT_TRUE(r.ok()) << icpStatusName(r.icp.status);
        EXPECT_TRUE(r.sweep_estimated);
        if (r.ok()) {
          EXPECT_LT(e, 0.05) << "scan " << k;
        }
      }
    }
  }
  // The reproduction: the old behaviour accepts both rocking scans > 0.2 m off.
  EXPECT_EQ(old_wrong, 2);
}

TEST(PointToPlaneIcp, SweepAlignmentRejectsMismatchedTimes) {
  const auto& stand = loctest::testStand();
  const PointToPlaneIcp icp;
  const Eigen::Matrix3Xd pts = Eigen::Matrix3Xd::Zero(3, 5);
  EXPECT_THROW(icp.alignSweep(*stand.map, pts, Eigen::VectorXd::Zero(4), Pose3(), 0.3, 0.1), InvalidArgument);
  EXPECT_THROW(icp.alignSweep(*stand.map, pts, Eigen::VectorXd::Zero(5), Pose3(), 0.0, 0.1), InvalidArgument);
}
