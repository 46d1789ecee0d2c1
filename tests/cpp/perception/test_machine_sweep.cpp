// Machine-side sweep: self-filter shapes from the machine model, per-point yaw stitching from
// recorded machine states, and the whole manoeuvre on the simulated machine.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <iterator>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/perception/machine_sweep.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::perception;

namespace {

constexpr double kPi = 3.14159265358979323846;

machine::MachineState neutralState(const machine::HeapKinematics& kin) {
  machine::MachineState s;
  s.valid = true;
  for (int i = 0; i < machine::kLegCount; ++i)
    s.legs[static_cast<std::size_t>(i)].flexion_rad = kin.neutralFlexion(static_cast<machine::Leg>(i));
  s.arm.boom_rad = 0.6;
  s.arm.dipper_rad = -2.0;
  return s;
}

bool anyContains(const std::vector<BodyShape>& shapes, const Eigen::Vector3d& p, const std::string& name) {
  for (const auto& s : shapes)
    if (s.name == name && s.contains(p, 0.0)) return true;
  return false;
}

}  // namespace

TEST(MachineBodyShapes, FollowTheJointState) {
  machine::HeapKinematics kin;
  machine::MachineState st = neutralState(kin);
  st.cabin_yaw_rad = 0.8;
  st.arm.telescope_m = 0.5;
  auto shapes = machineBodyShapes(kin, st);
  ASSERT_EQ(shapes.size(), 2u + 8u + 3u);
  // The gripper position of the kinematic model lies in the gripper shape, at the cabin yaw.
  const Eigen::Vector3d g = kin.gripperInBase(st.cabin_yaw_rad, machine::armJoints(st)).translation;
  EXPECT_TRUE(anyContains(shapes, g, "gripper"));
  // Every wheel centre is inside its wheel shape, every hip inside its leg.
  for (int i = 0; i < machine::kLegCount; ++i) {
    const auto leg = static_cast<machine::Leg>(i);
    const char* n[] = {"lf", "rf", "lr", "rr"};
    EXPECT_TRUE(anyContains(shapes, kin.wheelCenter(leg, st.legs[static_cast<std::size_t>(i)].flexion_rad), std::string("wheel_") + n[i]));
    EXPECT_TRUE(anyContains(shapes, kin.hip(leg), std::string("leg_") + n[i]));
  }
  // The cabin box turns with the cabin: its rear (cabin frame x = -1.5) moves with the yaw.
  const Eigen::Vector3d rear_cabin(-1.5, 0.0, 2.5);
  const Eigen::Vector3d rear_base = Eigen::AngleAxisd(0.8, Eigen::Vector3d::UnitZ()) * rear_cabin;
  EXPECT_TRUE(anyContains(shapes, rear_base, "cabin"));
  EXPECT_FALSE(anyContains(shapes, rear_cabin + Eigen::Vector3d(0, 0, 0), "cabin") &&
               !anyContains(shapes, rear_base, "cabin"));
  // A point 5 m in front of the machine at 1.3 m is no part of it.
  for (const auto& s : shapes) EXPECT_FALSE(s.contains(Eigen::Vector3d(6.0, 3.0, 1.3), 0.1)) << s.name;
  MachineBodyConfig bad;
  bad.cabin_half_extents_m = {1.0, 1.0};
  EXPECT_THROW(machineBodyShapes(kin, st, bad), InvalidArgument);
}

