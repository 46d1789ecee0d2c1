// The simulated gripper's jaws: they stop on the stem between them at its diameter, close
// fully beside a stem, and the ground truth names the stem they hold.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::sim;
using namespace sylva::machine;

namespace {

SimulatedMachineConfig machineConfig() {
  SimulatedMachineConfig mc;
  mc.terrain_size_m = 30.0;
  // The retracted arm's dipper would touch a trunk standing at the gripper: the jaws are what
  // is tested, and they close on the world's stems whether or not the trunks collide.
  mc.trunk_obstacles = false;
  return mc;
}

/// A flat stand with the given stems (x, y, dbh) on a 40 m grid around the origin.
std::shared_ptr<const ForestWorld> standWith(const std::vector<Eigen::Vector3d>& stems) {
  StandDescription s;
  s.terrain.origin_m = {-20.0, -20.0};
  s.terrain.resolution_m = 0.5;
  s.terrain.nodes_x = s.terrain.nodes_y = 81;
  s.terrain.heights_m.assign(81 * 81, 0.0);
  // Stems of one diameter all up: the jaws close at the retracted gripper's height (2.2 m),
  // above breast height, where a tapering stem is thinner than its DBH.
  s.top_radius_fraction = 1.0;
  for (const auto& p : stems) {
    StandTree t;
    t.base = {p.x(), p.y(), 0.0};
    t.dbh_m = p.z();
    t.height_m = 15.0;
    s.trees.push_back(t);
  }
  return std::make_shared<const ForestWorld>(ForestWorld::fromStand(s));
}

/// Where the retracted gripper's jaws are (world x, y) on the flat stand.
Eigen::Vector2d jawPoint() {
  static const Eigen::Vector2d point = [] {
    SimulatedMachine sim(machineConfig(), HeapKinematicsConfig{}, standWith({}));
    const MachineState s = sim.state();
    const ArmJoints q = armJoints(s);
    return Eigen::Vector2d(
        sim.truePose().transform(sim.kinematics().gripperInBase(s.cabin_yaw_rad, q).translation).head<2>());
  }();
  return point;
}

/// Closes the jaws for `seconds` and returns the state.
MachineState closeJaws(SimulatedMachine& sim, double seconds) {
  MachineCommand c;
  c.gripper = GripperCommand::Close;
  EXPECT_EQ(sim.command(c), CommandStatus::Accepted);
  EXPECT_TRUE(sim.run(static_cast<int>(std::lround(seconds / sim.controlPeriodS()))));
  return sim.state();
}

double jawWidth(const SimulatedMachine& sim, const MachineState& s) {
  return s.arm.gripper_opening * sim.kinematics().config().gripper_jaw_span_m;
}

}  // namespace

TEST(SimulatedGripper, JawsStopOnTheStemAtItsDiameter) {
  const Eigen::Vector2d g = jawPoint();
  // The stem 0.25 m off the jaws' centre, still between them: the hanging gripper swings onto it.
  SimulatedMachine sim(machineConfig(), HeapKinematicsConfig{}, standWith({{g.x(), g.y() + 0.25, 0.32}}));
  const MachineState s = closeJaws(sim, 3.0);
  EXPECT_NEAR(jawWidth(sim, s), 0.32, 0.01);
  EXPECT_TRUE(s.arm.gripper_holding);
  ASSERT_EQ(sim.heldTreeIds().size(), 1u);
  EXPECT_EQ(sim.heldTreeIds()[0], 0);  // a described stand's tree ids are their indices
  // Held: the jaws stay where they stopped; opened, they let go.
  MachineCommand hold;
  sim.command(hold);
  ASSERT_TRUE(sim.run(50));
  EXPECT_NEAR(jawWidth(sim, sim.state()), 0.32, 0.01);
  EXPECT_TRUE(sim.state().arm.gripper_holding);
  MachineCommand open;
  open.gripper = GripperCommand::Open;
  sim.command(open);
  ASSERT_TRUE(sim.run(250));
  EXPECT_NEAR(sim.state().arm.gripper_opening, 1.0, 1e-9);
  EXPECT_FALSE(sim.state().arm.gripper_holding);
  EXPECT_TRUE(sim.heldTreeIds().empty());
}

TEST(SimulatedGripper, JawsCloseFullyBesideAStem) {
  const Eigen::Vector2d g = jawPoint();
  // 0.5 m beside the jaws' centre: outside their 0.9 m span, the jaw tip pushes it aside.
  SimulatedMachine sim(machineConfig(), HeapKinematicsConfig{}, standWith({{g.x() + 0.5, g.y(), 0.4}}));
  const MachineState s = closeJaws(sim, 3.0);
  EXPECT_NEAR(s.arm.gripper_opening, 0.0, 1e-9);
  EXPECT_FALSE(s.arm.gripper_holding);
  EXPECT_TRUE(sim.heldTreeIds().empty());
}

TEST(SimulatedGripper, TheOpeningTellsStemsOfOtherDiametersApart) {
  const Eigen::Vector2d g = jawPoint();
  for (const double dbh : {0.18, 0.45}) {
    SimulatedMachine sim(machineConfig(), HeapKinematicsConfig{}, standWith({{g.x(), g.y(), dbh}}));
    EXPECT_NEAR(jawWidth(sim, closeJaws(sim, 3.0)), dbh, 0.01) << dbh;
  }
  // Two stems side by side between the jaws: they stop on both.
  SimulatedMachine two(machineConfig(), HeapKinematicsConfig{}, standWith({{g.x() - 0.2, g.y(), 0.2}, {g.x() + 0.15, g.y(), 0.2}}));
  const MachineState s = closeJaws(two, 3.0);
  EXPECT_NEAR(jawWidth(two, s), 0.35 + 0.2, 0.01);
  EXPECT_EQ(two.heldTreeIds().size(), 2u);
}

TEST(SimulatedGripper, ALeaningStemClosedOnWhileTheArmMovesIsOneStemAtItsDiameter) {
  const Eigen::Vector2d g = jawPoint();
  StandDescription s;
  s.terrain.origin_m = {-20.0, -20.0};
  s.terrain.resolution_m = 0.5;
  s.terrain.nodes_x = s.terrain.nodes_y = 81;
  s.terrain.heights_m.assign(81 * 81, 0.0);
  StandTree t;
  t.base = {g.x(), g.y(), 0.0};
  t.dbh_m = 0.3;
  t.height_m = 15.0;
  t.lean_rad = 6.0 * M_PI / 180.0;
  s.trees.push_back(t);
  SimulatedMachine sim(machineConfig(), HeapKinematicsConfig{}, std::make_shared<const ForestWorld>(ForestWorld::fromStand(s)));
  // The jaws close while the boom rises: the stem's section at the jaws' height moves along
  // the lean each cycle. It stays the one stem the jaws hold, and they stop at its diameter,
  // not at the spread of the heights it was met at.
  MachineCommand c;
  c.gripper = GripperCommand::Close;
  c.arm_velocity = {0.04, 0.0, 0.0};
  sim.command(c);
  ASSERT_TRUE(sim.run(static_cast<int>(std::lround(3.0 / sim.controlPeriodS()))));
  const MachineState st = sim.state();
  EXPECT_TRUE(st.arm.gripper_holding);
  EXPECT_NEAR(jawWidth(sim, st), 0.3, 0.03);
  ASSERT_EQ(sim.heldTreeIds().size(), 1u);
  EXPECT_EQ(sim.heldTreeIds()[0], 0);
}
