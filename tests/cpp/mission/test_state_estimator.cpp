#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/localization/voxel_map.hpp"
#include "sylva/mission/scan_localization.hpp"
#include "sylva/mission/state_estimator.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::mission;

namespace {

/// A machine state on a circle of radius `r` driven at `v`, with IMU roll/pitch.
machine::MachineState circleState(double t, double v, double r, double roll, double pitch) {
  machine::MachineState s;
  s.valid = true;
  s.time_s = t;
  const double w = v / r;
  const double yaw = w * t;
  s.base_pose = Pose3::fromRpy(Eigen::Vector3d(r * std::sin(yaw), r - r * std::cos(yaw), 0.5), roll, pitch, yaw);
  s.forward_speed_mps = v;
  s.yaw_rate_radps = w;
  s.imu.roll_rad = roll;
  s.imu.pitch_rad = pitch;
  s.cabin_yaw_rad = 0.3;
  s.arm.boom_rad = 0.7;
  return s;
}

StateEstimatorConfig quietConfig() {
  StateEstimatorConfig c;
  c.use_machine_pose_as_fix = false;
  return c;
}

}  // namespace

TEST(StateEstimator, ConfigValidationNamesTheField) {
  StateEstimatorConfig c;
  c.sensor_in_cabin = {1.0, 2.0};
  try {
    c.validate();
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("sensor_in_cabin"), std::string::npos);
  }
  c = StateEstimatorConfig{};
  c.lost_after_s = 0.1;  // below degraded_after_s
  EXPECT_THROW(c.validate(), InvalidArgument);
  c = StateEstimatorConfig{};
  c.fix_position_sigma_m = -1.0;
  EXPECT_THROW(StateEstimator{c}, InvalidArgument);
  // YAML round trip.
  StateEstimatorConfig d;
  d.gate_chi2 = 9.0;
  const auto back = configFromYaml<StateEstimatorConfig>(configToYaml(d));
  EXPECT_DOUBLE_EQ(back.gate_chi2, 9.0);
}

TEST(StateEstimator, FusesFixesOdometryImuAndJoints) {
  StateEstimator est(quietConfig());
  EXPECT_EQ(est.estimate().localization, LocalizationStatus::Uninitialized);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.05);
  double max_err = 0.0, sum_sq = 0.0;
  int n = 0;
  for (int i = 0; i <= 1000; ++i) {  // 10 s at 100 Hz, fixes at 10 Hz with 5 cm noise
    const double t = 0.01 * i;
    const auto s = circleState(t, 1.0, 10.0, 0.05, -0.08);
    est.addMachineState(s);
    if (i % 10 == 0) {
      LocalizationFix fix;
      fix.stamp_s = t;
      fix.pose = s.base_pose;
      fix.pose.translation += Eigen::Vector3d(noise(rng), noise(rng), 0.0);
      const FixResult r = est.addFix(fix);
      EXPECT_TRUE(r.status == FixStatus::Accepted || r.status == FixStatus::Initialized) << toString(r.status);
    }
    if (t > 2.0) {
      const double err = (est.estimate().base_pose.translation - s.base_pose.translation).head<2>().norm();
      max_err = std::max(max_err, err);
      sum_sq += err * err;
      ++n;
    }
  }
  const auto& e = est.estimate();
  EXPECT_EQ(e.localization, LocalizationStatus::Ok);
  // Below the fixes' own 2D error (RMS 7 cm), never far off.
  EXPECT_LT(std::sqrt(sum_sq / n), 0.05);
  EXPECT_LT(max_err, 0.15);
  const Eigen::Vector3d rpy = e.base_pose.rpy();
  EXPECT_NEAR(rpy.x(), 0.05, 1e-3);   // roll from the IMU
  EXPECT_NEAR(rpy.y(), -0.08, 1e-3);  // pitch from the IMU
  EXPECT_NEAR(rpy.z(), wrapAngle(1.0), 0.02);
  EXPECT_DOUBLE_EQ(e.arm.boom_rad, 0.7);  // joints copied
  EXPECT_DOUBLE_EQ(e.cabin_yaw_rad, 0.3);
  // Cabin and sensor module poses follow from the slew joint and the extrinsics.
  const Pose3 sensor = e.base_pose * Pose3::fromRpy(Eigen::Vector3d::Zero(), 0, 0, 0.3) * est.sensorInCabin();
  EXPECT_LT((sensor.translation - e.sensor_pose.translation).norm(), 1e-9);
  EXPECT_GT(e.fixes_accepted, 90);
  EXPECT_GT(e.positionSigmaM(), 0.0);
  EXPECT_LT(e.positionSigmaM(), 0.05);
}

