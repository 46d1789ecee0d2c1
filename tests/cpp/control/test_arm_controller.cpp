#include <gtest/gtest.h>

#include <cmath>

#include "sylva/control/arm_controller.hpp"
#include "sylva/core/error.hpp"
#include "sylva/machine/machine_model.hpp"
#include "sylva/planning/arm_planner.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::control;
using namespace sylva::planning;
using sylva::machine::ArmJoints;
using sylva::machine::HeapKinematics;

namespace {
// A machine whose arm and cabin never move (valves stuck): the controller must see a stall.
class StuckArmMachine final : public machine::Machine {
 public:
  StuckArmMachine() {
    state_.valid = true;
    state_.mode = machine::MachineMode::Autonomous;
    state_.arm.boom_rad = 0.6;
    state_.arm.dipper_rad = -2.0;
  }
  machine::MachineState state() const override { return state_; }
  machine::CommandStatus command(const machine::MachineCommand&) noexcept override {
    return machine::CommandStatus::Accepted;
  }
  bool advance() noexcept override {
    state_.time_s += 0.01;
    return true;
  }
  double controlPeriodS() const override { return 0.01; }
  std::vector<std::string> lidarIds() const override { return {}; }
  bool latestScan(const std::string&, double, machine::LidarScan&) override { return false; }
  void operatorStop(bool) noexcept override {}
  machine::MachineState state_;
};
}  // namespace

TEST(ArmController, GrabsATreeInTheSimulator) {
  sim::SimulatedMachine sim;
  const HeapKinematics& kin = sim.kinematics();
  sim.run(20);  // settle on the ground
  const machine::MachineState s0 = sim.state();
  ArmPlanner planner(kin);
  // A tree 4.5 m away to the left: turn the cabin 90 deg, extend (the arm starts retracted).
  const ArmPlanResult plan = planner.plan(s0.cabin_yaw_rad, machine::armJoints(s0), {0.0, 4.5, 0.0}, 0.2);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  ArmController controller(kin);
  const ArmTrackResult r = controller.run(sim, plan.trajectory, /*close_gripper_at_end=*/true);
  EXPECT_EQ(r.status, ArmTrackingStatus::Reached) << armTrackingStatusName(r.status);
  EXPECT_LT(r.final_position_error_m, 0.05);
  EXPECT_LT(r.final_yaw_error_rad, 3.0 * M_PI / 180.0);
  EXPECT_TRUE(r.gripper_closed);
  EXPECT_LE(r.max_cylinder_speed_ratio, 1.0);
  EXPECT_LE(r.max_flow_ratio, 1.0);
  EXPECT_EQ(r.limit_cycles, 0);
  EXPECT_LT(r.duration_s, plan.trajectory.duration() + 10.0);
  // The measured gripper really is at the planned grasp pose (independent of the controller's errors).
  const machine::MachineState s1 = sim.state();
  const Pose3 g = kin.gripperInBase(s1.cabin_yaw_rad, machine::armJoints(s1));
  EXPECT_LT((g.translation - plan.grasp_pose.translation).norm(), 0.05);
  ASSERT_FALSE(r.samples.empty());
  // The simulator starts with the arm retracted (HeapKinematics::retractPose): the plan turns first.
  EXPECT_LT(plan.trajectory.stageStart(ArmStage::Retract), 0.0);
  EXPECT_EQ(r.samples.front().stage, ArmStage::Turn);
  EXPECT_EQ(r.samples.back().stage, ArmStage::Extend);
}

TEST(ArmController, ReportsAStallWhenTheArmDoesNotMove) {
  StuckArmMachine m;
  HeapKinematics kin;
  ArmPlanner planner(kin);
  const ArmPlanResult plan = planner.plan(0.0, machine::armJoints(m.state()), {5.0, 0.0, 0.0}, 0.2);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  ArmController controller(kin);
  const ArmTrackResult r = controller.run(m, plan.trajectory);
  EXPECT_EQ(r.status, ArmTrackingStatus::Stalled) << armTrackingStatusName(r.status);
  EXPECT_LT(r.duration_s, controller.config().stall_time_s + 2.0);
}

