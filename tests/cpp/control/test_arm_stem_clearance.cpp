// The arm against the stem it grabs, on the simulated machine: only the gripper (its link
// and the jaws, which close around the stem) may come to the stem; the telescope and the
// dipper behind it must stay off it through the grab, the release and the retract.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>

#include "sylva/control/arm_controller.hpp"
#include "sylva/planning/arm_planner.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::control;
using namespace sylva::planning;

namespace {
constexpr double kX = 15.0, kY = 15.0;

/// Flat ground with one stem `distance_m` to the machine's left (+y), leaning `lean_rad`
/// towards the machine (-y).
std::shared_ptr<const sim::ForestWorld> oneStem(double distance_m, double dbh_m, double lean_rad) {
  sim::StandDescription s;
  s.terrain.origin_m = {0.0, 0.0};
  s.terrain.resolution_m = 0.5;
  s.terrain.nodes_x = s.terrain.nodes_y = 61;
  s.terrain.heights_m.assign(61 * 61, 0.0);
  sim::StandTree t;
  t.base = {kX, kY + distance_m, 0.0};
  t.dbh_m = dbh_m;
  t.height_m = 20.0;
  t.lean_rad = lean_rad;
  t.lean_azimuth_rad = -M_PI / 2;
  s.trees = {t};
  return std::make_shared<const sim::ForestWorld>(sim::ForestWorld::fromStand(s));
}

struct GrabRun {
  bool planned = false;
  std::string reason;
  ArmTrackingStatus grab = ArmTrackingStatus::Idle;
  bool held = false;                 // the jaws closed on the stem (the simulator's truth)
  double axis_error_m = 1e9;         // gripper to the true axis at its height, when closed
  double planned_clearance_m = 0.0;  // ArmPlanResult::stem_clearance_m
  double grasp_height_m = 0.0;       // the plan's
  double telescope_m = 0.0;          // the plan's at the grasp
  std::vector<sim::TrunkContact> contacts;
};

/// The grab as the mission makes it (plan, track on the stem's axis, close), the release
/// (the jaws open for 2 s, the arm held) and the retract (joint space to the retract pose).
/// `tell_the_lean`: the planner and the controller get the stem's axis (else the vertical).
GrabRun grabReleaseRetract(double distance_m, double dbh_m, double lean_rad, bool tell_the_lean,
                           const ArmPlannerConfig& config = ArmPlannerConfig{}) {
  const auto world = oneStem(distance_m, dbh_m, lean_rad);
  sim::SimulatedMachineConfig mc;
  mc.start_x_m = kX;
  mc.start_y_m = kY;
  mc.terrain_size_m = 30.0;
  sim::SimulatedMachine sim(mc, machine::HeapKinematicsConfig{}, world);
  sim.run(50);
  const auto& kin = sim.kinematics();
  const machine::MachineState s0 = sim.state();
  const sim::TreeTruth& tree = world->trees().front();
  const Eigen::Vector3d axis_map =
      tell_the_lean ? Eigen::Vector3d(0.0, -std::sin(lean_rad), std::cos(lean_rad)) : Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d axis = s0.base_pose.rotation.inverse() * axis_map;
  const Eigen::Vector3d base = s0.base_pose.inverse().transform(Eigen::Vector3d(tree.position.x(), tree.position.y(), tree.base_z));
  ArmPlanner planner(kin, config);
  GrabRun out;
  const ArmPlanResult plan = planner.plan(s0.cabin_yaw_rad, machine::armJoints(s0), base, 0.5 * dbh_m, {}, axis);
  out.planned = plan.ok();
  out.reason = plan.reason;
  if (!plan.ok()) return out;
  out.planned_clearance_m = plan.stem_clearance_m;
  out.grasp_height_m = plan.grasp_height_m;
  out.telescope_m = plan.trajectory.finalPosition()[kArmTelescope];
  ArmController controller(kin);
  controller.start(plan.trajectory, /*close_gripper_at_end=*/true, s0.base_pose, axis_map);
  machine::MachineCommand cmd;
  cmd.hold_legs = true;
  for (int i = 0; i < 8000; ++i) {
    out.grab = controller.update(sim.state(), cmd, sim.controlPeriodS()).status;
    if (isTerminal(out.grab)) break;
    sim.command(cmd);
    sim.run(1);
  }
  out.held = !sim.heldTreeIds().empty();
  {
    const machine::MachineState s = sim.state();
    const Eigen::Vector3d g =
        sim.truePose().transform(kin.gripperInBase(s.cabin_yaw_rad, machine::armJoints(s)).translation);
    const double along = (g.z() - tree.base_z) / std::cos(lean_rad);
    const Eigen::Vector3d on_axis = Eigen::Vector3d(tree.position.x(), tree.position.y(), tree.base_z) +
                                    along * Eigen::Vector3d(0.0, -std::sin(lean_rad), std::cos(lean_rad));
    out.axis_error_m = (g - on_axis).head<2>().norm();
  }
  // The release: the jaws open, the arm held where it is.
  cmd = machine::MachineCommand{};
  cmd.hold_legs = true;
  cmd.gripper = machine::GripperCommand::Open;
  sim.command(cmd);
  sim.run(200);
  // The retract: a straight joint-space segment to the planner's retract pose.
  const machine::MachineState s1 = sim.state();
  const ArmVector from = armVector(s1.cabin_yaw_rad, machine::armJoints(s1));
  ArmVector to = from;
  to[kArmBoom] = planner.config().retract_boom_rad;
  to[kArmDipper] = planner.config().retract_dipper_rad;
  to[kArmTelescope] = planner.config().retract_telescope_m;
  const ArmTrajectory retract({0.0, 8.0}, {from, to}, {ArmVector::Zero(), ArmVector::Zero()}, {ArmStage::Retract});
  ArmController back(kin);
  const ArmTrackResult r = back.run(sim, retract);
  EXPECT_EQ(r.status, ArmTrackingStatus::Reached) << armTrackingStatusName(r.status);
  out.contacts = sim.trunkContacts();
  return out;
}

/// The planner as it chose before it kept the arm off the stem (025cc7b): the first
/// reachable grasp height and the preferred telescope. With no clearance asked for and no
/// tipping, the first candidate whose arm's axis is outside the stem is that one.
ArmPlannerConfig firstReachableGrasp() {
  ArmPlannerConfig c;
  c.stem_clearance_m = 0.0;
  c.tipping_margin_rad = 0.0;
  return c;
}

bool telescopeTouched(const std::vector<sim::TrunkContact>& contacts) {
  for (const auto& t : contacts)
    if (t.part == "telescope") return true;
  return false;
}

std::string describe(const std::vector<sim::TrunkContact>& contacts) {
  std::string s;
  for (const auto& t : contacts)
    s += t.part + " on tree " + std::to_string(t.tree_id) + " from " + std::to_string(t.start_s) + " to " +
         std::to_string(t.end_s) + " s, peak " + std::to_string(t.peak_force_n) + " N; ";
  return s;
}
}  // namespace

