#pragma once
// Exact, fast collision checks of polygonal footprints against an occupancy GridMap.
//
// Semantics (exact at the map resolution): a footprint placed at a pose collides when an
// obstacle cell's centre lies inside the placed polygon, or any part of the polygon leaves
// the map. Obstacle cells are those of the occupancy layer >= obstacle_threshold, plus the
// unknown (NaN) cells when unknown_is_obstacle.
//
// Speed: a Euclidean distance transform of the obstacle cells gives, per query, a quick
// accept (nearest obstacle farther than the footprint's circumradius, or than each of a few
// smaller circles covering it) and a quick reject (nearest obstacle inside its inscribed
// circle); only the rest is rasterized, row by row,
// with per-row prefix sums of obstacle counts so each row of the polygon costs O(1).
// All query methods are const and thread-safe.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/polygon.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/mapping/grid_map.hpp"

namespace sylva::planning {

/// Which grid map layer is the obstacle map and how its values are read.
struct OccupancyConfig {
  /// Layer read as occupancy: 1 obstacle, 0 free, NaN unknown (the mapping module's output).
  std::string layer = "occupancy";
  /// Values >= this are obstacles (paper Sec. 8.2: traversability < 0.5 is an obstacle,
  /// i.e. occupancy > 0.5).
  double obstacle_threshold = 0.5;
  /// Unknown cells are obstacles by default: never plan through what was not mapped.
  bool unknown_is_obstacle = true;

  /// The fields for YAML and the CLI, by their C++ names.
  void visitFields(FieldVisitor& v) {
    v.field("layer", layer);
    v.field("obstacle_threshold", obstacle_threshold);
    v.field("unknown_is_obstacle", unknown_is_obstacle);
  }
  /// Throws InvalidArgument for an empty layer name or a non-finite threshold.
  void validate() const;
};

/// A footprint with the circles used for the quick accept / reject tests.
struct FootprintShape {
  Polygon2 polygon;           ///< in the base frame
  Eigen::Vector2d centre;     ///< centre of the two circles, base frame
  double inscribed_radius_m;  ///< circle about `centre` inside the polygon
  double circum_radius_m;     ///< circle about `centre` containing the polygon
  /// Circles of radius `cover_radius_m` about these points (base frame) whose union
  /// contains the polygon: the bounding box cut into near-square pieces along its long
  /// side, one circumscribed circle each. A long, narrow footprint (HEAP's 6.2 m x 2.4 m)
  /// has a circumcircle far wider than itself; the pieces' circles are tight, so a pose
  /// between trees is accepted from a few distance-transform reads instead of a scan.
  std::vector<Eigen::Vector2d> cover_centres;
  double cover_radius_m;  ///< radius of the cover circles (m)

  /// An empty shape (no polygon, every radius 0).
  FootprintShape() : centre(Eigen::Vector2d::Zero()), inscribed_radius_m(0.0), circum_radius_m(0.0), cover_radius_m(0.0) {}
  /// Throws InvalidArgument if the polygon is invalid.
  explicit FootprintShape(const Polygon2& polygon);
};

/// Exact collision tests of footprints on the obstacle cells of one grid map layer (map
/// frame, metres). The map's data are copied: the checker outlives the map.
class FootprintChecker {
 public:
  /// Copies what it needs from `map` (obstacle mask, prefix sums, distance transform).
  /// Throws InvalidArgument if the layer is missing or the map is empty.
  explicit FootprintChecker(const mapping::GridMap& map, const OccupancyConfig& config = {});

  /// True if `shape` placed at `pose` (base frame -> map frame) is collision-free.
  bool isFree(const FootprintShape& shape, const Pose2& pose) const;
  /// Same for a polygon already in the map frame (no quick tests).
  bool isFree(const Polygon2& polygon_in_map) const;
  /// Number of obstacle cells whose centre lies inside the polygon (map frame); cells
  /// outside the map are not counted (see isInsideMap).
  std::int64_t countObstacleCells(const Polygon2& polygon_in_map) const;
  /// Whether every vertex of the polygon (map frame) lies within the map's extent.
  bool isInsideMap(const Polygon2& polygon_in_map) const;

  /// Distance (m) from the centre of the cell containing `p` to the nearest obstacle cell
  /// centre; 0 on an obstacle, +inf without obstacles, 0 outside the map.
  double clearance(const Eigen::Vector2d& p) const;
  /// Distance (m) from the polygon (map frame) to the nearest obstacle cell centre: 0 when
  /// one lies inside it, `max_m` when none is nearer than that (cells outside the map are
  /// not counted, see isInsideMap). Exact for the cell centres, the checker's own test: a
  /// polygon with a clearance > 0 is free of obstacles. The escape from a trunk's margin
  /// bounds its path with it.
  double footprintClearance(const Polygon2& polygon_in_map, double max_m) const;
  /// Whether the cell (column ix, row iy from minCorner()) is an obstacle; cells outside
  /// the map are.
  bool isObstacleCell(int ix, int iy) const;
  /// Whether the cell containing `p` (map frame, m) is an obstacle; outside the map it is.
  bool isObstacleAt(const Eigen::Vector2d& p) const;

  /// Cell size (m).
  double resolution() const { return resolution_m_; }
  /// Lower corner of the map (map frame, m).
  const Eigen::Vector2d& minCorner() const { return min_corner_m_; }
  /// Upper corner of the map (map frame, m).
  Eigen::Vector2d maxCorner() const { return min_corner_m_ + resolution_m_ * Eigen::Vector2d(cells_x_, cells_y_); }
  /// Cells along x.
  int cellsX() const { return cells_x_; }
  /// Cells along y.
  int cellsY() const { return cells_y_; }
  /// The occupancy configuration (validated).
  const OccupancyConfig& config() const { return config_; }

 private:
  OccupancyConfig config_;
  Eigen::Vector2d min_corner_m_;
  double resolution_m_;
  int cells_x_;
  int cells_y_;
  std::vector<std::uint8_t> obstacle_;  ///< (iy * cells_x + ix)
  std::vector<std::int32_t> prefix_;    ///< per row, cells_x + 1 running counts
  std::vector<float> clearance_m_;      ///< distance transform, metres
};

}  // namespace sylva::planning