TEST(ArmController, MachineNotAutonomousIsAFault) {
  StuckArmMachine m;
  m.state_.mode = machine::MachineMode::Manual;
  HeapKinematics kin;
  const ArmPlanResult plan = ArmPlanner(kin).plan(0.0, machine::armJoints(m.state()), {5.0, 0.0, 0.0}, 0.2);
  ASSERT_TRUE(plan.ok());
  ArmController controller(kin);
  machine::MachineCommand cmd;
  controller.start(plan.trajectory);
  const ArmControlStep step = controller.update(m.state(), cmd, 0.01);
  EXPECT_EQ(step.status, ArmTrackingStatus::MachineFault);
  EXPECT_EQ(cmd.arm_velocity[0], 0.0);
  EXPECT_THROW(controller.start(ArmTrajectory{}), InvalidArgument);
  ArmControllerConfig bad;
  bad.position_tolerance_m = 0.0;
  EXPECT_THROW(ArmController(kin, bad), InvalidArgument);
}

TEST(ArmController, SimulatedJammedValveIsAStall) {
  sim::SimulatedMachine sim;
  const HeapKinematics& kin = sim.kinematics();
  sim.run(10);
  const machine::MachineState s0 = sim.state();
  const ArmPlanResult plan = ArmPlanner(kin).plan(s0.cabin_yaw_rad, machine::armJoints(s0), {6.0, 0.0, 0.0}, 0.2);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  sim::SimFault jam;
  jam.kind = sim::SimFaultKind::ArmStall;
  jam.arm_joint = 0;  // the boom valve sticks: the retract stage cannot proceed
  sim.injectFault(jam);
  ArmController controller(kin);
  const ArmTrackResult r = controller.run(sim, plan.trajectory);
  EXPECT_EQ(r.status, ArmTrackingStatus::Stalled) << armTrackingStatusName(r.status);
  EXPECT_LT(r.duration_s, 8.0);
}

namespace {
// Grabs a trunk 4.5 m to the left while the chassis drives 0.1 m/s forward for the first
// 2 s of the extend stage (the base moving under the arm, as when the chassis rocks or a
// leg settles during the reach); returns the horizontal distance from the gripper at the
// end to the grasp point planned in the map, and the base's travel in `base_travel_m`.
double grabWhileTheBaseMoves(bool hold_in_map, double& base_travel_m, ArmTrackingStatus& status) {
  sim::SimulatedMachine sim;
  const HeapKinematics& kin = sim.kinematics();
  sim.run(20);
  const machine::MachineState s0 = sim.state();
  const ArmPlanResult plan = ArmPlanner(kin).plan(s0.cabin_yaw_rad, machine::armJoints(s0), {0.0, 4.5, 0.0}, 0.2);
  EXPECT_TRUE(plan.ok()) << plan.reason;
  const Eigen::Vector3d grasp_in_map = s0.base_pose.transform(plan.grasp_pose.translation);
  ArmController controller(kin);
  controller.start(plan.trajectory, true, hold_in_map ? std::optional<Pose3>(s0.base_pose) : std::nullopt);
  const double dt = sim.controlPeriodS();
  double extend_s = 0.0;
  for (int i = 0; i < 6000; ++i) {
    const machine::MachineState st = sim.state();
    machine::MachineCommand cmd;
    cmd.hold_legs = true;
    const ArmControlStep step = controller.update(st, cmd, dt);
    if (isTerminal(step.status)) break;
    if (step.stage == ArmStage::Extend && extend_s < 2.0) {
      cmd.wheel_speed_mps = 0.1;
      extend_s += dt;
    }
    sim.command(cmd);
    sim.advance();
  }
  status = controller.status();
  const machine::MachineState s1 = sim.state();
  base_travel_m = (s1.base_pose.translation - s0.base_pose.translation).head<2>().norm();
  const Eigen::Vector3d gripper =
      s1.base_pose.transform(kin.gripperInBase(s1.cabin_yaw_rad, machine::armJoints(s1)).translation);
  return (gripper - grasp_in_map).head<2>().norm();
}
}  // namespace

