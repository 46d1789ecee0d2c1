// Gyro streams: exact integration, rejection of bad streams, the simulated gyro against the
// simulator's motion, and deskewing with the gyro against the LiDAR-only deskew.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "map_building_fixture.hpp"
#include "sylva/core/error.hpp"
#include "sylva/localization/deskew.hpp"
#include "sylva/localization/gyro_stream.hpp"
#include "sylva/localization/lidar_odometry.hpp"
#include "sylva/sim/scan_sequence.hpp"

using namespace sylva;
using namespace sylva::localization;

namespace {
GyroStream constantRate(const Eigen::Vector3d& w, double rate_hz, double duration_s, const std::string& name = "test gyro") {
  const auto n = static_cast<Eigen::Index>(std::round(duration_s * rate_hz)) + 1;
  Eigen::VectorXd t(n);
  Eigen::MatrixX3d r(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    t[i] = 5.0 + static_cast<double>(i) / rate_hz;
    r.row(i) = w.transpose();
  }
  return GyroStream(t, r, name);
}

void expectRejected(const Eigen::VectorXd& t, const Eigen::MatrixX3d& r, const std::string& what) {
  try {
    GyroStream(t, r, "imu.csv");
    ADD_FAILURE() << "accepted: " << what;
  } catch (const InvalidArgument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("imu.csv"), std::string::npos) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  }
}
}  // namespace

TEST(GyroStream, IntegratesItsRatesExactly) {
  const GyroStream g = constantRate({0.0, 0.0, 1.0}, 100.0, 1.0);
  EXPECT_EQ(g.size(), 101u);
  EXPECT_DOUBLE_EQ(g.startTime(), 5.0);
  EXPECT_NEAR(g.endTime(), 6.0, 1e-12);
  // Between samples too (0.255 s is not on the 10 ms grid).
  const Eigen::Quaterniond q = g.rotation(5.2, 5.455);
  EXPECT_NEAR(Eigen::AngleAxisd(q).angle(), 0.255, 1e-9);
  EXPECT_NEAR(Eigen::AngleAxisd(q).axis().z(), 1.0, 1e-9);
  EXPECT_NEAR(Eigen::AngleAxisd(g.rotation(5.455, 5.2)).angle(), 0.255, 1e-9);  // and backwards
  EXPECT_TRUE(g.covers(5.0, 6.0));
  EXPECT_FALSE(g.covers(4.99, 5.5));
  EXPECT_THROW(g.attitude(6.01), InvalidArgument);
  // A rate that changes: the attitude follows each sample's rate over its own interval.
  Eigen::VectorXd t(3);
  t << 0.0, 0.1, 0.3;
  Eigen::MatrixX3d r(3, 3);
  r << 1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0;
  const GyroStream h(t, r, "steps", 1.0);
  const Eigen::Quaterniond expected =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX())) * Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY());
  EXPECT_LT(h.rotation(0.0, 0.3).angularDistance(expected), 1e-12);
}

TEST(GyroStream, RejectsABadStreamNamingIt) {
  Eigen::VectorXd t(4);
  t << 0.0, 0.01, 0.02, 0.03;
  const Eigen::MatrixX3d r = Eigen::MatrixX3d::Zero(4, 3);
  EXPECT_NO_THROW(GyroStream(t, r, "imu.csv"));
  expectRejected(t.head(1), r.topRows(1), "at least 2 samples");
  expectRejected(t, r.topRows(3), "rate rows");
  Eigen::VectorXd back = t;
  back[2] = 0.01;
  expectRejected(back, r, "sample 2: time_s");
  Eigen::VectorXd gap = t;
  gap[3] = 0.5;
  expectRejected(gap, r, "gap");
  Eigen::VectorXd nan_t = t;
  nan_t[1] = std::nan("");
  expectRejected(nan_t, r, "sample 1: time_s is not finite");
  Eigen::MatrixX3d nan_r = r;
  nan_r(2, 1) = std::nan("");
  expectRejected(t, nan_r, "sample 2: the rate is not finite");
  Eigen::MatrixX3d deg = r;
  deg(1, 2) = 90.0;  // deg/s given as rad/s
  expectRejected(t, deg, "rad/s");
  // A scan outside the stream: deskewing and the odometry say so and name the stream.
  const GyroStream g(t, r, "imu.csv");
  PointCloud scan(PointMatrix::Constant(20, 3, 3.0));
  scan.timestamp.assign(20, 0.5);
  try {
    deskewScan(scan, SensorMotion(), g, 0.5);
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("imu.csv"), std::string::npos) << e.what();
  }
  LidarOdometry odo;
  odo.setGyro(g);
  try {
    odo.addScan(scan, 0.5);
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("gyro stream 'imu.csv'"), std::string::npos) << e.what();
  }
  // The stream is set before the first scan, or not at all.
  LidarOdometry started;
  PointCloud early(PointMatrix::Random(200, 3) * 10.0);
  early.timestamp.assign(200, 0.015);
  started.addScan(early, 0.015);
  EXPECT_THROW(started.setGyro(g), InvalidArgument);
  // Without timestamps: the same error as without a gyro.
  PointCloud no_time(PointMatrix::Constant(20, 3, 3.0));
  EXPECT_THROW(deskewScan(no_time, SensorMotion(), g, 0.0), InvalidArgument);
}

