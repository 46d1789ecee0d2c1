#pragma once
// Obstacle layers for a machine that drives on the ground and sweeps an arm above it, beyond
// the traversability occupancy (paper Sec. 8.2 checks the approach footprint against the
// occupancy map and the arm's vertical slab against obstacles between base and tree):
//
// - Stem obstacles for driving: the traversability of the ground elevation does not see a
//   trunk whose cells carry the ground height (mapping::ElevationMapper's "adaptive" ground
//   estimate keeps stem cells at the ground), so a machine planned on "occupancy" alone
//   drives into trunks. addStemObstacles() writes occupancy OR (stem cells grown by a
//   margin) into a new layer.
// - Arm-height obstacles for the reachability (slab) test: the arm passes over logs, rocks,
//   stumps and low understory that make the ground untraversable, but not through trunks
//   or things standing at the gripper's height. HeightBandObstacles marks cells with point
//   returns in a height band above the ground, plus the stem cells.
#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/mapping/grid_map.hpp"

namespace sylva::mapping {

/// How addStemObstacles builds the drive occupancy from the occupancy and the stem cells.
struct StemObstacleConfig {
  std::string occupancy_layer = "occupancy";  ///< the traversability occupancy (input)
  std::string stem_layer = "stem";            ///< 1 where a cell centre lies in a fitted stem
  std::string output_layer = "drive_occupancy";  ///< the layer written (1 obstacle, 0 free, NaN unknown)
  /// Stem cells are grown by this distance (cell centres within it of a stem cell): a stem
  /// cell is set only where its CENTRE lies in the stem, so the trunk reaches up to half a
  /// cell beyond it; 0.3 m covers that at 0.2 m cells plus the footprint checker's
  /// cell-centre test.
  double dilation_m = 0.3;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Writes `output_layer` = 1 where the occupancy is an obstacle (>= 0.5) or a grown stem
/// cell, NaN where the occupancy is unknown (and no stem), else 0. Returns the number of
/// cells that became obstacles because of stems. InvalidArgument for a missing layer.
std::size_t addStemObstacles(GridMap& map, const StemObstacleConfig& config = {});

/// A stem known from elsewhere (e.g. perception::StandDetector on the mapping cloud): its
/// axis at the ground and its diameter.
struct KnownStem {
  Eigen::Vector2d position_m = Eigen::Vector2d::Zero();  ///< the stem's axis at the ground (map frame, m)
  double diameter_m = 0.0;                              ///< its diameter (m)
};

/// Sets `stem_layer` to 1 where a cell centre lies inside one of `stems` (adding the layer,
/// 0 elsewhere, if the map has none), so that addStemObstacles() and HeightBandObstacles
/// see them. The elevation mapper's stem cells miss some trunks (in a simulated 40 m stand:
/// 14 of 164 stems of DBH >= 0.2 m, one of them a 0.48 m trunk 0.10 m from an arm's path
/// that the stand detection had); the stand detection finds them. Returns the cells newly
/// marked. InvalidArgument for a non-finite position or a diameter <= 0.
std::size_t markStems(GridMap& map, const std::vector<KnownStem>& stems, const std::string& stem_layer = "stem");

/// How HeightBandObstacles marks the cells the arm cannot sweep through.
struct HeightBandObstacleConfig {
  std::string elevation_layer = "elevation";  ///< ground height per cell
  std::string stem_layer = "stem";            ///< stem cells are obstacles too ("" = none)
  std::string output_layer = "arm_occupancy";  ///< the layer written (1 obstacle, 0 free)
  /// Band above the ground the arm sweeps through on its way to a trunk: the open gripper
  /// hangs down to about 0.6 m at the lowest grasp (grasp height 1.0 m, paper Sec. 8.3,
  /// minus the jaws) ...
  double min_height_m = 0.6;
  /// ... and the boom and dipper stay below about 3 m while the arm extends; crowns and
  /// branches higher up are not in the way.
  double max_height_m = 3.0;
  /// Returns in the band a cell needs to be an obstacle (single leaves, noise below).
  int min_points = 4;
  /// Obstacle cells are grown by this distance (the arm slab test looks at cell centres).
  double dilation_m = 0.0;
  /// Cells without a ground height: true = obstacle, false = free (the slab test then
  /// relies on the band returns alone; the drive occupancy already treats them as unknown).
  bool unknown_ground_is_obstacle = false;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// What HeightBandObstacles::compute found.
struct HeightBandReport {
  std::size_t band_points = 0;      ///< points within the band above their cell's ground
  std::size_t band_cells = 0;       ///< cells with >= min_points band points
  std::size_t stem_cells = 0;       ///< stem cells added
  std::size_t obstacle_cells = 0;   ///< obstacle cells in the output layer (after growing)
};

/// Cells with point returns in a height band above the ground, plus the stem cells: the
/// obstacles of the arm's slab test.
class HeightBandObstacles {
 public:
  /// Validates `config` (InvalidArgument naming the first bad field).
  explicit HeightBandObstacles(const HeightBandObstacleConfig& config = {});
  /// The configuration in use.
  const HeightBandObstacleConfig& config() const { return config_; }
  /// Adds `output_layer` (1 obstacle, 0 free; never NaN) to `map` from `cloud` (stored coordinates + origin converted to the map frame with its
  /// geo origin). InvalidArgument if the elevation (or a named stem) layer is missing.
  HeightBandReport compute(const PointCloud& cloud, GridMap& map) const;

 private:
  HeightBandObstacleConfig config_;
};

}  // namespace sylva::mapping