TEST(ArmController, HoldsTheGraspPointInTheMapWhileTheBaseMoves) {
  double travel = 0.0;
  ArmTrackingStatus status = ArmTrackingStatus::Idle;
  const double error = grabWhileTheBaseMoves(/*hold_in_map=*/true, travel, status);
  EXPECT_EQ(status, ArmTrackingStatus::Reached) << armTrackingStatusName(status);
  EXPECT_GT(travel, 0.1);  // the base really moved under the arm
  EXPECT_LT(error, 0.05) << "base travel " << travel << " m";
  // Tracked in the base frame, the same grab ends off the planned point by about the
  // base's travel: what the map frame fixes.
  double travel_base = 0.0;
  const double error_base = grabWhileTheBaseMoves(/*hold_in_map=*/false, travel_base, status);
  EXPECT_GT(travel_base, 0.1);
  EXPECT_GT(error_base, 0.7 * travel_base);
}

TEST(ArmController, RejectsANonFiniteMapAnchor) {
  HeapKinematics kin;
  StuckArmMachine m;
  const ArmPlanResult plan = ArmPlanner(kin).plan(0.0, machine::armJoints(m.state()), {5.0, 0.0, 0.0}, 0.2);
  ASSERT_TRUE(plan.ok());
  ArmController controller(kin);
  Pose3 bad;
  bad.translation.x() = std::nan("");
  EXPECT_THROW(controller.start(plan.trajectory, true, bad), InvalidArgument);
}

TEST(ArmController, GrabsAcrossASlopeWithTheArmAlongTheContour) {
  // The chassis stands on a 12 deg slope falling towards -x (legs held): a trunk 5.5 m to
  // the left lies along the contour, so the extended arm's weight turns the cabin downhill
  // (about 4 kN m about the slewing axis). The slewing drive must hold the cabin against it
  // and follow the controller's small corrections, as the hydraulic motor's metered flow
  // does, or the controller sees the cabin not following and reports a stall near the end
  // of the extend stage.
  sim::SimulatedMachineConfig cfg;
  cfg.slope_deg = 12.0;
  cfg.slope_azimuth_rad = M_PI;
  cfg.terrain_size_m = 40.0;
  sim::SimulatedMachine sim(cfg);
  const HeapKinematics& kin = sim.kinematics();
  sim.run(20);
  const machine::MachineState s0 = sim.state();
  ASSERT_GT(std::abs(s0.imu.pitch_rad), 0.15);  // really standing on the slope
  const ArmPlanResult plan = ArmPlanner(kin).plan(s0.cabin_yaw_rad, machine::armJoints(s0), {0.0, 5.5, 0.0}, 0.25);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  ArmController controller(kin);
  const ArmTrackResult r = controller.run(sim, plan.trajectory, /*close_gripper_at_end=*/true);
  EXPECT_EQ(r.status, ArmTrackingStatus::Reached) << armTrackingStatusName(r.status) << " final error "
                                                  << r.final_position_error_m << " m";
  EXPECT_LT(r.final_position_error_m, 0.05);
  EXPECT_LT(r.max_tracking_error_m, controller.config().slow_down_error_m);  // the clock never slowed
}

namespace {
// A grab of a trunk 5 m to the left planned on a level base at the origin, and the machine's
// arm and cabin put at the plan's final joints (the gripper at the planned grasp).
ArmPlanResult planAndStandAtTheGoal(const HeapKinematics& kin, StuckArmMachine& m) {
  const ArmPlanResult plan = ArmPlanner(kin).plan(0.0, machine::armJoints(m.state()), {0.0, 5.0, 0.0}, 0.2);
  if (!plan.ok()) return plan;
  const planning::ArmVector goal = plan.trajectory.finalPosition();
  m.state_.cabin_yaw_rad = goal[kArmCabin];
  m.state_.arm.boom_rad = goal[kArmBoom];
  m.state_.arm.dipper_rad = goal[kArmDipper];
  m.state_.arm.telescope_m = goal[kArmTelescope];
  m.state_.arm.gripper_yaw_rad = goal[kArmGripperYaw];
  return plan;
}
}  // namespace

