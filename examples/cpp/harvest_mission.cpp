// Embeds the harvesting mission in a C++ program with the installed SDK: a small simulated
// stand, its maps from a simulated handheld scan, one tree to grab, the MuJoCo machine, and
// sylva::mission::HarvestMission running on it one control cycle per tick.
//
// `harvest_mission --self-test` exits non-zero unless the tree is grabbed with the gripper
// within 0.1 m of the true stem axis (the simulator's ground truth).
#include <sylva/core/error.hpp>
#include <sylva/machine/heap_kinematics.hpp>
#include <sylva/machine/machine_model.hpp>
#include <sylva/mapping/map_pipeline.hpp>
#include <sylva/mapping/obstacle_layers.hpp>
#include <sylva/mission/harvest_mission.hpp>
#include <sylva/sim/forest_world.hpp>
#include <sylva/sim/handheld_walk.hpp>
#include <sylva/sim/simulated_machine.hpp>

#include <cstdio>
#include <iostream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

using namespace sylva;

int main(int argc, char** argv) try {
  const bool self_test = argc > 1 && std::string(argv[1]) == "--self-test";

  // 1. A 30 x 30 m stand with a clearing in the middle for the machine's start, flat, no
  //    clutter: small enough to run in about a minute.
  sim::ForestConfig forest;
  forest.size_x_m = forest.size_y_m = 30.0;
  forest.layout = "unstructured";
  forest.clearing_size_m = 12.0;
  forest.density_trees_per_m2 = 0.01;
  forest.applyClutterLevel("none");
  forest.terrain.slope_deg = 0.0;
  forest.terrain.bump_amplitude_m = 0.0;
  forest.terrain.roughness_amplitude_m = 0.0;
  forest.terrain.ditch_count = 0;
  forest.max_lean_deg = 0.0;
  forest.seed = 1;
  auto world = std::make_shared<const sim::ForestWorld>(sim::ForestWorld::generate(forest));

  // 2. The maps, as a person mapping the stand would make them: the handheld walk's point
  //    cloud (world = map frame) through the mapping pipeline at 0.2 m cells, then the
  //    trunks the mapper found as obstacles for driving ("drive_occupancy").
  const sim::MappingRun walk = sim::simulateHandheldWalk(*world, sim::HandheldWalkConfig{});
  mapping::MapPipelineConfig map_config;
  map_config.elevation.resolution_m = 0.2;
  map_config.elevation.bounds_m = {0.0, 0.0, forest.size_x_m - 1e-6, forest.size_y_m - 1e-6};
  mapping::GridMap map = mapping::MapPipeline(map_config).run(walk.cloud).map;
  mapping::addStemObstacles(map);
  std::cout << "map: " << map.cellsX() << " x " << map.cellsY() << " cells from " << walk.cloud.size()
            << " points\n";

  // 3. The tree list: the tree nearest to 7 m from the clearing centre, where the machine
  //    starts (an operator would pick it on the map; its DBH comes from the stand inventory).
  const Eigen::Vector2d start(15.0, 16.0);
  const sim::TreeTruth* target = nullptr;
  double best = std::numeric_limits<double>::infinity();
  for (const auto& tree : world->trees()) {
    const double off = std::abs((tree.position - start).norm() - 7.0);
    if (off < best) best = off, target = &tree;
  }
  if (target == nullptr) throw Error("the stand has no trees");
  mission::TargetTree tree;
  tree.id = "t1";
  tree.position_m = target->position;
  tree.dbh_m = target->dbh_m;

  // 4. The machine: the MuJoCo simulator behind sylva::machine::Machine. Its trunks are not
  //    collision bodies (it has no gripper jaws that open around a trunk); its LiDARs see them.
  sim::SimulatedMachineConfig machine_config;
  machine_config.start_x_m = start.x();
  machine_config.start_y_m = start.y();
  machine_config.terrain_size_m = 40.0;
  machine_config.trunk_obstacles = false;
  const machine::HeapKinematics kinematics;
  const machine::MachineModel model;
  sim::SimulatedMachine machine(machine_config, machine::HeapKinematicsConfig{}, world);

  // 5. The mission: plan, drive, scan, detect, grab. It talks to the Machine interface only,
  //    so the same code drives the real machine over CAN (sylva::hardware::HeapCanMachine).
  mission::HarvestMissionConfig config;
  config.planner.occupancy.layer = "drive_occupancy";
  config.planner.time_budget_s = 1.0;  // the clearing is open: first solutions come in milliseconds
  mission::HarvestMission harvest(machine, kinematics, model, map, {tree}, config);
  harvest.subscribe([](const mission::MissionEvent& e) {
    if (e.event == "started") return;
    const std::string detail = e.event == "path_planned" ? "" : e.detail;  // the path's points
    std::printf("%7.1f s  %-4s %-14s %s %s\n", e.time_s, e.tree.c_str(), e.task.c_str(), e.event.c_str(),
                detail.c_str());
  });
  const mission::MissionStatus status = harvest.run(900.0);

  const mission::TreeOutcome& outcome = harvest.outcomes().at(0);
  const double axis_error_m = (outcome.gripper_at_grasp.translation() - target->position).norm();
  std::cout << "mission " << mission::toString(status) << ": tree " << outcome.tree_id << " "
            << mission::toString(outcome.status) << " after " << outcome.machine_time_s << " s of machine time, "
            << outcome.compute_time_s << " s computing; gripper " << axis_error_m << " m from the stem axis\n";
  if (self_test)
    return status == mission::MissionStatus::Finished && outcome.status == mission::TreeStatus::Grabbed &&
                   axis_error_m < 0.1
               ? 0
               : 1;
  return 0;
} catch (const sylva::Error& e) {
  std::cerr << "harvest_mission: " << e.what() << "\n";
  return 1;
}
