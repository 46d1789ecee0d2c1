#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "sylva/control/ackermann_steering.hpp"
#include "sylva/control/path_follower.hpp"
#include "sylva/core/error.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::sim;
using namespace sylva::machine;

namespace {
double totalLoad(const MachineState& s) {
  double f = 0.0;
  for (const auto& l : s.legs) f += l.contact_force_n;
  return f;
}
}  // namespace

TEST(SimulatedMachine, StandsOnItsFourWheels) {
  SimulatedMachine sim;
  const MachineState s = sim.state();
  ASSERT_TRUE(s.valid);
  EXPECT_EQ(s.mode, MachineMode::Autonomous);
  EXPECT_NEAR(sim.controlPeriodS(), 0.01, 1e-12);
  EXPECT_NEAR(s.base_pose.translation.z(), 0.0, 0.1);  // base origin on the ground
  EXPECT_LT(std::abs(s.imu.roll_rad), 0.02);
  EXPECT_LT(std::abs(s.imu.pitch_rad), 0.03);
  const double weight = sim.kinematics().config().totalMassKg() * 9.81;
  EXPECT_NEAR(totalLoad(s), weight, 0.1 * weight);
  for (const auto& leg : s.legs) EXPECT_GT(leg.contact_force_n, 0.1 * weight / 4);
  EXPECT_NEAR(s.imu.linear_acceleration_mps2[2], 9.81, 0.3);
  EXPECT_TRUE(sim.lidarIds().empty());  // no world, no LiDARs
  EXPECT_NE(sim.mjcf().find("hfield"), std::string::npos);
}

TEST(SimulatedMachine, DrivesStraightAndTurns) {
  SimulatedMachine sim;
  MachineCommand c;
  c.wheel_speed_mps = 1.0;
  EXPECT_EQ(sim.command(c), CommandStatus::Accepted);
  ASSERT_TRUE(sim.run(600));  // 6 s of machine time
  MachineState s = sim.state();
  EXPECT_NEAR(s.time_s, 6.0, 1e-6);
  EXPECT_NEAR(s.forward_speed_mps, 1.0, 0.1);
  EXPECT_GT(s.base_pose.translation.x(), 3.5);  // ramps at 0.5 m/s^2, then ~1 m/s
  EXPECT_LT(std::abs(s.base_pose.translation.y()), 0.15);
  // Backwards.
  c.wheel_speed_mps = -0.8;
  sim.command(c);
  ASSERT_TRUE(sim.run(600));
  EXPECT_NEAR(sim.state().forward_speed_mps, -0.8, 0.1);
  // A left turn on a 10 m radius: yaw rate v / R.
  control::AckermannSteering ack(sim.kinematics());
  const auto steer = ack.solve(0.1);
  c.steering_rad = steer.steering_rad;
  c.wheel_speed_mps = 1.0;
  sim.command(c);
  ASSERT_TRUE(sim.run(800));
  s = sim.state();
  EXPECT_NEAR(s.legs[0].steering_rad, steer.steering_rad[0], 0.02);
  EXPECT_NEAR(s.yaw_rate_radps, 0.1, 0.025);
}

TEST(SimulatedMachine, CommandsLimitsAndOperatorStop) {
  SimulatedMachine sim;
  MachineCommand c;
  c.steering_rad[0] = 2.0;  // beyond the steering limit
  EXPECT_EQ(sim.command(c), CommandStatus::Clamped);
  sim.advance();
  c = MachineCommand{};
  c.wheel_speed_mps = 1.0;
  sim.operatorStop(true);
  EXPECT_EQ(sim.command(c), CommandStatus::Rejected);
  sim.run(200);
  MachineState s = sim.state();
  EXPECT_EQ(s.mode, MachineMode::SafeStop);
  EXPECT_TRUE(s.faults & kFaultOperatorStop);
  EXPECT_LT(std::abs(s.forward_speed_mps), 0.02);
  sim.operatorStop(false);
  EXPECT_EQ(sim.command(c), CommandStatus::Accepted);
  EXPECT_EQ(sim.state().faults & kFaultOperatorStop, 0u);
  SimulatedMachineConfig bad;
  bad.friction = "icy";
  EXPECT_THROW(SimulatedMachine{bad}, InvalidArgument);
}

