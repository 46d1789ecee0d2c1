// Scan sequences: sensor-frame scans consistent with the ground-truth poses, determinism,
// odometry that drifts but keeps roll/pitch, machine rear FOV, config validation.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/sim/scan_sequence.hpp"

using namespace sylva;
using namespace sylva::sim;

namespace {
ForestConfig smallStand() {
  ForestConfig c;
  c.size_x_m = c.size_y_m = 20.0;
  c.density_trees_per_m2 = 0.08;
  c.applyClutterLevel("none");
  c.seed = 3;
  return c;
}
ScanSequenceConfig smallSequence() {
  ScanSequenceConfig c;
  c.walk.lidar.beams = 16;
  c.walk.lidar.horizontal_samples = 256;
  c.scan_spacing_m = 2.0;
  c.max_length_m = 12.0;
  return c;
}
}  // namespace

TEST(ScanSequence, SensorFrameScansMatchGroundTruth) {
  const ForestWorld w = ForestWorld::generate(smallStand());
  const ScanSequenceConfig cfg = smallSequence();
  const ScanSequence seq = simulateScanSequence(w, cfg);
  ASSERT_EQ(seq.scans.size(), 7u);  // 0, 2, ..., 12 m
  ASSERT_EQ(seq.ground_truth.size(), seq.scans.size());
  ASSERT_EQ(seq.odometry.size(), seq.scans.size());
  for (std::size_t k = 0; k < seq.scans.size(); ++k) {
    const PointCloud& c = seq.scans[k];
    ASSERT_GT(c.size(), 500u);
    ASSERT_EQ(c.timestamp.size(), c.size());
    // Timestamps span one sweep starting at the scan's time.
    const auto [lo, hi] = std::minmax_element(c.timestamp.begin(), c.timestamp.end());
    EXPECT_GE(*lo, seq.time_s[k] - 1e-9);
    EXPECT_LE(*hi, seq.time_s[k] + seq.sweep_duration_s + 1e-9);
    if (k > 0) {
      EXPECT_NEAR(seq.time_s[k] - seq.time_s[k - 1], 2.0 / cfg.walk.walking_speed_mps, 1e-9);
    }
    // Every point brought to the world with the sensor pose at its own time (start -> end
    // pose interpolated by the timestamp) lies on a world surface: a ray from the sensor
    // towards it hits something at the point's range (up to the range noise). Rays below
    // the crowns only, where no foliage sampling is involved.
    int agree = 0, total = 0;
    const int cols = static_cast<int>(std::lround(cfg.walk.lidar.horizontal_samples));
    const double last_col_s = seq.sweep_duration_s * (cols - 1) / cols;
    for (std::size_t i = 0; i < c.size(); i += 3) {
      const Eigen::Vector3d q = c.point(i);
      if (q.z() > -0.3) continue;
      const Pose3 at = interpolatePose(seq.ground_truth[k], seq.ground_truth_end[k],
                                       (c.timestamp[i] - seq.time_s[k]) / last_col_s);
      const Eigen::Vector3d o = at.translation;
      const Eigen::Vector3d p = at.transform(q);
      const Eigen::Vector3d dir = (p - o).normalized();
      RayHit hit;
      ++total;
      if (w.raycast(o, dir, 100.0, 7, hit) && std::abs(hit.range_m - (p - o).norm()) < 0.1) ++agree;
    }
    EXPECT_GT(total, 20);
    EXPECT_GT(agree, total * 95 / 100) << "scan " << k;
  }
  // The sensor moves along the walk at the configured height.
  EXPECT_NEAR((seq.ground_truth[1].translation - seq.ground_truth[0].translation).head<2>().norm(), 2.0, 0.3);
  const Eigen::Vector3d p0 = seq.ground_truth[0].translation;
  EXPECT_NEAR(p0.z() - w.terrainHeight(p0.x(), p0.y()), cfg.walk.sensor_height_m, 0.1);
}