TEST(StateEstimator, SensorModuleFixGivesTheBasePose) {
  StateEstimator est(quietConfig());
  const auto s = circleState(0.0, 0.0, 10.0, 0.0, 0.0);
  est.addMachineState(s);
  LocalizationFix fix;
  fix.stamp_s = 0.0;
  fix.frame = FixFrame::SensorModule;
  fix.pose = s.base_pose * Pose3::fromRpy(Eigen::Vector3d::Zero(), 0, 0, s.cabin_yaw_rad) * est.sensorInCabin();
  EXPECT_EQ(est.addFix(fix).status, FixStatus::Initialized);
  EXPECT_LT((est.estimate().base_pose.translation - s.base_pose.translation).head<2>().norm(), 1e-9);
  EXPECT_NEAR(est.estimate().base_pose.rpy().z(), s.base_pose.rpy().z(), 1e-9);
}

TEST(StateEstimator, LateFixIsAppliedAtItsStamp) {
  // Odometry has a 5 % speed bias; a fix 0.3 s old must pull the estimate to truth now.
  StateEstimator est(quietConfig());
  est.reset(circleState(0.0, 1.0, 10.0, 0, 0).base_pose, 0.0);
  for (int i = 1; i <= 300; ++i) {
    auto s = circleState(0.01 * i, 1.0, 10.0, 0, 0);
    s.forward_speed_mps *= 1.05;
    est.addMachineState(s);
    if (i >= 30 && i % 10 == 0) {
      LocalizationFix fix;
      fix.stamp_s = 0.01 * (i - 30);
      fix.pose = circleState(fix.stamp_s, 1.0, 10.0, 0, 0).base_pose;
      EXPECT_EQ(est.addFix(fix).status, FixStatus::Accepted);
    }
  }
  const auto truth = circleState(3.0, 1.0, 10.0, 0, 0).base_pose;
  const double err = (est.estimate().base_pose.translation - truth.translation).head<2>().norm();
  EXPECT_LT(err, 0.04);  // dead reckoning alone: 0.15 m
  LocalizationFix stale;
  stale.stamp_s = 0.5;  // older than history_s
  stale.pose = truth;
  EXPECT_EQ(est.addFix(stale).status, FixStatus::RejectedStale);
  LocalizationFix bad;
  bad.stamp_s = 3.0;
  bad.pose.translation.x() = std::nan("");
  EXPECT_EQ(est.addFix(bad).status, FixStatus::RejectedInvalid);
}

TEST(StateEstimator, RejectsJumpsAndDeclaresLostWhenTheyPersist) {
  StateEstimatorConfig c = quietConfig();
  c.max_consecutive_rejections = 3;
  StateEstimator est(c);
  est.reset(circleState(0.0, 1.0, 10.0, 0, 0).base_pose, 0.0);
  int rejected = 0;
  for (int i = 1; i <= 200; ++i) {
    const auto s = circleState(0.01 * i, 1.0, 10.0, 0, 0);
    est.addMachineState(s);
    if (i % 10 != 0) continue;
    LocalizationFix fix;
    fix.stamp_s = s.time_s;
    fix.pose = s.base_pose;
    if (i >= 100 && i < 150) fix.pose.translation.x() += 2.0;  // the localization jumps by 2 m for 0.5 s
    const FixResult r = est.addFix(fix);
    if (i >= 100 && i < 150) {
      EXPECT_EQ(r.status, FixStatus::RejectedJump);
      EXPECT_GT(r.mahalanobis2, c.gate_chi2);
      ++rejected;
      // The estimate does not follow the jump.
      EXPECT_LT((est.estimate().base_pose.translation - s.base_pose.translation).head<2>().norm(), 0.1);
      if (rejected >= 3) {
        EXPECT_EQ(est.estimate().localization, LocalizationStatus::Lost);
      }
    } else {
      EXPECT_EQ(r.status, FixStatus::Accepted) << "at i=" << i;
    }
  }
  EXPECT_EQ(rejected, 5);
  EXPECT_EQ(est.estimate().localization, LocalizationStatus::Ok);  // good fixes recover it
  // relocalize() accepts the next fix even far outside the gate.
  LocalizationFix moved;
  moved.stamp_s = 2.0;
  moved.pose = circleState(2.0, 1.0, 10.0, 0, 0).base_pose;
  moved.pose.translation.y() += 5.0;
  EXPECT_EQ(est.addFix(moved).status, FixStatus::RejectedJump);
  est.relocalize();
  EXPECT_EQ(est.addFix(moved).status, FixStatus::Accepted);
}

