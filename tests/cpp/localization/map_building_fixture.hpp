#pragma once
// A small simulated stand and scan sequence shared by the odometry and map-builder tests
// (32 beams x 256 columns keeps each test at a few seconds on 2 cores).
#include "sylva/sim/scan_sequence.hpp"

namespace sylva::test {

inline sim::ForestConfig smallMappingStand() {
  sim::ForestConfig c;
  c.size_x_m = c.size_y_m = 20.0;
  c.density_trees_per_m2 = 0.12;
  c.applyClutterLevel("low");
  c.layout = "uniform";
  c.seed = 11;
  return c;
}

inline sim::ScanSequenceConfig smallMappingSequence(double max_length_m) {
  sim::ScanSequenceConfig s;
  s.walk.lidar.beams = 32;
  s.walk.lidar.horizontal_samples = 256;
  s.walk.lane_spacing_m = 6.0;
  s.scan_spacing_m = 1.0;
  s.max_length_m = max_length_m;
  s.seed = 5;
  return s;
}

}  // namespace sylva::test