TEST(SweepCollector, StitchesPerPointYawFromMachineStates) {
  machine::HeapKinematics kin;
  MachineSweepConfig cfg;
  cfg.assembler.voxel_size_m = 0.0;
  cfg.sensors = {"cabin_right"};
  // A pole (radius 0.2 m) at (5, 0.5) in the gravity-aligned local frame; the chassis is
  // rolled and pitched a little; the cabin turns at 0.3 rad/s during the revolutions.
  const double roll = 0.04, pitch = -0.03, rate = 0.3;
  const Pose3 ext = Pose3::fromRpy(Eigen::Vector3d(0.45, -0.55, 3.35), kPi / 2, 0.0, 0.0);
  auto yaw = [&](double t) { return -0.5 + rate * t; };
  const Eigen::Matrix3d local_R_base =
      (Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX())).toRotationMatrix();
  auto makeCollector = [&](bool stamped) {
    auto c = std::make_unique<SweepCollector>(kin, cfg);
    for (int k = 0; k <= 300; ++k) {
      machine::MachineState s = neutralState(kin);
      s.time_s = 0.01 * k;
      s.cabin_yaw_rad = yaw(s.time_s);
      s.imu.roll_rad = roll;
      s.imu.pitch_rad = pitch;
      c->addState(s);
    }
    for (int scan = 0; scan < 20; ++scan) {
      const double t0 = 0.5 + 0.1 * scan;
      machine::LidarScan ls;
      ls.sensor_id = "cabin_right";
      ls.stamp_s = t0;
      ls.sensor_in_base = ext;
      std::vector<Eigen::Vector3d> pts;
      std::vector<double> ts;
      int i = 0;
      for (double z = 0.6; z < 3.0; z += 0.05)
        for (double a = 2.0; a < 4.3; a += 0.15, ++i) {
          const double t = t0 + 0.1 * (i % 97) / 97.0;
          const Eigen::Vector3d local(5.0 + 0.2 * std::cos(a), 0.5 + 0.2 * std::sin(a), z);
          const Eigen::Vector3d base = local_R_base.transpose() * local;
          const Eigen::Isometry3d base_T_sensor =
              Pose3(Eigen::Vector3d::Zero(), Eigen::Quaterniond(Eigen::AngleAxisd(yaw(t), Eigen::Vector3d::UnitZ()))).isometry() *
              ext.isometry();
          pts.push_back(base_T_sensor.inverse() * base);
          ts.push_back(t);
        }
      PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
      for (std::size_t j = 0; j < pts.size(); ++j) m.row(static_cast<Eigen::Index>(j)) = pts[j].transpose();
      ls.points = PointCloud(std::move(m));
      if (stamped) ls.points.timestamp = ts;
      EXPECT_TRUE(c->addScan(ls));
    }
    machine::LidarScan other;
    other.sensor_id = "back";
    other.points = PointCloud(PointMatrix::Ones(5, 3));
    EXPECT_FALSE(c->addScan(other));  // not a configured sensor
    return c;
  };
  auto maxAxisError = [](const PointCloud& map) {
    double worst = 0.0;
    for (std::size_t i = 0; i < map.size(); ++i) {
      const Eigen::Vector3d p = map.point(i) + map.origin();
      worst = std::max(worst, std::abs(std::hypot(p.x() - 5.0, p.y() - 0.5) - 0.2));
    }
    return worst;
  };
  auto stamped = makeCollector(true);
  EXPECT_EQ(stamped->scans().size(), 20u);
  std::size_t removed = 0;
  PointCloud map = stamped->localMap(nullptr, &removed);
  ASSERT_GT(map.size(), 500u);
  EXPECT_EQ(removed, 0u);  // nothing of the scene is on the machine
  EXPECT_LT(maxAxisError(map), 1e-3);
  // Without timestamps one yaw per revolution: the points smear by up to rate * 0.1 s * range.
  auto unstamped = makeCollector(false);
  EXPECT_GT(maxAxisError(unstamped->localMap()), 0.05);
}

