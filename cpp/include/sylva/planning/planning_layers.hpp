#pragma once
// The obstacle layers a harvester plans on, added to a map from `sylva map` (or any map with
// an occupancy layer): the one function the mission, `sylva plan`, the Python API and the
// operator console call before planning, so that mapping then planning gives the mission's
// answer.
//
// - Known stems (the stand detection's positions and diameters) are marked in the stem
//   layer (mapping::markStems): the elevation mapper's stem cells miss some trunks.
// - "drive_occupancy": the traversability occupancy OR the stem cells grown by a margin
//   (mapping::addStemObstacles). The ground under a trunk can be flat in the elevation, so
//   the occupancy alone lets the chassis drive into trunks.
// - "arm_occupancy": what the arm's slab test (Algorithm 1's reachability) runs into: the
//   stem cells, grown by a small margin. The arm passes over logs, rocks, stumps and low
//   understory that block the drive occupancy.
//
// The target tree's own trunk is an obstacle in both layers; the approach-pose generator
// ends the arm slab at the edge of that obstacle (ApproachPoseConfig.target_obstacle_radius_m).
#include <cstddef>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/mapping/grid_map.hpp"
#include "sylva/mapping/obstacle_layers.hpp"
#include "sylva/mapping/traversability.hpp"

namespace sylva::planning {

/// The names of the planning layers and the stem margins they are built with (metres).
struct PlanningLayersConfig {
  std::string occupancy_layer = "occupancy";   ///< the traversability occupancy (input, kept as it is)
  std::string stem_layer = "stem";             ///< stem cells (input; known stems are added to it)
  std::string drive_layer = "drive_occupancy"; ///< output: what the chassis must not touch
  /// Stem cells grow by this for the drive layer: a stem cell is set where its CENTRE lies in
  /// the stem, so the trunk reaches up to half a cell beyond; 0.3 m covers that at 0.2 m
  /// cells plus the footprint checker's cell-centre test (mapping::StemObstacleConfig).
  double drive_stem_margin_m = 0.3;
  std::string arm_layer = "arm_occupancy";     ///< output: what the arm slab must not cross
  /// Stem cells grow by this for the arm layer: half a 0.2 m cell (the trunk's extent past
  /// its cell centres). More blocked every slab between the trees of the simulated alley
  /// stands; the FCL grab check tests the arm against the trunk cylinders as well.
  double arm_stem_margin_m = 0.1;
  /// The parameters the map's traversability layer was computed with (`sylva map`'s and the
  /// mission's defaults unless the map was made with others). The step filter marks the
  /// ground around every obstacle out to its windows; the contact layer of a start inside
  /// that halo (HarvestPlanner::contactChecker) takes it off again by the filter's own reach
  /// at the map's resolution (TraversabilityConfig::patchRadiusAt), so it must match the map.
  mapping::TraversabilityConfig traversability;

  /// The fields for YAML and the CLI, by their C++ names.
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument for an empty or repeated layer name or a negative or non-finite margin.
  void validate() const;
};

/// What addPlanningLayers() did: the counts of stems and of the cells they marked.
struct PlanningLayersReport {
  std::size_t stems_given = 0;          ///< known stems passed in
  std::size_t stem_cells_marked = 0;    ///< stem cells those added to the stem layer
  std::size_t stem_cells = 0;           ///< stem cells in the layer afterwards
  std::size_t drive_cells_from_stems = 0;  ///< drive obstacles the stems added to the occupancy
  std::size_t arm_obstacle_cells = 0;   ///< obstacle cells of the arm layer
};

/// Adds (or rebuilds) the stem, drive and arm layers of `map` from its occupancy and stem
/// layers and `known_stems`. A map without a stem layer gets one (from `known_stems` alone,
/// empty without them). InvalidArgument when the occupancy layer is missing or a stem is
/// invalid (non-finite position, diameter <= 0). Calling it again with the same stems
/// gives the same layers.
PlanningLayersReport addPlanningLayers(mapping::GridMap& map, const std::vector<mapping::KnownStem>& known_stems = {},
                                       const PlanningLayersConfig& config = {});

}  // namespace sylva::planning
