// The machine starts with its arm retracted, the one retracted arm of the machine file
// (HeapKinematicsConfig::retract_*), which the loaders hold inside the path footprint: a
// start the library's start check finds free is a start the simulator takes, with a trunk
// standing just ahead of the footprint's front.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "../planning/planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/harvest_planner.hpp"
#include "sylva/planning/start_pose.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/simulated_machine.hpp"
#include "sylva/sim/start_blocked.hpp"

using namespace sylva;
using namespace sylva::sim;
using namespace sylva::machine;

namespace {

constexpr double kSize = 40.0;  // the stand and the map: 40 x 40 m from the origin
const Pose2 kStart(20.0, 20.0, 0.0);

/// A flat stand with one stem (x, y, DBH).
std::shared_ptr<const ForestWorld> standWith(double x, double y, double dbh) {
  StandDescription s;
  s.terrain.origin_m = {0.0, 0.0};
  s.terrain.resolution_m = 0.5;
  s.terrain.nodes_x = s.terrain.nodes_y = 81;
  s.terrain.heights_m.assign(81 * 81, 0.0);
  StandTree t;
  t.base = {x, y, 0.0};
  t.dbh_m = dbh;
  t.height_m = 15.0;
  s.trees.push_back(t);
  return std::make_shared<const ForestWorld>(ForestWorld::fromStand(s));
}

/// The map of that stand as the planner sees it: the stem's disc in the occupancy and the
/// stem layer, flat ground.
mapping::GridMap mapWith(double x, double y, double dbh) {
  mapping::GridMap map = planning::plantest::circleMap(kSize, kSize, 0.1, {{x, y, 0.5 * dbh}});
  map.add("stem", 0.0f) = map.get("occupancy");
  map.add("elevation", 0.0f);
  return map;
}

/// The simulator's refusal of the start ("" when it takes it).
std::string simRefusal(const std::shared_ptr<const ForestWorld>& world, const HeapKinematicsConfig& k) {
  SimulatedMachineConfig mc;
  mc.start_x_m = kStart.x;
  mc.start_y_m = kStart.y;
  mc.start_yaw_rad = kStart.yaw_rad;
  mc.terrain_size_m = 24.0;
  try {
    SimulatedMachine sim(mc, k, world);
  } catch (const StartBlocked& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(SimulatedMachineStart, TheArmStartsInTheRetractPoseTheMissionDrivesIn) {
  SimulatedMachineConfig mc;
  mc.terrain_size_m = 24.0;
  SimulatedMachine sim(mc);
  const ArmJoints r = sim.kinematics().retractPose();
  const MachineState s = sim.state();
  EXPECT_NEAR(s.arm.boom_rad, r.boom_rad, 0.02);
  EXPECT_NEAR(s.arm.dipper_rad, r.dipper_rad, 0.02);
  EXPECT_NEAR(s.arm.telescope_m, r.telescope_m, 0.02);
  // That arm, links, gripper and open jaws, lies inside the path footprint with the cabin forward.
  const ArmOutline o = sim.kinematics().armOutline(r);
  Eigen::Vector2d lo, hi;
  MachineModel::heapDefault().pathFootprint().boundingBox(lo, hi);
  EXPECT_LT(o.ahead_m, hi.x());
  EXPECT_LT(o.half_width_m, hi.y());
}

TEST(SimulatedMachineStart, ATrunkJustAheadOfTheFootprintIsAcceptedByTheStartCheckAndTheSimulator) {
  // The footprint's front is 3.1 m ahead of the slewing axis; a 0.24 m stem 3.3 to 3.9 m
  // ahead stands clear of it. The simulator's former transport pose (boom 0.6, dipper -2.0)
  // put the dipper 3.9 m ahead and refused such starts the start search had found.
  const double dbh = 0.24;
  const machine::MachineModel model = machine::MachineModel::heapDefault();
  HeapKinematicsConfig transport;
  transport.retract_boom_rad = 0.6;
  transport.retract_dipper_rad = -2.0;
  int transport_refusals = 0;
  for (double ahead : {3.3, 3.6, 3.75, 3.9}) {
    SCOPED_TRACE("stem " + std::to_string(ahead) + " m ahead");
    const double x = kStart.x + ahead, y = kStart.y;
    const planning::HarvestPlanner planner(model, mapWith(x, y, dbh), planning::plantest::quickHarvestConfig());
    const planning::StartPoseCheck check = planning::checkStartPose(planner, kStart);
    // 3.3 m: the stem's 0.3 m drive margin (PlanningLayersConfig::drive_stem_margin_m) reaches
    // the footprint placed 5 cm ahead (placement_tolerance_m): the library refuses, with room.
    if (ahead >= 3.6) EXPECT_TRUE(check.ok) << check.reason << ": " << check.detail;
    const auto world = standWith(x, y, dbh);
    EXPECT_EQ(simRefusal(world, HeapKinematicsConfig{}), "");
    // The same start with the arm where the transport pose put it: refused (the test can fail).
    const std::string why = simRefusal(world, transport);
    if (!why.empty()) {
      ++transport_refusals;
      EXPECT_TRUE(why.find("dipper") != std::string::npos || why.find("boom") != std::string::npos) << why;
    }
  }
  EXPECT_GE(transport_refusals, 3) << "the transport pose's arm reached too few of the stems";
  // A machine file with that pose is refused by the loaders: its arm leaves the footprint.
  EXPECT_THROW(machine::requireRetractedArmInFootprint(model, HeapKinematics(transport)), InvalidArgument);
}