TEST(SimulatedMachine, ANonFiniteCommandIsRejectedAndChangesNothing) {
  // As hardware::HeapCanMachine answers it: the simulator stands in for the machine.
  SimulatedMachine sim;
  MachineCommand drive;
  drive.wheel_speed_mps = 0.5;
  ASSERT_EQ(sim.command(drive), CommandStatus::Accepted);
  ASSERT_TRUE(sim.run(100));
  ASSERT_GT(sim.state().forward_speed_mps, 0.3);
  for (int field = 0; field < 6; ++field) {
    MachineCommand c;
    const double bad = field % 2 ? std::numeric_limits<double>::infinity() : std::nan("");
    if (field == 0) c.wheel_speed_mps = bad;
    if (field == 1) c.steering_rad[2] = bad;
    if (field == 2) c.flexion_force_n[1] = bad;
    if (field == 3) c.cabin_yaw_rate_radps = bad;
    if (field == 4) c.arm_velocity[0] = bad;
    if (field == 5) c.gripper_rate_radps[2] = bad;
    c.mode_request = MachineMode::Manual;  // not taken either
    EXPECT_EQ(sim.command(c), CommandStatus::Rejected) << "field " << field;
  }
  ASSERT_TRUE(sim.run(50));  // still under the last accepted command: driving, autonomous
  EXPECT_EQ(sim.state().mode, MachineMode::Autonomous);
  EXPECT_GT(sim.state().forward_speed_mps, 0.3);
  EXPECT_EQ(sim.state().faults & kFaultLimit, 0u);
}

namespace {
// Advances `cycles` control cycles without a command.
void idle(SimulatedMachine& sim, int cycles) {
  for (int i = 0; i < cycles; ++i) ASSERT_TRUE(sim.advance());
}
}  // namespace

TEST(SimulatedMachine, ACommandNotRenewedWithinTheTimeoutBecomesZeroMotion) {
  // As hardware::HeapCanMachine: command() not called for command_timeout_s (0.1 s of machine
  // time) -> zero motion, the mode kept; the next command moves the machine again.
  SimulatedMachine sim;
  MachineCommand go;
  go.wheel_speed_mps = 0.8;
  go.cabin_yaw_rate_radps = 0.3;
  for (int i = 0; i < 150; ++i) {
    ASSERT_EQ(sim.command(go), CommandStatus::Accepted);
    ASSERT_TRUE(sim.advance());
  }
  ASSERT_GT(sim.state().forward_speed_mps, 0.6);
  ASSERT_GT(sim.state().cabin_yaw_rate_radps, 0.2);
  idle(sim, 8);  // within the timeout: still the last command
  EXPECT_GT(sim.state().forward_speed_mps, 0.6);
  idle(sim, 250);  // 2.5 s later: stopped (0.5 m/s^2 ramp), the cabin too, still autonomous
  MachineState s = sim.state();
  EXPECT_LT(std::abs(s.forward_speed_mps), 0.03);
  EXPECT_LT(std::abs(s.cabin_yaw_rate_radps), 0.02);
  EXPECT_EQ(s.mode, MachineMode::Autonomous);
  const double x_stopped = s.base_pose.translation.x();
  idle(sim, 100);
  EXPECT_NEAR(sim.state().base_pose.translation.x(), x_stopped, 0.02);
  // A rejected command renews nothing: the machine stays at rest.
  MachineCommand broken = go;
  broken.wheel_speed_mps = std::nan("");
  for (int i = 0; i < 100; ++i) {
    ASSERT_EQ(sim.command(broken), CommandStatus::Rejected);
    ASSERT_TRUE(sim.advance());
  }
  EXPECT_LT(std::abs(sim.state().forward_speed_mps), 0.03);
  // Commanded again: it drives.
  for (int i = 0; i < 150; ++i) {
    sim.command(go);
    ASSERT_TRUE(sim.advance());
  }
  EXPECT_GT(sim.state().forward_speed_mps, 0.6);
}

TEST(SimulatedMachine, NonFiniteCommandsDoNotRenewTheLastOne) {
  // The non-finite command leaves the last accepted one in place, which still times out.
  SimulatedMachine sim;
  MachineCommand drive;
  drive.wheel_speed_mps = 0.5;
  ASSERT_EQ(sim.command(drive), CommandStatus::Accepted);
  ASSERT_TRUE(sim.run(100));  // renews the command every cycle
  MachineCommand broken;
  broken.cabin_yaw_rate_radps = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 200; ++i) {
    ASSERT_EQ(sim.command(broken), CommandStatus::Rejected);
    ASSERT_TRUE(sim.advance());
  }
  EXPECT_LT(std::abs(sim.state().forward_speed_mps), 0.03);
  EXPECT_EQ(sim.state().mode, MachineMode::Autonomous);
}