TEST(StateEstimator, DropoutDegradesThenLosesAndFusedStateFlagsIt) {
  StateEstimatorConfig c;  // takes the machine pose as fix unless the machine flags it
  StateEstimator est(c);
  machine::MachineState s;
  for (int i = 0; i <= 500; ++i) {
    s = circleState(0.01 * i, 1.0, 10.0, 0, 0);
    if (i > 100) s.faults |= machine::kFaultLocalizationLost;  // the pose source drops out at 1 s
    est.update(s);
    if (i == 100) {
      EXPECT_EQ(est.estimate().localization, LocalizationStatus::Ok);
    }
    if (i == 200) {
      EXPECT_EQ(est.estimate().localization, LocalizationStatus::Degraded);
    }
  }
  EXPECT_EQ(est.estimate().localization, LocalizationStatus::Lost);  // 4 s without a fix
  // Dead reckoning kept the estimate close (perfect odometry here) while the uncertainty grew.
  EXPECT_LT((est.estimate().base_pose.translation - s.base_pose.translation).head<2>().norm(), 0.05);
  EXPECT_GT(est.estimate().positionSigmaM(), 0.1);
  const machine::MachineState f = est.fused(s);
  EXPECT_NE(f.faults & machine::kFaultLocalizationLost, 0u);
  // Fixes come back: the state is Ok and the fused state clears the flag.
  for (int i = 501; i <= 520; ++i) {
    s = circleState(0.01 * i, 1.0, 10.0, 0, 0);
    est.update(s);
  }
  EXPECT_EQ(est.estimate().localization, LocalizationStatus::Ok);
  EXPECT_EQ(est.fused(s).faults & machine::kFaultLocalizationLost, 0u);
}

// A scan that constrains every direction but one (localization Partial) is a fix across
// that direction only: the estimate takes the fix's position across the direction and keeps
// its own along it. A mostly vertical direction (the case the mission met at a machine
// standing still) keeps the estimate localized; a horizontal one does not renew the fix
// age, since the position along it only dead-reckons.
TEST(StateEstimator, PartialFixUpdatesOnlyAcrossItsUnconstrainedDirection) {
  StateEstimator est(quietConfig());
  machine::MachineState s;
  s.valid = true;
  s.cabin_yaw_rad = 0.0;
  const Pose3 start = Pose3::fromRpy({10.0, 5.0, 1.0}, 0.0, 0.0, 0.3);
  // A partial fix cannot start the filter.
  LocalizationFix f;
  f.pose = start;
  f.unconstrained_direction = Eigen::Vector3d::UnitX();
  EXPECT_EQ(est.addFix(f).status, FixStatus::RejectedInvalid);
  est.reset(start, 0.0);
  // The fixes say 0.2 m further along x (unconstrained) and 0.04 m along y, 0.3 m higher.
  f.pose = Pose3::fromRpy({10.2, 5.04, 1.3}, 0.0, 0.0, 0.3);
  auto run = [&](double t0, double t1) {
    for (double t = t0 + 0.01; t <= t1 + 1e-9; t += 0.01) {
      s.time_s = t;
      est.addMachineState(s);
      if (std::fmod(t + 1e-6, 0.5) < 0.005) {
        f.stamp_s = s.time_s;
        EXPECT_EQ(est.addFix(f).status, FixStatus::Accepted) << "t = " << s.time_s;
      }
    }
  };
  run(0.0, 10.0);
  const EstimatedState& e = est.estimate();
  EXPECT_NEAR(e.base_pose.translation.y(), 5.04, 0.005);
  EXPECT_NEAR(e.base_pose.translation.x(), 10.0, 1e-9);
  EXPECT_NEAR(e.base_pose.translation.z(), 1.0, 1e-9);
  EXPECT_GT(e.covariance(0, 0), 10.0 * e.covariance(1, 1));  // x dead-reckoned
  EXPECT_EQ(e.localization, LocalizationStatus::Lost);     // 10 s > lost_after_s without x measured
  // A mostly vertical unconstrained direction leaves x and y to the fix, and the estimate Ok.
  f.unconstrained_direction = Eigen::Vector3d(0.3, 0.0, 0.95).normalized();
  run(10.0, 20.0);
  EXPECT_EQ(est.estimate().localization, LocalizationStatus::Ok);
  EXPECT_GT(est.estimate().base_pose.translation.x(), 10.15);
  EXPECT_NEAR(est.estimate().base_pose.translation.z(), 1.0, 1e-9);
  // Not finite: invalid.
  f.unconstrained_direction = Eigen::Vector3d(std::nan(""), 0.0, 0.0);
  EXPECT_EQ(est.addFix(f).status, FixStatus::RejectedInvalid);
}

