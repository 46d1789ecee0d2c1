#pragma once
// Occupancy from traversability (paper Sec. "Traversability Estimation": any value below
// 0.5 is an obstacle, higher values are free). Layer "occupancy": 1 = obstacle, 0 = free,
// NaN = unknown (only with unknown_as = "unknown"; by default unknown is an obstacle so
// that planners never drive where nothing was seen).
#include <cstddef>
#include <string>

#include "sylva/core/config.hpp"
#include "sylva/mapping/grid_map.hpp"
#include "sylva/mapping/map_corrections.hpp"

namespace sylva::mapping {

/// How Occupancy turns traversability (and the walls) into obstacle / free cells.
struct OccupancyConfig {
  std::string traversability_layer = "traversability";  ///< the input layer (0 .. 1)
  double obstacle_below = 0.5;  ///< traversability below this is an obstacle (the paper's 0.5)
  /// Cells of unknown traversability: "obstacle" (default, so that planners never drive where
  /// nothing was seen), "free" or "unknown" (NaN).
  std::string unknown_as = "obstacle";
  /// Cells where this layer is >= 0.5 are obstacles whatever their traversability: the elevation
  /// mapper's "wall" (trunks, whatever ground the cells were given). "" = none; a map without
  /// the layer (not made by ElevationMapper) is taken from its traversability alone. An
  /// operator's correction still wins over it (Occupancy::compute).
  std::string obstacle_layer = "wall";

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Counts of the cells Occupancy::compute wrote.
struct OccupancyResult {
  std::size_t obstacle_cells = 0;  ///< cells set to 1
  std::size_t free_cells = 0;      ///< cells set to 0
  std::size_t unknown_cells = 0;  ///< cells left NaN
  std::size_t unknown_input_cells = 0;  ///< cells whose traversability was NaN
  std::size_t forced_obstacle_cells = 0;  ///< obstacles by obstacle_layer that traversability had free or unknown
  std::size_t corrected_cells = 0;  ///< cells whose occupancy an operator's correction set
};

/// Writes layer "occupancy" (1 obstacle, 0 free, NaN unknown) of a map with traversability.
class Occupancy {
 public:
  /// Validates `config` (InvalidArgument naming the first bad field).
  explicit Occupancy(OccupancyConfig config = {});
  /// The configuration in use.
  const OccupancyConfig& config() const { return config_; }
  /// Writes layer "occupancy". Throws InvalidArgument if the traversability layer is missing.
  /// `corrections` (may be null): the operator's word wins over everything the mapper derived,
  /// the obstacle layer included, so that a falsely detected wall can be freed: inside a
  /// "traversable" polygon the cells are free, inside "not_traversable" obstacles, inside
  /// "unknown" as unknown_as says (a later polygon wins where they overlap, as in
  /// MapCorrections::apply). The obstacle layer itself is left as it is.
  OccupancyResult compute(GridMap& map, const MapCorrections* corrections = nullptr) const;

 private:
  OccupancyConfig config_;
};

}  // namespace sylva::mapping