TEST(ArmController, HoldsTheGraspOnTheStemAxisNotAtAMapHeightWhenTheBaseTilts) {
  // A grab planned on a level base; the chassis then rolls by 0.05 rad under the extended
  // arm (legs held, tipping onto another diagonal of its wheels), the arm joints at their
  // planned end. Seen from the map the gripper is then about 5 cm off the stem's axis
  // horizontally (its height over the roll axis x tilt) but 0.25 m off in height (reach x
  // tilt). The stem is vertical: the grasp is held on its axis, at the planned height in the
  // base frame, so only the horizontal offset counts. Held at its map height the arm chased
  // the tilt up and down at full reach and rocked the chassis with it, so the settle never
  // ended (the mission's alley 0.1 seed 2 tree t5: arm timeout on both tries).
  HeapKinematics kin;
  StuckArmMachine m;
  const ArmPlanResult plan = planAndStandAtTheGoal(kin, m);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  const double tilt = 0.05;
  m.state_.base_pose.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()));
  const Eigen::Vector3d g = kin.gripperInBase(m.state_.cabin_yaw_rad, machine::armJoints(m.state())).translation;
  ASSERT_GT(g.y(), 4.5);  // the gripper at the planned grasp, to the left
  const Eigen::Vector3d g_map = m.state_.base_pose.transform(g);
  const double horizontal = (g_map - g).head<2>().norm();  // the planned point in the map: g (level base)
  const double vertical = std::abs(g_map.z() - g.z());
  ASSERT_GT(vertical, 3.0 * horizontal);
  ArmController controller(kin);
  controller.start(plan.trajectory, true, Pose3{});
  machine::MachineCommand cmd;
  const ArmControlStep step = controller.update(m.state(), cmd, 0.01);
  ASSERT_EQ(step.status, ArmTrackingStatus::Running) << armTrackingStatusName(step.status);
  EXPECT_NEAR(step.goal_position_error_m, horizontal, 0.01) << "vertical " << vertical << " m";
  // Level again: at the goal.
  m.state_.base_pose.rotation = Eigen::Quaterniond::Identity();
  EXPECT_LT(controller.update(m.state(), cmd, 0.01).goal_position_error_m, 1e-6);
}

TEST(ArmController, SlidesTheGraspAlongALeaningStemAndNoFurtherThanItsBound) {
  // The base has tilted and shifted since the plan so that the gripper, its joints at the
  // planned goal, lies on the stem's axis (leaning 19 deg) `slide` along it from the planned
  // grasp, at its planned height in the base frame: on the axis the goal is met; slid along
  // the map's vertical instead it would be slide x sin(19 deg) off; beyond max_grasp_slide_m
  // the rest of the slide counts.
  HeapKinematics kin;
  StuckArmMachine m;
  const ArmPlanResult plan = planAndStandAtTheGoal(kin, m);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  // planned, in the map
  const Eigen::Vector3d g = kin.gripperInBase(m.state_.cabin_yaw_rad, machine::armJoints(m.state())).translation;
  const double lean = 19.0 * M_PI / 180.0;
  const Eigen::Vector3d axis(std::sin(lean), 0.0, std::cos(lean));  // leaning along +x, across the arm
  const Eigen::Quaterniond roll(Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX()));
  ArmController controller(kin);
  const double bound = controller.config().max_grasp_slide_m;
  for (const double slide : {-0.25, 0.2, bound + 0.3}) {
    // Base now: rolled, and placed so that the gripper (g in the base frame) is at g + slide axis.
    m.state_.base_pose.rotation = roll;
    m.state_.base_pose.translation = g + slide * axis - roll * g;
    controller.start(plan.trajectory, true, Pose3{}, axis);
    machine::MachineCommand cmd;
    const ArmControlStep step = controller.update(m.state(), cmd, 0.01);
    ASSERT_EQ(step.status, ArmTrackingStatus::Running) << armTrackingStatusName(step.status);
    EXPECT_NEAR(step.goal_position_error_m, std::max(0.0, std::abs(slide) - bound), 1e-6) << "slide " << slide;
    // The same base with the stem taken as vertical: off by the lean.
    controller.start(plan.trajectory, true, Pose3{});
    if (std::abs(slide) <= bound)
      EXPECT_GT(controller.update(m.state(), cmd, 0.01).goal_position_error_m, 0.5 * std::abs(slide) * std::sin(lean));
  }
  EXPECT_THROW(controller.start(plan.trajectory, true, Pose3{}, Eigen::Vector3d(1.0, 0.0, 0.1)), InvalidArgument);
}