TEST(SimulatedMachine, TheCommandTimeoutIsConfigurable) {
  SimulatedMachineConfig cfg;
  cfg.command_timeout_s = 1.0;
  SimulatedMachine sim(cfg);
  MachineCommand drive;
  drive.wheel_speed_mps = 0.5;
  ASSERT_EQ(sim.command(drive), CommandStatus::Accepted);
  ASSERT_TRUE(sim.run(100));  // renews the command every cycle
  idle(sim, 80);  // 0.8 s without a command: still driving under a 1 s timeout
  EXPECT_GT(sim.state().forward_speed_mps, 0.4);
  idle(sim, 250);
  EXPECT_LT(std::abs(sim.state().forward_speed_mps), 0.03);
  for (double bad : {0.0, 0.005, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    SimulatedMachineConfig c;
    c.command_timeout_s = bad;
    EXPECT_THROW(c.validate(), InvalidArgument) << bad;
  }
}

TEST(SimulatedMachine, WetLateralSlopeSlidesMoreThanDry) {
  // Driving along a 15 deg lateral slope (it falls towards -y): the machine slides downhill,
  // much more on wet ground (paper Sec. 9.1).
  double drift[2] = {0, 0};
  for (int wet = 0; wet < 2; ++wet) {
    SimulatedMachineConfig cfg;
    cfg.slope_deg = 15.0;
    cfg.slope_azimuth_rad = -M_PI / 2;
    cfg.friction = wet ? "wet" : "dry";
    cfg.terrain_size_m = 40.0;
    SimulatedMachine sim(cfg);
    const double y0 = sim.state().base_pose.translation.y();
    EXPECT_NEAR(sim.state().imu.roll_rad, 15.0 * M_PI / 180, 0.05);  // left side up (hold legs)
    MachineCommand c;
    c.wheel_speed_mps = 1.0;
    sim.command(c);
    sim.run(1000);
    drift[wet] = y0 - sim.state().base_pose.translation.y();
    EXPECT_NEAR(sim.terrainHeight(0.0, -1.0) - sim.terrainHeight(0.0, 0.0), -std::tan(15.0 * M_PI / 180), 1e-9);
  }
  EXPECT_GT(drift[1], drift[0] + 0.05) << "dry " << drift[0] << " wet " << drift[1];
}

namespace {
// What a zero speed command leaves on a slope: the distance rolled after it beyond the
// reference's own ramp (v^2 / 2a at the drive's acceleration limit), the speed left a second
// after it, the fastest wheel then, and how far the machine moved standing on the slope first.
struct StopOnSlope {
  double rolled_past_ramp_m;
  double speed_after_1s_mps;
  double wheel_rim_speed_after_1s_mps;
  double moved_standing_m;
};
StopOnSlope stopOnSlope(double falls_towards_rad, double curvature_radpm, double speed_mps) {
  SimulatedMachineConfig cfg;
  cfg.slope_deg = 6.0;
  cfg.slope_azimuth_rad = falls_towards_rad;
  cfg.terrain_size_m = 40.0;
  SimulatedMachine sim(cfg);
  control::AckermannSteering ack(sim.kinematics());
  MachineCommand c;
  c.steering_rad = ack.solve(curvature_radpm).steering_rad;
  c.hold_legs = true;
  const Eigen::Vector3d at_start = sim.state().base_pose.translation;
  sim.command(c);
  EXPECT_TRUE(sim.run(300));  // stand 3 s on the slope with the wheels steered
  StopOnSlope r{};
  r.moved_standing_m = (sim.state().base_pose.translation - at_start).head<2>().norm();
  c.wheel_speed_mps = speed_mps;
  sim.command(c);
  EXPECT_TRUE(sim.run(800));  // well past the acceleration ramp
  EXPECT_NEAR(sim.state().forward_speed_mps, speed_mps, 0.02);
  Eigen::Vector3d prev = sim.state().base_pose.translation;
  c.wheel_speed_mps = 0.0;
  sim.command(c);
  double rolled = 0.0;
  for (int i = 0; i < 300; ++i) {
    EXPECT_TRUE(sim.run(1));
    const MachineState s = sim.state();
    rolled += (s.base_pose.translation - prev).head<2>().norm();
    prev = s.base_pose.translation;
    if (i >= 100) {
      r.speed_after_1s_mps = std::max(r.speed_after_1s_mps, std::abs(s.forward_speed_mps));
      const double radius = sim.kinematics().config().wheel_radius_m;
      for (const auto& leg : s.legs) {
        const double rim = std::abs(leg.wheel_speed_radps) * radius;
        r.wheel_rim_speed_after_1s_mps = std::max(r.wheel_rim_speed_after_1s_mps, rim);
      }
    }
  }
  r.rolled_past_ramp_m = rolled - speed_mps * speed_mps / (2.0 * sim.kinematics().config().max_accel_mps2);
  return r;
}
}  // namespace

TEST(SimulatedMachine, AZeroSpeedCommandStopsTheWheelsOnARise) {
  // The hydrostatic drive holds at zero flow: climbing a 6 deg rise on an arc, a zero command
  // stops the machine within its speed reference's ramp, and it stands (neither rolling on nor
  // back). A drive that let the load move the machine until a slow loop caught up (a PI loop
  // on the chassis speed) rolled 4.3 cm past the ramp, still moved at 2 cm/s a second later
  // and had rolled 1.7 cm while standing.
  const StopOnSlope r = stopOnSlope(M_PI, 0.1, 0.3);  // falls towards -x: +x climbs
  EXPECT_LT(r.moved_standing_m, 0.005);
  EXPECT_LT(r.rolled_past_ramp_m, 0.025);
  EXPECT_LT(r.speed_after_1s_mps, 0.01);
  EXPECT_LT(r.wheel_rim_speed_after_1s_mps, 0.015);
}

TEST(SimulatedMachine, AZeroSpeedCommandStopsTheWheelsOnADescent) {
  // Downhill, the same: neither rolling on with the load nor stopping short of the ramp (the PI
  // loop on the chassis speed rolled on here too: 4.3 cm past the ramp, 1.8 cm while standing).
  const StopOnSlope r = stopOnSlope(0.0, -0.1, 0.3);  // falls towards +x: +x descends
  EXPECT_LT(r.moved_standing_m, 0.005);
  EXPECT_LT(r.rolled_past_ramp_m, 0.025);
  EXPECT_GT(r.rolled_past_ramp_m, -0.025);
  EXPECT_LT(r.speed_after_1s_mps, 0.01);
  EXPECT_LT(r.wheel_rim_speed_after_1s_mps, 0.015);
}

TEST(SimulatedMachine, ArmAndCabinRespectLimits) {
  SimulatedMachine sim;
  MachineCommand c;
  c.cabin_yaw_rate_radps = 5.0;             // clamped to the slewing limit
  c.arm_velocity = {0.5, 0.5, 0.5};         // more than the pump delivers
  EXPECT_EQ(sim.command(c), CommandStatus::Clamped);
  const auto& k = sim.kinematics().config();
  double max_flow = 0.0;
  for (int i = 0; i < 150; ++i) {
    if (i > 0) sim.command(c);  // renewed every cycle, as a controller does
    sim.advance();
    const auto s = sim.state();
    const Eigen::Vector3d rates(s.arm.velocity[0], s.arm.velocity[1], s.arm.velocity[2]);
    max_flow = std::max(max_flow, sim.kinematics().armFlow(armJoints(s), rates));
    EXPECT_LE(std::abs(s.cabin_yaw_rate_radps), k.cabin_yaw_rate_radps * 1.1);
  }
  EXPECT_LE(max_flow, k.pump_flow_max_m3ps * 1.15);  // tracking overshoot of the servo only
  EXPECT_GT(max_flow, 0.5 * k.pump_flow_max_m3ps);
  EXPECT_GT(std::abs(sim.state().cabin_yaw_rad), 0.3);
}

TEST(SimulatedMachine, FollowsAPathWithACusp) {
  // The scenario of CI: forward 10 m, stop, reverse 7 m on a curve (one cusp).
  control::TrackingPath path;
  control::TrackingSegment fwd;
  for (int i = 0; i <= 40; ++i) fwd.poses.emplace_back(0.25 * i, 0.0, 0.0);
  control::TrackingSegment bck;
  bck.direction = control::DriveDirection::Backward;
  const double r = 12.0;
  for (int i = 0; i <= 40; ++i) {
    const double t = 0.6 * i / 40.0;  // reverse while turning: heading changes by 0.6 rad
    bck.poses.emplace_back(10.0 - r * std::sin(t), -r * (1 - std::cos(t)), t);
  }
  path.segments = {fwd, bck};
  SimulatedMachine sim;
  control::PathFollower follower(sim.kinematics());
  const auto res = follower.follow(sim, path);
  EXPECT_EQ(res.status, control::TrackingStatus::GoalReached) << control::trackingStatusName(res.status);
  EXPECT_EQ(res.cusps_done, 1);
  EXPECT_LT(res.mean_error_m, 0.10);
  EXPECT_LT(res.max_error_m, 0.35);
  EXPECT_LT(res.final_position_error_m, 0.3);
  EXPECT_NEAR(res.distance_forward_m, 10.0, 0.8);
  EXPECT_NEAR(res.distance_backward_m, path.segments[1].length(), 0.8);
}

#include "sylva/control/chassis_balancer.hpp"

TEST(SimulatedMachine, ChassisBalancerLevelsOnALateralSlope) {
  SimulatedMachineConfig cfg;
  cfg.slope_deg = 10.0;
  cfg.slope_azimuth_rad = -M_PI / 2;
  cfg.terrain_size_m = 30.0;
  SimulatedMachine sim(cfg);
  ASSERT_GT(sim.state().imu.roll_rad, 0.15);  // standing on the slope with held legs: ~10 deg
  control::ChassisBalancerConfig bc;
  bc.height_ref_m = 1.55;
  control::ChassisBalancer balancer(sim.kinematics(), bc);
  double sum2 = 0.0;
  int n = 0;
  double min_load = 1e9;
  for (int i = 0; i < 800; ++i) {
    const MachineState s = sim.state();
    MachineCommand c;
    control::ChassisBalancer::apply(balancer.update(s, sim.controlPeriodS()), c);
    sim.command(c);
    ASSERT_TRUE(sim.advance());
    if (i >= 400) {  // after the transient
      sum2 += s.imu.roll_rad * s.imu.roll_rad + s.imu.pitch_rad * s.imu.pitch_rad;
      ++n;
      for (const auto& l : s.legs) min_load = std::min(min_load, l.contact_force_n);
    }
  }
  const double rms_deg = std::sqrt(sum2 / n) * 180.0 / M_PI;
  EXPECT_LT(rms_deg, 2.0);
  EXPECT_GT(min_load, 0.0);  // no wheel lost contact
}

// ---- the start pose is the user's: honoured, or refused with what blocks it ----

#include <cstdio>
#include <memory>
#include <string>

#include "sylva/sim/forest_world.hpp"

namespace {

/// The message of the InvalidArgument `make` throws ("" when it throws nothing).
template <class F>
std::string refusal(F make) {
  // Only the start's refusal (StartBlocked): a bad config is another InvalidArgument and fails the test.
  try {
    make();
  } catch (const StartBlocked& e) {
    return e.what();
  }
  return "";
}

std::shared_ptr<const ForestWorld> stand(double trees_per_m2) {
  ForestConfig fc;
  fc.seed = 1;
  fc.density_trees_per_m2 = trees_per_m2;
  return std::make_shared<const ForestWorld>(ForestWorld::generate(fc));
}

}  // namespace

TEST(SimulatedMachine, AStartOnATrunkIsRefusedNamingTheStartAndTheTrunk) {
  const auto world = stand(0.14);
  ASSERT_FALSE(world->trees().empty());
  const TreeTruth& t = world->trees().front();
  SimulatedMachineConfig mc;
  mc.start_x_m = t.position.x() + 0.3;  // the chassis around the trunk, just off its axis
  mc.start_y_m = t.position.y();
  mc.terrain_size_m = 24.0;
  const std::string why = refusal([&] { SimulatedMachine sim(mc, HeapKinematicsConfig{}, world); });
  ASSERT_FALSE(why.empty()) << "a start on a trunk was accepted";
  char start[64], trunk[96];
  std::snprintf(start, sizeof(start), "start (%.2f, %.2f, yaw 0.00 rad) is blocked", mc.start_x_m, mc.start_y_m);
  std::snprintf(trunk, sizeof(trunk), "the trunk of tree %d at (%.2f, %.2f) (DBH %.2f m)", t.id, t.position.x(),
                t.position.y(), t.dbh_m);
  EXPECT_NE(why.find(start), std::string::npos) << why;
  EXPECT_NE(why.find(trunk), std::string::npos) << why;
  EXPECT_NE(why.find("find_start_and_targets"), std::string::npos) << why;
}

TEST(SimulatedMachine, AStartOnAnObstacleCylinderIsRefused) {
  SimulatedMachineConfig mc;
  mc.extra_cylinders = {0.5, 0.0, 0.3, 1.6};  // x, y, radius, height: into the chassis
  const std::string why = refusal([&] { SimulatedMachine sim(mc); });
  EXPECT_NE(why.find("start (0.00, 0.00, yaw 0.00 rad) is blocked"), std::string::npos) << why;
  EXPECT_NE(why.find("the obstacle cylinder at (0.50, 0.00) (radius 0.30 m)"), std::string::npos) << why;
}

TEST(SimulatedMachine, AnInvalidConfigIsNotTakenForABlockedStart) {
  SimulatedMachineConfig mc;
  mc.timestep_s = -1.0;
  try {
    SimulatedMachine sim(mc);
    FAIL() << "a negative timestep was accepted";
  } catch (const StartBlocked& e) {
    FAIL() << "an invalid config was reported as a blocked start: " << e.what();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("timestep_s"), std::string::npos) << e.what();
  }
}

