// Fault injection in the simulator: blocked path, arm stall, localization dropout and
// jump, a tree hidden from the LiDARs.
#include <gtest/gtest.h>

#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::sim;
using namespace sylva::machine;

namespace {
double driveForward(SimulatedMachine& sim, double seconds) {
  MachineCommand c;
  c.wheel_speed_mps = 1.0;
  sim.command(c);
  EXPECT_TRUE(sim.run(static_cast<int>(seconds * 100)));
  return sim.truePose().translation.x();
}
}  // namespace

TEST(SimFaults, ValidationNamesTheProblem) {
  SimulatedMachineConfig cfg;
  cfg.fault_obstacle_slots = 1;
  SimulatedMachine sim(cfg);
  SimFault f;
  f.kind = SimFaultKind::Obstacle;
  f.radius_m = -1.0;
  try {
    sim.injectFault(f);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("radius_m"), std::string::npos) << e.what();
  }
  f.radius_m = 0.5;
  f.position_m = {30.0, 30.0};
  EXPECT_EQ(sim.injectFault(f), 0);
  EXPECT_THROW(sim.injectFault(f), InvalidArgument);  // one slot only
  SimFault hidden;
  hidden.kind = SimFaultKind::HiddenTree;
  hidden.tree_id = 0;
  EXPECT_THROW(sim.injectFault(hidden), InvalidArgument);  // no world
  EXPECT_THROW(sim.clearFault(7), InvalidArgument);
  EXPECT_THROW(simFaultKindFromString("gremlins"), InvalidArgument);
  EXPECT_EQ(simFaultKindFromString("arm_stall"), SimFaultKind::ArmStall);
  SimFault stall;
  stall.arm_joint = 5;
  EXPECT_THROW(stall.validate(), InvalidArgument);
}

TEST(SimFaults, AnObstacleAppearsAndBlocksThePath) {
  SimulatedMachine free_sim;
  const double free_x = driveForward(free_sim, 6.0);
  EXPECT_GT(free_x, 3.5);

  SimulatedMachine sim;
  SimFault f;
  f.kind = SimFaultKind::Obstacle;
  f.start_s = 0.5;  // appears while the machine drives
  f.position_m = {5.0, 0.0};
  f.radius_m = 0.4;
  f.height_m = 1.5;
  f.label = "fallen tree";
  const int id = sim.injectFault(f);
  EXPECT_TRUE(sim.activeFaults().empty());  // not yet
  const double x = driveForward(sim, 6.0);
  EXPECT_EQ(sim.activeFaults(), std::vector<int>{id});
  // The chassis front (2.2 m ahead of the base origin) stops at the obstacle (4.6 m).
  EXPECT_LT(x, 2.6);
  EXPECT_LT(x, free_x - 1.0);
  const auto events = sim.faultEvents();
  ASSERT_EQ(events.size(), 1u);
  EXPECT_TRUE(events[0].active);
  EXPECT_NEAR(events[0].time_s, 0.5, 0.011);
  EXPECT_EQ(events[0].label, "fallen tree");
  sim.clearFault(id);
  EXPECT_TRUE(sim.activeFaults().empty());
  EXPECT_EQ(sim.faultEvents().size(), 2u);
}

TEST(SimFaults, ArmStallFreezesTheJointAndIsReported) {
  SimulatedMachine sim;
  SimFault f;
  f.kind = SimFaultKind::ArmStall;
  f.arm_joint = 0;  // boom
  f.duration_s = 0.6;
  sim.injectFault(f);
  MachineCommand c;
  c.arm_velocity = {-0.2, 0.0, 0.0};
  sim.command(c);
  const double boom0 = sim.state().arm.boom_rad;
  ASSERT_TRUE(sim.run(50));
  EXPECT_NEAR(sim.state().arm.boom_rad, boom0, 0.01);
  EXPECT_NE(sim.state().faults & kFaultActuatorStall, 0u);
  ASSERT_TRUE(sim.run(80));  // the stall ended at 0.6 s: the boom follows again
  EXPECT_LT(sim.state().arm.boom_rad, boom0 - 0.05);
  EXPECT_EQ(sim.state().faults & kFaultActuatorStall, 0u);
  EXPECT_EQ(sim.state().mode, MachineMode::Autonomous);
}