TEST(ScanAndDetect, SimulatedMachineFindsTheTargetStem) {
  // A small alley stand; the machine stands in the alley, the target tree beside it.
  sim::ForestConfig fc;
  fc.size_x_m = 16.0;
  fc.size_y_m = 16.0;
  fc.density_trees_per_m2 = 0.08;
  fc.layout = "alley";
  fc.alley_width_m = 4.0;
  fc.applyClutterLevel("medium");
  // Default terrain: a 4 deg slope along the alley, so the chassis stands pitched.
  fc.seed = 7;
  auto world = std::make_shared<const sim::ForestWorld>(sim::ForestWorld::generate(fc));
  // The tree closest to the alley centre line (y = 8) with x in [5, 11].
  const sim::TreeTruth* target = nullptr;
  for (const auto& t : world->trees()) {
    if (t.position.x() < 5.0 || t.position.x() > 11.0) continue;
    if (!target || std::abs(t.position.y() - 8.0) < std::abs(target->position.y() - 8.0)) target = &t;
  }
  ASSERT_NE(target, nullptr);
  sim::SimulatedMachineConfig mc;
  mc.start_x_m = target->position.x() - 3.5;  // the tree about 4-5 m away, in arm reach
  mc.start_y_m = 8.0;
  mc.start_yaw_rad = 0.0;
  mc.terrain_size_m = 30.0;
  sim::SimulatedMachine machine(mc, machine::HeapKinematicsConfig{}, world);
  const Eigen::Vector2d expected = target->position + Eigen::Vector2d(0.15, -0.1);  // map error
  // A faster, narrower sweep than the default (+-30 deg at 0.15 rad/s) keeps the test short.
  MachineSweepConfig cfg;
  cfg.sweep_half_angle_rad = 0.26;
  cfg.sweep_rate_radps = 0.45;
  SweepDetectionResult r = scanAndDetect(machine, machine.kinematics(), expected, cfg);
  ASSERT_EQ(r.sweep_status, SweepStatus::Ok) << r.message;
  EXPECT_GT(r.assembly.scans, 25u);  // two LiDARs at 10 Hz during the ~1.2 s sweep
  EXPECT_GT(r.self_filtered_points, 100u);  // the arm and the front wheels are in the beams
  ASSERT_EQ(r.detection.status, DetectionStatus::Ok);
  const TreeDetection* t = r.targetInMap();
  ASSERT_NE(t, nullptr);
  // Seen from one side, an elliptic stem (semi-axes a, b) looks like a circle of a radius
  // between b^2/a and a^2/b with a centre shifted by up to a - b^2/a: a few centimetres.
  EXPECT_LT((t->position.head<2>() - target->position).norm(), 0.08);
  ASSERT_TRUE(std::isfinite(t->dbh_m));
  const double a = 0.5 * target->dbh_m * (1.0 + target->ellipticity), b = 0.5 * target->dbh_m * (1.0 - target->ellipticity);
  EXPECT_GT(t->dbh_m, 2.0 * b * b / a - 0.02);
  EXPECT_LT(t->dbh_m, 2.0 * a * a / b + 0.02);
  // No detection on the machine's own body (within 2.5 m of the base origin).
  const Eigen::Vector2d base = machine.truePose().translation.head<2>();
  for (const auto& d : r.trees_in_map) EXPECT_GT((d.position.head<2>() - base).norm(), 2.5);
}