TEST(SimulatedMachine, AClearStartInAStandIsWhereTheMachineStands) {
  const auto world = stand(0.03);
  // The point of the stand farthest from every trunk (a 0.5 m grid): a start clear of them.
  Eigen::Vector2d best(0.0, 0.0);
  double best_gap = -1.0;
  for (double x = 8.0; x <= 32.0; x += 0.5)
    for (double y = 8.0; y <= 32.0; y += 0.5) {
      double gap = std::numeric_limits<double>::infinity();
      for (const auto& t : world->trees()) gap = std::min(gap, (t.position - Eigen::Vector2d(x, y)).norm());
      if (gap > best_gap) best_gap = gap, best = Eigen::Vector2d(x, y);
    }
  ASSERT_GT(best_gap, 3.5);  // the machine's half-length and a margin
  SimulatedMachineConfig mc;
  mc.start_x_m = best.x();
  mc.start_y_m = best.y();
  mc.start_yaw_rad = 0.4;
  mc.terrain_size_m = 24.0;
  SimulatedMachine sim(mc, HeapKinematicsConfig{}, world);
  // Settling on the terrain moves it by centimetres (a start on a trunk was thrown 2.7 m).
  const Pose3 p = sim.truePose();
  EXPECT_NEAR(p.translation.x(), best.x(), 0.2);
  EXPECT_NEAR(p.translation.y(), best.y(), 0.2);
}