TEST(EstimatingMachine, WrapsTheSimulatedMachine) {
  auto sim = std::make_shared<sim::SimulatedMachine>();
  EstimatingMachine m(sim);
  machine::MachineCommand cmd;
  cmd.wheel_speed_mps = 1.0;
  for (int i = 0; i < 200; ++i) {
    m.command(cmd);
    ASSERT_TRUE(m.advance());
  }
  const auto st = m.state();
  EXPECT_EQ(m.estimator().estimate().localization, LocalizationStatus::Ok);
  EXPECT_LT((st.base_pose.translation - sim->truePose().translation).norm(), 0.05);
  EXPECT_EQ(st.faults & machine::kFaultLocalizationLost, 0u);
  EXPECT_GT(st.base_pose.translation.x(), 0.5);  // it drove
  EXPECT_EQ(m.lidarIds().size(), 0u);            // forwarded (no world: no LiDARs)
  EXPECT_THROW(EstimatingMachine(nullptr), InvalidArgument);
}

TEST(EstimatingMachine, StopsSafelyWhenTheLocalizationIsLost) {
  auto sim = std::make_shared<sim::SimulatedMachine>();
  sim::SimFault f;
  f.kind = sim::SimFaultKind::LocalizationJump;  // a confident, wrong pose from 1 s on
  f.start_s = 1.0;
  f.jump = Eigen::Vector3d(3.0, 0.0, 0.0);
  sim->injectFault(f);
  EstimatingMachine m(sim);
  machine::MachineCommand cmd;
  cmd.wheel_speed_mps = 1.0;
  bool stopped = false;
  int cycles = 0;
  for (; cycles < 300 && !stopped; ++cycles) {
    m.command(cmd);
    stopped = !m.advance();
  }
  ASSERT_TRUE(stopped);
  EXPECT_TRUE(m.stoppedForLocalization());
  EXPECT_NEAR(0.01 * cycles, 1.5, 0.15);  // 5 rejected fixes at 10 Hz after the jump
  EXPECT_EQ(m.estimator().estimate().localization, LocalizationStatus::Lost);
  EXPECT_NE(m.state().faults & machine::kFaultLocalizationLost, 0u);
  // The estimate did not follow the jump.
  EXPECT_LT((m.state().base_pose.translation - sim->truePose().translation).head<2>().norm(), 0.2);
  EXPECT_EQ(m.command(cmd), machine::CommandStatus::Rejected);
  for (int i = 0; i < 300; ++i) m.advance();
  EXPECT_LT(std::abs(sim->state().forward_speed_mps), 0.05);  // it stopped
}