TEST(ScanSequence, DeterministicAndSeeded) {
  const ForestWorld w = ForestWorld::generate(smallStand());
  ScanSequenceConfig cfg = smallSequence();
  cfg.max_length_m = 4.0;
  const ScanSequence a = simulateScanSequence(w, cfg), b = simulateScanSequence(w, cfg);
  ASSERT_EQ(a.scans.size(), b.scans.size());
  for (std::size_t k = 0; k < a.scans.size(); ++k) {
    ASSERT_EQ(a.scans[k].size(), b.scans[k].size());
    EXPECT_EQ((a.scans[k].xyz() - b.scans[k].xyz()).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ((a.odometry[k].translation - b.odometry[k].translation).norm(), 0.0);
  }
  cfg.seed = 2;
  const ScanSequence c = simulateScanSequence(w, cfg);
  EXPECT_GT((c.odometry.back().translation - a.odometry.back().translation).norm(), 1e-6);
}

TEST(ScanSequence, OdometryDriftsButKeepsGravity) {
  const ForestWorld w = ForestWorld::generate(smallStand());
  ScanSequenceConfig cfg = smallSequence();
  cfg.walk.lidar.beams = 2;  // scans are not looked at here
  cfg.walk.lidar.horizontal_samples = 8;
  cfg.scan_spacing_m = 0.5;
  cfg.max_length_m = 0.0;  // the whole walk
  cfg.odometry_yaw_bias_rad_per_m = 0.004;
  const ScanSequence seq = simulateScanSequence(w, cfg);
  EXPECT_GT(seq.path_length_m, 40.0);
  EXPECT_EQ((seq.odometry[0].translation - seq.ground_truth[0].translation).norm(), 0.0);
  const double end_err = (seq.odometry.back().translation - seq.ground_truth.back().translation).norm();
  EXPECT_GT(end_err, 0.3);  // it drifts ...
  EXPECT_LT(end_err, 0.3 * seq.path_length_m);  // ... but is a usable prior
  double max_rp = 0.0;
  for (std::size_t k = 0; k < seq.odometry.size(); ++k) {
    const Eigen::Vector3d e = seq.odometry[k].rpy() - seq.ground_truth[k].rpy();
    max_rp = std::max({max_rp, std::abs(e.x()), std::abs(e.y())});
  }
  EXPECT_LT(max_rp, 0.02);
  // Zero noise: odometry equals the truth.
  cfg.odometry_translation_noise = cfg.odometry_yaw_noise_rad_per_m = cfg.odometry_yaw_bias_rad_per_m = 0.0;
  cfg.odometry_scale_error = cfg.odometry_roll_pitch_noise_rad = 0.0;
  const ScanSequence ideal = simulateScanSequence(w, cfg);
  for (std::size_t k = 0; k < ideal.odometry.size(); ++k) {
    EXPECT_LT((ideal.odometry[k].translation - ideal.ground_truth[k].translation).norm(), 1e-6);
    EXPECT_GT(std::abs(ideal.odometry[k].rotation.dot(ideal.ground_truth[k].rotation)), 1.0 - 1e-9);
  }
}

TEST(ScanSequence, MachineLooksRearwards) {
  ForestConfig wc = smallStand();
  wc.layout = "alley";
  const ForestWorld w = ForestWorld::generate(wc);
  ScanSequenceConfig cfg = smallSequence();
  cfg.platform = "machine";
  cfg.max_length_m = 4.0;
  const ScanSequence seq = simulateScanSequence(w, cfg);
  ASSERT_GE(seq.scans.size(), 2u);
  // The sensor faces backwards: its +x points against the direction of travel.
  const Eigen::Vector3d travel = seq.ground_truth[1].translation - seq.ground_truth[0].translation;
  const Eigen::Vector3d fwd = seq.ground_truth[0].rotation * Eigen::Vector3d::UnitX();
  EXPECT_LT(fwd.dot(travel.normalized()), -0.9);
  // ~180 deg FOV centred on the sensor's +x: no point behind the sensor's y-z plane (beyond noise).
  for (std::size_t i = 0; i < seq.scans[0].size(); ++i) ASSERT_GT(seq.scans[0].point(i).x(), -0.2);
  EXPECT_NEAR(seq.ground_truth[0].translation.z() -
                  w.terrainHeight(seq.ground_truth[0].translation.x(), seq.ground_truth[0].translation.y()),
              cfg.machine_sensor_z_m, 0.3);
}

TEST(ScanSequence, RejectsBadConfig) {
  ScanSequenceConfig cfg;
  cfg.platform = "drone";
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg = ScanSequenceConfig();
  cfg.scan_spacing_m = 0.0;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg = ScanSequenceConfig();
  cfg.odometry_translation_noise = -0.1;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  try {
    cfg.validate();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("odometry_translation_noise"), std::string::npos);
  }
}

TEST(ScanSequence, WorldFrameIsTheSameRaysAtTheirTruePoses) {
  const ForestWorld w = ForestWorld::generate(smallStand());
  ScanSequenceConfig cfg = smallSequence();
  cfg.max_length_m = 2.0;
  const ScanSequence sensor = simulateScanSequence(w, cfg);
  cfg.world_frame = true;
  const ScanSequence world = simulateScanSequence(w, cfg);
  ASSERT_EQ(sensor.scans.size(), world.scans.size());
  const int cols = cfg.walk.lidar.horizontal_samples;
  const double last_col_s = sensor.sweep_duration_s * (cols - 1) / cols;
  for (std::size_t k = 0; k < sensor.scans.size(); ++k) {
    ASSERT_EQ(sensor.scans[k].size(), world.scans[k].size());
    for (std::size_t i = 0; i < sensor.scans[k].size(); i += 11) {
      const Pose3 at = interpolatePose(sensor.ground_truth[k], sensor.ground_truth_end[k],
                                       (sensor.scans[k].timestamp[i] - sensor.time_s[k]) / last_col_s);
      EXPECT_LT((at.transform(sensor.scans[k].point(i)) - world.scans[k].point(i)).norm(), 1e-6);
    }
  }
}