namespace {

// A machine whose cabin is a velocity servo with a steady velocity error: on a rolled chassis
// the gravity torque of cabin and arm about the tilted slew axis is balanced by the servo's
// velocity error (rate = command - drift), so a P slew stalls short of its target and the
// sweep turns slower than commanded. Optionally a hard stop (a joint limit) at `min_yaw_rad`.
// The cabin LiDAR sees a pole (radius 0.15 m) 4.5 m ahead of the base and flat ground.
class DriftingCabinMachine : public machine::Machine {
 public:
  DriftingCabinMachine(const machine::HeapKinematics& kin, double drift_radps, double initial_yaw_rad,
                       double min_yaw_rad = -10.0)
      : drift_(drift_radps), yaw0_(initial_yaw_rad), min_yaw_(min_yaw_rad) {
    state_ = neutralState(kin);
    state_.mode = machine::MachineMode::Autonomous;
    state_.cabin_yaw_rad = initial_yaw_rad;
  }
  machine::MachineState state() const override { return state_; }
  machine::CommandStatus command(const machine::MachineCommand& c) noexcept override {
    cmd_ = c.cabin_yaw_rate_radps;
    arm_cmd_ = c.arm_velocity;
    return machine::CommandStatus::Accepted;
  }
  bool advance() noexcept override {
    const double dt = controlPeriodS();
    // The servo error opposes the motion; a command below it leaves the cabin standing.
    double rate = cmd_ > 0 ? std::max(0.0, cmd_ - drift_) : std::min(0.0, cmd_ + drift_);
    double yaw = state_.cabin_yaw_rad + rate * dt;
    if (yaw < min_yaw_) {
      yaw = min_yaw_;
      rate = 0.0;
    }
    state_.cabin_yaw_rate_radps = rate;
    state_.cabin_yaw_rad = yaw;
    if (arm_moves_) {
      state_.arm.boom_rad += arm_cmd_[0] * dt;
      state_.arm.dipper_rad += arm_cmd_[1] * dt;
      state_.arm.telescope_m += arm_cmd_[2] * dt;
    }
    if (cmd_ != 0.0 && (arm_cmd_[0] != 0.0 || arm_cmd_[1] != 0.0)) turned_while_tucking_ = true;
    state_.time_s += dt;
    yaw_log_.emplace_back(state_.time_s, state_.cabin_yaw_rad);
    return true;
  }
  double controlPeriodS() const override { return 0.01; }
  std::vector<std::string> lidarIds() const override { return {"cabin_left"}; }
  bool latestScan(const std::string& id, double after_s, machine::LidarScan& scan) override {
    if (id != "cabin_left") return false;
    const double t0 = std::floor(state_.time_s * 10.0) / 10.0 - 0.1;  // newest complete revolution
    if (t0 <= after_s + 1e-9 || t0 < 0.0) return false;
    scan.sensor_id = id;
    scan.stamp_s = t0;
    scan.sensor_in_base = Pose3::fromRpy(Eigen::Vector3d(0.45, 0.55, 1.5), 0.0, 0.0, 0.0);
    const Eigen::Isometry3d ext = scan.sensor_in_base.isometry();
    std::vector<Eigen::Vector3d> pts;
    std::vector<double> ts;
    int i = 0;
    auto add = [&](const Eigen::Vector3d& base) {
      const double t = t0 + 0.1 * (i++ % 89) / 89.0;
      const Eigen::Isometry3d base_T_sensor =
          Pose3(Eigen::Vector3d::Zero(), Eigen::Quaterniond(Eigen::AngleAxisd(yawAt(t), Eigen::Vector3d::UnitZ()))).isometry() *
          ext;
      pts.push_back(base_T_sensor.inverse() * base);
      ts.push_back(t);
    };
    // The side of the pole facing the machine, and the ground around it.
    for (double z = 0.1; z < 4.0; z += 0.03)
      for (double a = kPi / 2; a < 1.5 * kPi; a += 0.08) add(Eigen::Vector3d(4.5 + 0.15 * std::cos(a), 0.15 * std::sin(a), z));
    for (double x = 2.0; x < 7.0; x += 0.1)
      for (double y = -2.5; y < 2.5; y += 0.1) add(Eigen::Vector3d(x, y, 0.0));
    PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
    for (std::size_t j = 0; j < pts.size(); ++j) m.row(static_cast<Eigen::Index>(j)) = pts[j].transpose();
    scan.points = PointCloud(std::move(m));
    scan.points.timestamp = ts;
    return true;
  }
  void operatorStop(bool) noexcept override {}
  double maxYaw() const {
    double m = -1e9;
    for (const auto& e : yaw_log_) m = std::max(m, e.second);
    return m;
  }

 private:
  double yawAt(double t) const {
    const auto it = std::upper_bound(yaw_log_.begin(), yaw_log_.end(), std::make_pair(t, 1e300));
    return it == yaw_log_.begin() ? yaw0_ : std::prev(it)->second;
  }

 public:
  bool arm_moves_ = true;
  bool turned_while_tucking_ = false;
  std::array<double, 3> arm_cmd_{0.0, 0.0, 0.0};

 private:
  double drift_;
  double yaw0_;
  double min_yaw_;
  double cmd_ = 0.0;
  machine::MachineState state_;
  std::vector<std::pair<double, double>> yaw_log_;
};

MachineSweepConfig fastSweep() {
  MachineSweepConfig cfg;
  cfg.sensors = {"cabin_left"};
  cfg.sweep_half_angle_rad = 0.2;
  cfg.sweep_rate_radps = 0.3;
  cfg.max_phase_s = 5.0;
  cfg.tuck_arm = false;  // the cabin tests below; TuckArmBeforeTheSweep tests the tuck
  return cfg;
}

}  // namespace