// The arm's jaw zone, where trunks do not collide (the open jaws close around them), is the
// machine file's (HeapKinematicsConfig::gripper_jaw_zone_m), not a constant of the simulator:
// the dipper's and the telescope's colliding capsules end that far before the tip, the
// non-colliding ones (conaffinity 1) run from there to the tip.
TEST(SimulatedMachine, TheArmsJawZoneIsTheKinematics) {
  for (const double zone : {1.2, 0.8}) {
    HeapKinematicsConfig k;
    k.gripper_jaw_zone_m = zone;
    SimulatedMachine sim(SimulatedMachineConfig{}, k);
    const std::string xml = sim.mjcf();
    std::ostringstream end;
    end << k.dipper_length_m - zone;
    const std::string colliding = "fromto=\"0 0 0 " + end.str() + " 0 0\" size=\"" + "0.15\"";
    const std::string jaws = "fromto=\"" + end.str() + " 0 0 " + "2.5 0 0\" size=\"0.15\" conaffinity=\"1\"";
    const std::string telescope_jaws = "fromto=\"" + end.str() + " 0 0 " + "2.5 0 0\" size=\"0.11\" conaffinity=\"1\"";
    EXPECT_NE(xml.find(colliding), std::string::npos) << "zone " << zone << ": no dipper capsule " << colliding;
    EXPECT_NE(xml.find(jaws), std::string::npos) << "zone " << zone << ": no dipper jaw capsule " << jaws;
    EXPECT_NE(xml.find(telescope_jaws), std::string::npos) << "zone " << zone << ": no telescope jaw capsule";
  }
}