TEST(GyroStream, SimulatedGyroMeasuresTheSimulatedMotion) {
  const sim::ForestWorld world = sim::ForestWorld::generate(test::smallMappingStand());
  sim::ScanSequenceConfig sc = test::smallMappingSequence(6.0);
  sc.walk.lidar.beams = 8;
  sc.gyro_noise_density_radps_per_sqrt_hz = 0.0;
  sc.gyro_bias_random_walk_radps_per_sqrt_s = 0.0;
  sc.gyro_initial_bias_radps = 0.0;
  const sim::ScanSequence exact = sim::simulateScanSequence(world, sc);
  const GyroStream g(exact.gyro_time_s, exact.gyro_rate_radps);
  ASSERT_FALSE(exact.scans.empty());
  const double span = exact.sweep_duration_s * (sc.walk.lidar.horizontal_samples - 1) / sc.walk.lidar.horizontal_samples;
  for (std::size_t k = 0; k < exact.scans.size(); ++k) {
    const double t = exact.time_s[k];
    const Eigen::Quaterniond sweep = exact.ground_truth[k].rotation.conjugate() * exact.ground_truth_end[k].rotation;
    EXPECT_LT(g.rotation(t, t + span).angularDistance(sweep), 1e-9) << k;
    if (k + 1 < exact.scans.size()) {
      const Eigen::Quaterniond step = exact.ground_truth[k].rotation.conjugate() * exact.ground_truth[k + 1].rotation;
      EXPECT_LT(g.rotation(t, exact.time_s[k + 1]).angularDistance(step), 1e-9) << k;
    }
  }
  // With the default noise and bias: within a sweep a fraction of a milliradian; the scans
  // and the odometry prior do not change with the gyro (its own random stream).
  sc = test::smallMappingSequence(6.0);
  sc.walk.lidar.beams = 8;
  const sim::ScanSequence noisy = sim::simulateScanSequence(world, sc);
  const GyroStream gn(noisy.gyro_time_s, noisy.gyro_rate_radps);
  for (std::size_t k = 0; k < noisy.scans.size(); ++k) {
    const double t = noisy.time_s[k];
    const double err = gn.rotation(t, t + span).angularDistance(g.rotation(t, t + span));
    EXPECT_GT(err, 1e-7) << k;
    EXPECT_LT(err, 2e-3) << k;
  }
  sc.gyro_rate_hz = 0.0;
  const sim::ScanSequence none = sim::simulateScanSequence(world, sc);
  EXPECT_EQ(none.gyro_time_s.size(), 0);
  ASSERT_EQ(none.scans.size(), noisy.scans.size());
  EXPECT_EQ(none.scans.back().xyz(), noisy.scans.back().xyz());
  EXPECT_LT((none.odometry.back().translation - noisy.odometry.back().translation).norm(), 1e-15);
  sc.gyro_rate_hz = 5.0;
  EXPECT_THROW(sc.validate(), InvalidArgument);
}