TEST(ScanAndDetect, CabinLaggingItsRateCommandStillSweeps) {
  // The cabin turns 0.1 rad/s slower than commanded (the failure seen on a rolled chassis:
  // the P slew stalled 0.05 rad short of the start and timed out; the sweep would crawl at a
  // third of its rate). The PI yaw loop reaches the start and sweeps at the nominal rate.
  machine::HeapKinematics kin;
  const Eigen::Vector2d tree(4.5, 0.0);  // map = base frame here (base at the origin, yaw 0)
  DriftingCabinMachine m(kin, 0.1, 0.6);
  const MachineSweepConfig cfg = fastSweep();
  SweepDetectionResult r = scanAndDetect(m, kin, tree, cfg);
  ASSERT_EQ(r.sweep_status, SweepStatus::Ok) << r.message;
  EXPECT_LE(std::abs(r.slew_error_rad), cfg.slew_tolerance_rad);
  EXPECT_GE(m.maxYaw(), cfg.sweep_half_angle_rad - 1e-9);  // the whole sweep, to +0.2 rad
  // 0.4 rad at 0.3 rad/s: 1.33 s, plus the time the integral needs to catch up.
  EXPECT_LT(r.sweep_duration_s, 2.0);
  EXPECT_GT(r.assembly.scans, 8u);
  ASSERT_NE(r.targetInMap(), nullptr) << detectionStatusName(r.detection.status);
  EXPECT_LT((r.targetInMap()->position.head<2>() - tree).norm(), 0.05);
  // The P loop alone (no integral) stalls 0.05 rad short (2 /s x 0.05 rad = the 0.1 rad/s
  // lag): outside slew_tolerance_rad, inside slew_accept_rad, so the stall is accepted.
  MachineSweepConfig p_only = cfg;
  p_only.yaw_integral_gain_per_s2 = 0.0;
  DriftingCabinMachine m2(kin, 0.1, 0.6);
  SweepDetectionResult r2 = scanAndDetect(m2, kin, tree, p_only);
  ASSERT_EQ(r2.sweep_status, SweepStatus::Ok) << r2.message;
  EXPECT_GT(r2.slew_error_rad, 0.04);
  EXPECT_LT(r2.slew_error_rad, 0.07);
  // Neither integral action nor the stall acceptance: the slew times out (the old behaviour).
  p_only.slew_accept_rad = p_only.slew_tolerance_rad;
  DriftingCabinMachine m3(kin, 0.1, 0.6);
  SweepDetectionResult r3 = scanAndDetect(m3, kin, tree, p_only);
  EXPECT_EQ(r3.sweep_status, SweepStatus::Timeout);
  EXPECT_EQ(r3.assembly.scans, 0u);
  EXPECT_NE(r3.message.find("yaw error"), std::string::npos) << r3.message;
}

TEST(ScanAndDetect, SlewStalledAtAStopNearTheStartIsAccepted) {
  // A hard stop 0.05 rad before the sweep start (-0.2 rad): the cabin stalls there, within
  // slew_accept_rad; the sweep starts from the stop and still covers the tree.
  machine::HeapKinematics kin;
  DriftingCabinMachine m(kin, 0.0, 0.6, -0.15);
  SweepDetectionResult r = scanAndDetect(m, kin, Eigen::Vector2d(4.5, 0.0), fastSweep());
  ASSERT_EQ(r.sweep_status, SweepStatus::Ok) << r.message;
  EXPECT_NEAR(r.slew_error_rad, 0.05, 0.005);
  ASSERT_NE(r.targetInMap(), nullptr);
  // A stop 0.15 rad before the start (beyond slew_accept_rad): timeout, the yaw error named.
  DriftingCabinMachine far(kin, 0.0, 0.6, -0.05);
  MachineSweepConfig cfg = fastSweep();
  cfg.max_phase_s = 3.0;
  SweepDetectionResult r2 = scanAndDetect(far, kin, Eigen::Vector2d(4.5, 0.0), cfg);
  EXPECT_EQ(r2.sweep_status, SweepStatus::Timeout);
  EXPECT_NE(r2.message.find("yaw error"), std::string::npos) << r2.message;
  EXPECT_NEAR(r2.slew_error_rad, 0.15, 0.005);
}

TEST(MachineSweepConfig, RejectsBadSlewSettings) {
  MachineSweepConfig cfg;
  cfg.slew_accept_rad = 0.001;  // below slew_tolerance_rad
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg = MachineSweepConfig{};
  cfg.slew_stall_rate_radps = 0.0;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg = MachineSweepConfig{};
  cfg.yaw_integral_gain_per_s2 = -1.0;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg = MachineSweepConfig{};
  cfg.max_cabin_rate_radps = 0.1;  // below the sweep and slew rates
  EXPECT_THROW(cfg.validate(), InvalidArgument);
}

