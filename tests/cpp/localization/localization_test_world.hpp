#pragma once
// A small simulated stand shared by the localizer tests: the world, a prior map from a
// handheld mapping walk (world frame, the "map" frame) and a short machine drive with
// ground truth and drifting odometry. Built once per test executable (it costs seconds).
#include <memory>

#include "sylva/localization/voxel_map.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/handheld_walk.hpp"
#include "sylva/sim/scan_sequence.hpp"

namespace sylva::localization::loctest {

struct TestStand {
  sim::ForestWorld world;
  std::shared_ptr<const VoxelMap> map;
  sim::ScanSequence drive;
};

inline sim::ForestConfig testForestConfig() {
  sim::ForestConfig fc;
  fc.size_x_m = 36.0;
  fc.size_y_m = 30.0;
  fc.density_trees_per_m2 = 0.1;
  fc.layout = "alley";
  fc.applyClutterLevel("low");
  fc.seed = 7;
  return fc;
}

inline std::shared_ptr<const VoxelMap> mapFromWalk(const sim::ForestWorld& world, double keyframe_spacing_m = 4.0) {
  sim::HandheldWalkConfig walk;
  walk.lane_spacing_m = 9.0;
  walk.keyframe_spacing_m = keyframe_spacing_m;
  walk.voxel_size_m = 0.1;
  walk.lidar.horizontal_samples = 512;
  const sim::MappingRun run = sim::simulateHandheldWalk(world, walk);
  return std::make_shared<const VoxelMap>(VoxelMap::build(run.cloud));
}

inline const TestStand& testStand() {
  static const TestStand stand = [] {
    TestStand s;
    s.world = sim::ForestWorld::generate(testForestConfig());
    s.map = mapFromWalk(s.world);
    sim::ScanSequenceConfig sc;
    sc.platform = "machine";
    sc.scan_spacing_m = 1.0;
    sc.max_length_m = 14.0;
    sc.seed = 3;
    s.drive = sim::simulateScanSequence(s.world, sc);
    return s;
  }();
  return stand;
}

}  // namespace sylva::localization::loctest