namespace {

std::shared_ptr<const sim::ForestWorld> standOfSeed(int seed) {
  sim::ForestConfig c;
  c.size_x_m = c.size_y_m = 40.0;
  c.layout = "uniform";
  c.density_trees_per_m2 = 0.04;
  c.applyClutterLevel("low");
  c.seed = seed;
  return std::make_shared<const sim::ForestWorld>(sim::ForestWorld::generate(c));
}

std::shared_ptr<const sim::ForestWorld> smallStand() {
  static const auto w = standOfSeed(4);
  return w;
}

sim::SimulatedMachineConfig standMachine(double x) {
  sim::SimulatedMachineConfig mc;
  mc.start_x_m = x;
  mc.start_y_m = 20.0;
  mc.terrain_size_m = 50.0;
  mc.trunk_obstacles = false;  // the drive may pass a trunk; this test is about the localization
  return mc;
}

// The prior map: the sensor module's scans taken at true poses every 1.5 m along the drive
// (two scans 6 m apart left the rear-facing sensor's view half covered: ICP 0.15 m off).
std::shared_ptr<const localization::VoxelMap> scannedMap(const std::shared_ptr<const sim::ForestWorld>& stand) {
  std::vector<Eigen::Vector3d> pts;
  for (double x : {12.0, 13.5, 15.0, 16.5, 18.0}) {
    sim::SimulatedMachine m(standMachine(x), machine::HeapKinematicsConfig{}, stand);
    m.run(20);
    machine::LidarScan scan;
    EXPECT_TRUE(m.latestScan("back", -1.0, scan));
    const Pose3 sensor = m.truePose() * scan.sensor_in_base;  // cabin at yaw 0
    for (std::size_t i = 0; i < scan.points.size(); ++i) pts.push_back(sensor.transform(scan.points.point(i)));
  }
  Eigen::Matrix3Xd m(3, static_cast<Eigen::Index>(pts.size()));
  for (std::size_t i = 0; i < pts.size(); ++i) m.col(static_cast<Eigen::Index>(i)) = pts[i];
  return std::make_shared<const localization::VoxelMap>(localization::VoxelMap::build(m));
}

/// The prior map of smallStand() (built once: five simulated scans).
std::shared_ptr<const localization::VoxelMap> priorMap() {
  static const auto map = scannedMap(smallStand());
  return map;
}

}  // namespace

TEST(EstimatingMachine, LocalizesWithScansInAPriorMapInsteadOfItsOwnPose) {
  auto sim = std::make_shared<sim::SimulatedMachine>(standMachine(12.0), machine::HeapKinematicsConfig{}, smallStand());
  // A wrong pose from the machine must not matter: the scans localize it.
  sim::SimFault jump;
  jump.kind = sim::SimFaultKind::LocalizationJump;
  jump.start_s = 0.0;
  jump.jump = Eigen::Vector3d(2.0, 0.0, 0.0);
  sim->injectFault(jump);
  StateEstimatorConfig ec;
  ec.use_machine_pose_as_fix = false;
  ec.degraded_after_s = 1.5;
  EstimatingMachine m(sim, ec);
  // The operator's initial pose, 12 cm off.
  Pose3 initial = sim->truePose();
  initial.translation += Eigen::Vector3d(0.10, -0.07, 0.0);
  m.setScanLocalization(std::make_shared<ScanLocalization>(priorMap()), initial);
  // Held until the first scan is re-localized in the map.
  EXPECT_TRUE(m.awaitingStartFix());
  EXPECT_NE(m.state().faults & machine::kFaultLocalizationLost, 0u);
  machine::MachineCommand cmd;
  cmd.wheel_speed_mps = 1.0;
  int held = 0;
  for (; held < 100 && m.awaitingStartFix(); ++held) {
    m.command(cmd);
    m.advance();
  }
  ASSERT_FALSE(m.awaitingStartFix()) << m.scanLocalization()->start().message;
  EXPECT_LT(held, 20);  // the first scan of the rear Ouster (10 Hz)
  EXPECT_LT(sim->truePose().translation.x(), 12.05);  // it did not move meanwhile
  for (int i = 0; i < 500; ++i) {
    m.command(cmd);
    ASSERT_TRUE(m.advance()) << "cycle " << i;
  }
  const ScanLocalizationStats& st = m.scanLocalization()->stats();
  EXPECT_GE(st.scans, 8);
  EXPECT_EQ(st.fixes_accepted, st.scans + 1);  // and the start's re-localized fix
  EXPECT_EQ(m.estimator().estimate().localization, LocalizationStatus::Ok);
  const Eigen::Vector3d err = m.state().base_pose.translation - sim->truePose().translation;
  // Driving at 1 m/s: the fix is up to 0.5 s old and its sweep 0.1 s long (4 cm measured).
  EXPECT_LT(err.head<2>().norm(), 0.06) << err.transpose();
  EXPECT_GT(sim->truePose().translation.x(), 15.0);  // it drove 3+ m
}