TEST(SimFaults, LocalizationDropoutFreezesThePoseAndFlagsIt) {
  SimulatedMachine sim;
  SimFault f;
  f.kind = SimFaultKind::LocalizationDropout;
  f.start_s = 0.2;
  f.duration_s = 1.0;
  sim.injectFault(f);
  MachineCommand c;
  c.wheel_speed_mps = 1.0;
  sim.command(c);
  ASSERT_TRUE(sim.run(30));
  const double frozen_x = sim.state().base_pose.translation.x();
  ASSERT_TRUE(sim.run(80));
  MachineState s = sim.state();
  EXPECT_NE(s.faults & kFaultLocalizationLost, 0u);
  EXPECT_DOUBLE_EQ(s.base_pose.translation.x(), frozen_x);
  EXPECT_GT(sim.truePose().translation.x(), frozen_x + 0.1);
  EXPECT_GT(s.forward_speed_mps, 0.3);  // odometry still works
  ASSERT_TRUE(sim.run(20));             // ends at 1.2 s
  s = sim.state();
  EXPECT_EQ(s.faults & kFaultLocalizationLost, 0u);
  EXPECT_LT((s.base_pose.translation - sim.truePose().translation).norm(), 1e-9);
}

TEST(SimFaults, LocalizationJumpOffsetsTheReportedPose) {
  SimulatedMachine sim;
  SimFault f;
  f.kind = SimFaultKind::LocalizationJump;
  f.jump = {2.0, -1.0, 0.1};
  sim.injectFault(f);
  ASSERT_TRUE(sim.run(5));
  const MachineState s = sim.state();
  const Pose3 truth = sim.truePose();
  EXPECT_NEAR(s.base_pose.translation.x() - truth.translation.x(), 2.0, 1e-9);
  EXPECT_NEAR(s.base_pose.translation.y() - truth.translation.y(), -1.0, 1e-9);
  EXPECT_NEAR(wrapAngle(s.base_pose.rpy().z() - truth.rpy().z()), 0.1, 1e-9);
  EXPECT_EQ(s.faults & kFaultLocalizationLost, 0u);  // a confident, wrong pose
}

TEST(SimFaults, HiddenTreeIsInvisibleToRayCasts) {
  ForestConfig fc;
  fc.size_x_m = fc.size_y_m = 20.0;
  fc.density_trees_per_m2 = 0.03;
  fc.applyClutterLevel("none");
  fc.seed = 4;
  const ForestWorld world = ForestWorld::generate(fc);
  ASSERT_FALSE(world.trees().empty());
  const TreeTruth& t = world.trees().front();
  const Eigen::Vector3d target = t.breast_height_center;
  const Eigen::Vector3d origin = target + Eigen::Vector3d(-1.5, 0.0, 0.0);
  RayHit hit;
  ASSERT_TRUE(world.raycast(origin, Eigen::Vector3d::UnitX(), 3.0, 1, hit));
  EXPECT_EQ(hit.surface_class, SurfaceClass::Trunk);
  EXPECT_EQ(hit.object_id, t.id);
  const ForestWorld hidden = world.withTreesHidden({t.id});
  EXPECT_EQ(hidden.trees().size(), world.trees().size());  // ground truth unchanged
  const bool any = hidden.raycast(origin, Eigen::Vector3d::UnitX(), 3.0, 1, hit);
  EXPECT_FALSE(any && hit.surface_class == SurfaceClass::Trunk && hit.object_id == t.id);
  EXPECT_THROW(world.withTreesHidden({99999}), InvalidArgument);

  // On the machine: accepted for a known tree, rejected for an unknown one.
  SimulatedMachineConfig mc;
  mc.start_x_m = 10.0;
  mc.start_y_m = 10.0;
  mc.terrain_size_m = 24.0;
  SimulatedMachine sim(mc, HeapKinematicsConfig{}, std::make_shared<const ForestWorld>(world));
  SimFault f;
  f.kind = SimFaultKind::HiddenTree;
  f.tree_id = t.id;
  const int id = sim.injectFault(f);
  EXPECT_EQ(sim.activeFaults(), std::vector<int>{id});
  f.tree_id = 99999;
  EXPECT_THROW(sim.injectFault(f), InvalidArgument);
}