TEST(ArmController, TurnsTheCabinTheLongWayRoundWhenThePlanDoes) {
  // A neighbour 3.0 m out at 0.6 rad stands between the cabin (forward) and the tree (1.2 rad,
  // 4.5 m): the planner's turn check (the arm's links and open jaws) finds the short way
  // blocked and turns the long way round, clockwise through the back (-5.08 rad). The
  // simulated cabin follows it that way, never back through the neighbour (the controller
  // tracks the cabin's wrapped reading against the unwrapped plan), and reaches the grasp.
  sim::SimulatedMachine sim;
  const HeapKinematics& kin = sim.kinematics();
  sim.run(20);
  const machine::MachineState s0 = sim.state();
  const Pose3 base = s0.base_pose;
  const Pose2 base2 = base.toPose2();
  const double bearing = 1.2;
  const Eigen::Vector3d trunk_in_base(4.5 * std::cos(bearing), 4.5 * std::sin(bearing), 0.0);
  const Eigen::Vector2d tree = base.transform(trunk_in_base).head<2>();
  const Eigen::Vector2d neighbour = base.transform(Eigen::Vector3d(3.0 * std::cos(0.6), 3.0 * std::sin(0.6), 0.0)).head<2>();
  const GrabManoeuvreChecker checker(machine::MachineModel::heapDefault(),
                                     {{tree, 0.2, 15.0, base.translation.z()}, {neighbour, 0.2, 15.0, base.translation.z()}});
  ArmPlanner planner(kin);
  ArmPlanObstacles obs;
  obs.checker = &checker;
  obs.base_in_map = base2;
  obs.base_pose_in_map = base;
  obs.clearance_m = 0.2;
  const ArmPlanResult plan = planner.plan(s0.cabin_yaw_rad, machine::armJoints(s0), trunk_in_base, 0.2, obs);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  ASSERT_LT(plan.cabin_turn_rad, -M_PI) << plan.cabin_turn_rad;  // the long way, clockwise
  ArmController controller(kin);
  const ArmTrackResult r = controller.run(sim, plan.trajectory, /*close_gripper_at_end=*/true);
  EXPECT_EQ(r.status, ArmTrackingStatus::Reached) << armTrackingStatusName(r.status);
  EXPECT_LT(r.final_position_error_m, 0.05);
  ASSERT_GT(r.samples.size(), 2u);
  // The measured slewing rate integrated: the cabin turned the plan's way, by the plan's turn,
  // with no counter-clockwise stretch.
  double turned = 0.0, most_ccw = 0.0, behind = 0.0;
  for (std::size_t i = 1; i < r.samples.size(); ++i) {
    const double dt = r.samples[i].time_s - r.samples[i - 1].time_s;
    turned += r.samples[i].cabin_yaw_rate_radps * dt;
    most_ccw = std::max(most_ccw, turned);
    behind = std::min(behind, r.samples[i].gripper.x());
  }
  EXPECT_NEAR(turned, plan.cabin_turn_rad, 0.05);
  EXPECT_LT(most_ccw, 0.02);
  EXPECT_LT(behind, -2.0);  // the gripper passed behind the machine
  const machine::MachineState s1 = sim.state();
  EXPECT_NEAR(wrapAngle(s1.cabin_yaw_rad - bearing), 0.0, 0.05);
  EXPECT_TRUE(r.gripper_closed);
}