TEST(ArmStemClearance, AStemLeaningTowardsTheMachineIsGrabbedWithTheTelescopeOffIt) {
  // A 0.5 m stem 4.5 m away (where the approach poses put the base), leaning 0.1 rad
  // towards the machine: the arm reaches down steeply to a close tree, and 2 m above the
  // grasp the stem stands 0.2 m nearer the machine. Grasped as if it stood vertical at the
  // preferred telescope, the telescope presses the stem (the mission eval's touches: 8-74 kN
  // for seconds, grab to release); with its lean the planner takes a longer telescope or a
  // higher grasp on the same axis and nothing but the jaws meets it.
  // The old grasp (the first reachable one, the stem taken as vertical, as 025cc7b's mission
  // and planner made it): 1 m high at the preferred telescope, and the telescope presses the stem.
  const GrabRun old = grabReleaseRetract(4.5, 0.5, 0.1, /*tell_the_lean=*/false, firstReachableGrasp());
  ASSERT_TRUE(old.planned) << old.reason;
  EXPECT_DOUBLE_EQ(old.grasp_height_m, ArmPlannerConfig{}.grasp_height_m);
  EXPECT_NEAR(old.telescope_m, ArmPlannerConfig{}.preferred_telescope_m, 1e-9);
  EXPECT_TRUE(telescopeTouched(old.contacts)) << "the case no longer presses the old grasp: " << describe(old.contacts);

  const GrabRun r = grabReleaseRetract(4.5, 0.5, 0.1, /*tell_the_lean=*/true);
  ASSERT_TRUE(r.planned) << r.reason;
  EXPECT_EQ(r.grab, ArmTrackingStatus::Reached) << armTrackingStatusName(r.grab);
  EXPECT_TRUE(r.held);
  EXPECT_LT(r.axis_error_m, 0.05);
  // The lean and the tipping margin together leave no grasp with the whole stem_clearance_m
  // (0.19 m at best, from 2 m high with the telescope out), but more than the dipper's half
  // thickness.
  EXPECT_GT(r.planned_clearance_m, 0.15);
  EXPECT_TRUE(r.contacts.empty()) << describe(r.contacts);
}

TEST(ArmStemClearance, ThickVerticalStemsCloseToTheMachineAreGrabbedWithoutATouch) {
  // Vertical stems from 4.3 m (the dipper at its steepest) out, up to the gripper's 0.8 m:
  // grab, release and retract touch nothing but with the jaws. The old grasp (1 m high at
  // the preferred telescope) of the thickest at 4.3 m presses the telescope on it.
  const GrabRun old = grabReleaseRetract(4.3, 0.7, 0.0, true, firstReachableGrasp());
  ASSERT_TRUE(old.planned) << old.reason;
  EXPECT_DOUBLE_EQ(old.grasp_height_m, ArmPlannerConfig{}.grasp_height_m);
  EXPECT_NEAR(old.telescope_m, ArmPlannerConfig{}.preferred_telescope_m, 1e-9);
  EXPECT_TRUE(telescopeTouched(old.contacts)) << "the case no longer presses the old grasp: " << describe(old.contacts);
  for (const double d : {4.3, 5.0}) {
    for (const double dbh : {0.5, 0.7}) {
      const GrabRun r = grabReleaseRetract(d, dbh, 0.0, true);
      ASSERT_TRUE(r.planned) << d << " m, DBH " << dbh << ": " << r.reason;
      EXPECT_EQ(r.grab, ArmTrackingStatus::Reached) << d << " " << dbh;
      EXPECT_TRUE(r.held) << d << " " << dbh;
      EXPECT_LT(r.axis_error_m, 0.05) << d << " " << dbh;
      EXPECT_TRUE(r.contacts.empty()) << d << " m, DBH " << dbh << ": " << describe(r.contacts);
    }
  }
}