TEST(ScanLocalization, RejectsAnEmptyMapAndBadConfig) {
  EXPECT_THROW(ScanLocalization(nullptr), InvalidArgument);
  EXPECT_THROW(ScanLocalization(std::make_shared<const localization::VoxelMap>()), InvalidArgument);
  ScanLocalizationConfig c;
  c.sensor.clear();
  EXPECT_THROW(ScanLocalization(priorMap(), c), InvalidArgument);
  c = ScanLocalizationConfig{};
  c.period_s = -1.0;
  EXPECT_THROW(ScanLocalization(priorMap(), c), InvalidArgument);
}

TEST(ScanLocalization, ReLocalizesFromAFarOffOperatorPoseBeforeTheMachineMoves) {
  auto sim = std::make_shared<sim::SimulatedMachine>(standMachine(15.0), machine::HeapKinematicsConfig{}, smallStand());
  StateEstimatorConfig ec;
  ec.use_machine_pose_as_fix = false;
  EstimatingMachine m(sim, ec);
  // The operator's pose 2.5 m and 25 deg off: far outside the estimator's gate and ICP's basin.
  const Pose2 truth = sim->truePose().toPose2();
  const Pose3 guess = Pose3::fromRpy(sim->truePose().translation + Eigen::Vector3d(2.0, -1.5, 0.0), 0.0, 0.0,
                                     truth.yaw_rad + 0.436);
  m.setScanLocalization(std::make_shared<ScanLocalization>(priorMap()), guess);
  machine::MachineCommand still;
  for (int i = 0; i < 100 && m.awaitingStartFix(); ++i) {
    m.command(still);
    m.advance();
  }
  const StartLocalization& start = m.scanLocalization()->start();
  ASSERT_TRUE(start.localized) << start.message;
  EXPECT_NEAR(start.offset_m, 2.5, 0.15);
  EXPECT_NEAR(start.offset_yaw_rad, 0.436, 0.05);
  const Eigen::Vector3d err = m.state().base_pose.translation - sim->truePose().translation;
  EXPECT_LT(err.head<2>().norm(), 0.1) << start.message;
  EXPECT_EQ(m.state().faults & machine::kFaultLocalizationLost, 0u);
}

TEST(ScanLocalization, AMapOfAnotherStandNeverGivesAFixAndTheMachineStaysHeld) {
  // The prior map was scanned in another stand (the wrong map loaded): no candidate fits.
  auto sim = std::make_shared<sim::SimulatedMachine>(standMachine(15.0), machine::HeapKinematicsConfig{}, smallStand());
  StateEstimatorConfig ec;
  ec.use_machine_pose_as_fix = false;
  EstimatingMachine m(sim, ec);
  ScanLocalizationConfig c;
  c.start_attempts = 2;
  m.setScanLocalization(std::make_shared<ScanLocalization>(scannedMap(standOfSeed(9)), c), sim->truePose());
  machine::MachineCommand drive;
  drive.wheel_speed_mps = 1.0;
  for (int i = 0; i < 300; ++i) {
    m.command(drive);
    m.advance();
  }
  const StartLocalization& start = m.scanLocalization()->start();
  EXPECT_FALSE(start.localized);
  EXPECT_TRUE(start.failed);
  EXPECT_EQ(start.attempts, 2);
  EXPECT_NE(start.message.find("failed"), std::string::npos) << start.message;
  EXPECT_TRUE(m.awaitingStartFix());
  EXPECT_NE(m.state().faults & machine::kFaultLocalizationLost, 0u);
  EXPECT_LT(std::abs(sim->truePose().translation.x() - 15.0), 0.05);  // the drive commands were refused
}