TEST(Deskew, WithTheGyroBeatsWithoutOnARotatingSweep) {
  const sim::ForestWorld world = sim::ForestWorld::generate(test::smallMappingStand());
  sim::ScanSequenceConfig sc = test::smallMappingSequence(24.0);
  sc.walk.lidar.beams = 16;
  const sim::ScanSequence seq = sim::simulateScanSequence(world, sc);
  sim::ScanSequenceConfig wc = sc;
  wc.world_frame = true;
  const sim::ScanSequence truth = sim::simulateScanSequence(world, wc);
  const GyroStream gyro(seq.gyro_time_s, seq.gyro_rate_radps, "simulated gyro");
  // The sweep that rotates most (a lane end).
  std::size_t k = 0;
  double most = 0.0;
  for (std::size_t i = 0; i < seq.scans.size(); ++i) {
    const double a = seq.ground_truth[i].rotation.angularDistance(seq.ground_truth_end[i].rotation);
    if (a > most) most = a, k = i;
  }
  ASSERT_GT(most, 0.05);
  const Pose3& start = seq.ground_truth[k];
  const Pose3& end = seq.ground_truth_end[k];
  const double t0 = seq.time_s[k];
  const double t1 = *std::max_element(seq.scans[k].timestamp.begin(), seq.scans[k].timestamp.end());
  // Both with the true translation; without a gyro the rotation is unknown within the sweep
  // (what the odometry's translation-only deskew does), with it the gyro's.
  const SensorMotion translation_only(Pose3(start.translation, end.rotation), t0, end, t1);
  const SensorMotion true_motion(start, t0, end, t1);
  const PointCloud without = deskewScan(seq.scans[k], translation_only, t0);
  const PointCloud with = deskewScan(seq.scans[k], true_motion, gyro, t0);
  ASSERT_EQ(with.size(), truth.scans[k].size());
  double sum_without = 0.0, sum_with = 0.0;
  for (std::size_t i = 0; i < with.size(); ++i) {
    const Eigen::Vector3d w = truth.scans[k].point(i);
    sum_without += (start.transform(without.point(i)) - w).squaredNorm();
    sum_with += (start.transform(with.point(i)) - w).squaredNorm();
  }
  const double rms_without = std::sqrt(sum_without / with.size()), rms_with = std::sqrt(sum_with / with.size());
  EXPECT_LT(rms_with, 0.02) << "without " << rms_without;
  EXPECT_LT(rms_with, 0.2 * rms_without);
}

TEST(LidarOdometry, GyroDeskewBeatsTheSweepEstimateOnAWalk) {
  // A walk round a lane end (the sensor turns fastest there), with and without the gyro.
  const sim::ForestWorld world = sim::ForestWorld::generate(test::smallMappingStand());
  const sim::ScanSequence seq = sim::simulateScanSequence(world, test::smallMappingSequence(30.0));
  const auto stepErrors = [&](bool with_gyro) {
    LidarOdometry odo;
    if (with_gyro) odo.setGyro(GyroStream(seq.gyro_time_s, seq.gyro_rate_radps, "simulated gyro"));
    for (std::size_t k = 0; k < seq.scans.size(); ++k) odo.addScan(seq.scans[k], seq.time_s[k], seq.odometry[k]);
    double sum_t = 0.0, sum_r = 0.0;
    for (std::size_t k = 1; k < seq.scans.size(); ++k) {
      const Pose3 e = (seq.ground_truth[k - 1].inverse() * seq.ground_truth[k]).inverse() *
                      (odo.poses()[k - 1].inverse() * odo.poses()[k]);
      sum_t += e.translation.squaredNorm();
      sum_r += std::pow(rotationAngle(Pose3(), e), 2);
    }
    const double n = static_cast<double>(seq.scans.size() - 1);
    return std::make_pair(std::sqrt(sum_t / n), std::sqrt(sum_r / n));
  };
  const auto [t_without, r_without] = stepErrors(false);
  const auto [t_with, r_with] = stepErrors(true);
  std::printf("step errors rms: with the gyro %.4f m %.5f rad, without %.4f m %.5f rad\n", t_with, r_with, t_without, r_without);
  EXPECT_LT(r_with, 0.7 * r_without) << "step rotation error rms (rad): with " << r_with << ", without " << r_without;
  EXPECT_LT(t_with, t_without) << "step translation error rms (m): with " << t_with << ", without " << t_without;
}