TEST(ScanAndDetect, TuckArmBeforeTheSweep) {
  // From the transport pose (boom 0.6, dipper -2.0 rad) the arm is tucked into the kinematics'
  // retracted arm (the machine file's retract_*: boom 1.15, dipper -2.55 rad) before the cabin
  // turns; the dipper tip comes from ~3.9 m to ~2.4 m of the slew axis.
  machine::HeapKinematics kin;
  DriftingCabinMachine m(kin, 0.0, 0.6);
  MachineSweepConfig cfg = fastSweep();
  cfg.tuck_arm = true;
  SweepDetectionResult r = scanAndDetect(m, kin, Eigen::Vector2d(4.5, 0.0), cfg);
  ASSERT_EQ(r.sweep_status, SweepStatus::Ok) << r.message;
  const auto s = m.state();
  EXPECT_NEAR(s.arm.boom_rad, kin.retractPose().boom_rad, cfg.tuck_tolerance_rad);
  EXPECT_NEAR(s.arm.dipper_rad, kin.retractPose().dipper_rad, cfg.tuck_tolerance_rad);
  EXPECT_FALSE(m.turned_while_tucking_);  // the cabin waits for the arm
  const auto& k = kin.config();
  const double q1 = s.arm.boom_rad, q12 = s.arm.boom_rad + s.arm.dipper_rad;
  const double tip_x = k.boom_pivot_x_m + k.boom_length_m * std::cos(q1) + k.dipper_length_m * std::cos(q12);
  EXPECT_LT(tip_x, 2.6);
  ASSERT_NE(r.targetInMap(), nullptr);
  // An arm that does not follow: timeout naming the arm, no cabin motion.
  DriftingCabinMachine stuck(kin, 0.0, 0.6);
  stuck.arm_moves_ = false;
  cfg.max_phase_s = 1.0;
  SweepDetectionResult r2 = scanAndDetect(stuck, kin, Eigen::Vector2d(4.5, 0.0), cfg);
  EXPECT_EQ(r2.sweep_status, SweepStatus::Timeout);
  EXPECT_NE(r2.message.find("tuck"), std::string::npos) << r2.message;
  EXPECT_DOUBLE_EQ(stuck.state().cabin_yaw_rad, 0.6);
}

TEST(ScanAndDetect, TheTuckPoseIsTheMachinesRetractedArmUnlessOneIsGiven) {
  // Another machine file's retracted arm is the tuck pose of its sweep: no second copy of it.
  machine::HeapKinematicsConfig other;
  other.retract_boom_rad = 1.05;
  other.retract_dipper_rad = -2.45;
  const machine::HeapKinematics kin(other);
  MachineSweepConfig cfg = fastSweep();
  cfg.tuck_arm = true;
  DriftingCabinMachine m(kin, 0.0, 0.6);
  ASSERT_EQ(scanAndDetect(m, kin, Eigen::Vector2d(4.5, 0.0), cfg).sweep_status, SweepStatus::Ok);
  EXPECT_NEAR(m.state().arm.boom_rad, 1.05, cfg.tuck_tolerance_rad);
  EXPECT_NEAR(m.state().arm.dipper_rad, -2.45, cfg.tuck_tolerance_rad);
  // A pose of its own, both angles given.
  cfg.tuck_boom_rad = 1.0;
  cfg.tuck_dipper_rad = -2.6;
  DriftingCabinMachine own(kin, 0.0, 0.6);
  ASSERT_EQ(scanAndDetect(own, kin, Eigen::Vector2d(4.5, 0.0), cfg).sweep_status, SweepStatus::Ok);
  EXPECT_NEAR(own.state().arm.boom_rad, 1.0, cfg.tuck_tolerance_rad);
  EXPECT_NEAR(own.state().arm.dipper_rad, -2.6, cfg.tuck_tolerance_rad);
  // One angle without the other is refused, naming both.
  cfg.tuck_dipper_rad = std::numeric_limits<double>::quiet_NaN();
  try {
    cfg.validate();
    FAIL() << "a tuck pose without its dipper angle accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("tuck_boom_rad and tuck_dipper_rad"), std::string::npos) << e.what();
  }
}
