#pragma once
// Filling small holes of an elevation layer: cells that no return reached (occluded by a
// trunk or a bush during the mapping walk) but that are surrounded by known ground.
// Without this, the traversability of every patch around such a hole is unknown and the
// planner sees phantom obstacles in open ground. Holes wider than the limit stay unknown.
#include <string>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mapping/grid_map.hpp"

namespace sylva::mapping {

/// How fillHoles fills unknown cells of a layer from their known neighbours.
struct HoleFillingConfig {
  /// Fill cells up to this distance from known cells; 0 disables filling. 0.5 m closes
  /// the occlusion shadows of stems and bushes seen in simulated handheld walks while
  /// leaving large unseen areas unknown. Cells coarser than this still get one ring filled
  /// (passes = max(1, floor(max_distance_m / resolution))).
  double max_distance_m = 0.5;
  /// A cell is filled in a pass only if at least this many of its 8 neighbours are known,
  /// so that fills grow inward from the hole's rim instead of extending edges outward.
  int min_known_neighbours = 3;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v) {
    v.field("max_distance_m", max_distance_m);
    v.field("min_known_neighbours", min_known_neighbours);
  }
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const {
    require(max_distance_m >= 0.0, "HoleFillingConfig.max_distance_m must be >= 0");
    require(min_known_neighbours >= 1 && min_known_neighbours <= 8,
            "HoleFillingConfig.min_known_neighbours must be in [1, 8]");
  }
};

/// Fills NaN cells of `layer` from the mean of their known 8-neighbours, pass by pass
/// (each pass reads the previous one, so the result does not depend on cell order), and
/// writes `mask_layer` (1 = filled here, 0 = not). Returns the number of filled cells.
std::size_t fillHoles(GridMap& map, const std::string& layer, const HoleFillingConfig& config,
                      const std::string& mask_layer = "elevation_filled");

}  // namespace sylva::mapping
