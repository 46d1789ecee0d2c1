#pragma once
// The harvesting mission's planning problem on one map: the base planner (Algorithm 2) with
// the drive layer for the footprints, the arm layer for the slab test (Algorithm 1's
// reachability), the FCL grab check against the map's trunks and the test of the mission's
// swings at each approach pose (ApproachSwingCheck: the scan stations, the grab's turn). The mission, `sylva plan`,
// the target selection and the operator console all plan through this one class, on a map
// prepared by addPlanningLayers(), so each gets the same approach poses and paths.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/machine/machine_model.hpp"
#include "sylva/mapping/grid_map.hpp"
#include "sylva/planning/approach_swings.hpp"
#include "sylva/planning/base_planner.hpp"
#include "sylva/planning/footprint_checker.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"
#include "sylva/planning/mission_planner.hpp"
#include "sylva/planning/planning_layers.hpp"

namespace sylva::planning {

/// Parameters of the harvesting mission's planner: the planning layers, the base planner, the
/// arm slab's obstacles and the grab check.
struct HarvestPlannerConfig {
  /// Build the drive and arm layers from the map's occupancy and stem layers
  /// (addPlanningLayers on the planner's own copy) before planning: a map straight from
  /// `sylva map` then plans like the mission. The stems a caller marked in the stem layer
  /// beforehand (addPlanningLayers with the stand detection) are kept. False: the map's
  /// layers are used as they are.
  bool build_layers = true;
  PlanningLayersConfig layers;  ///< how the drive, arm and stem layers are built (build_layers)
  /// Approach poses and path; its occupancy layer is the drive layer.
  BasePlannerConfig planner = defaultPlanner();
  /// Obstacles of the arm slab test, used when the map has this layer (addPlanningLayers'
  /// "arm_occupancy"); without it the slab is tested on the drive layer.
  OccupancyConfig reach_occupancy = defaultReachOccupancy();
  /// FCL check of the cabin turn and arm extension against the trunks of the stem layer
  /// (layers.stem_layer, trunksFromStemLayer) when choosing approach poses; off, or without
  /// the layer, only the 2-D slab is tested.
  bool check_manoeuvre = true;
  GrabCheckConfig grab_check;   ///< parameters of the FCL grab check (check_manoeuvre)
  /// The mission's swings tested at every approach pose with the grab check's trunks (with
  /// check_manoeuvre and the stem layer; approach_swings.check): the scan stations and the
  /// grab's turn on the arm's swept volume, the base at the roll and pitch the map's
  /// elevation gives it there. HarvestMissionConfig::harvestPlanner() sets it from the
  /// mission's scan, arm and swing clearance.
  ApproachSwingConfig approach_swings;
  /// The driving machine's cabin and retracted arm (the kinematics' retract pose; the
  /// elevation layer of approach_swings) tested at every planned pose against the stem
  /// layer's trunks, tilted as the map's ground tilts the chassis (DriveBodyCheck; with
  /// drive_body.check, on by default, check_manoeuvre and the stem layer).
  DriveBodyConfig drive_body;

  /// The harvesting mission's planner, the one `sylva plan`, the console and the demo use:
  /// hybrid A* with the paper's 5 s of CPU (see the source for why not the paper's RRT*),
  /// approach distances 4.5-5.6 m instead of the paper's 4.0-7.2 m (at 7 m the cabin VLP-16
  /// put too few returns on a stem to fit it: measured ~1100 band points and no fit, ~5000
  /// and a 2-3 cm fit at 5 m; below 4.5 m the folded dipper meets the trunk), 8 headings
  /// (see the source), on the drive layer "drive_occupancy".
  static BasePlannerConfig defaultPlanner();
  /// Layer "arm_occupancy", obstacles >= 0.5, unknown cells free (the layer has none; the
  /// approach footprint still treats unknown ground as an obstacle).
  static OccupancyConfig defaultReachOccupancy();

  /// The fields for YAML and the CLI, by their C++ names (the nested configs nested).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument, naming the field, when a nested config is invalid.
  void validate() const;
};

/// The one planner of the mission, `sylva plan`, the target selection and the console: a map
/// with its planning layers, the base planner with the arm-layer reachability and the grab
/// check (map frame, metres, radians).
class HarvestPlanner {
 public:
  /// Copies `map` (and adds the planning layers to the copy with build_layers). `kinematics`:
  /// the arm and wheels the swing check moves (the mission's). InvalidArgument for a bad
  /// config, or when the map lacks the occupancy layer (with build_layers) or the drive layer
  /// planner.occupancy.layer (without).
  HarvestPlanner(const machine::MachineModel& model, const mapping::GridMap& map,
                 const HarvestPlannerConfig& config = {},
                 const machine::HeapKinematics& kinematics = machine::HeapKinematics());
  ~HarvestPlanner();
  HarvestPlanner(const HarvestPlanner&) = delete;
  HarvestPlanner& operator=(const HarvestPlanner&) = delete;

  /// An approach pose and a path from `start` to the tree at `tree` (BasePlanner::plan on
  /// the drive layer with this planner's reachability and grab checks; `reference_yaw_rad`
  /// as there: the heading the tree was found reachable from).
  PlanResult plan(const Pose2& start, const Eigen::Vector2d& tree,
                  std::optional<double> reference_yaw_rad = std::nullopt) const;
  /// The same with the approach candidates within `excluded_radius_m` of any of
  /// `excluded_positions` (map frame) left out (ApproachPoseGenerator::setExcludedPositions):
  /// the mission's re-approach after a scan blocked where the base stood. InvalidArgument as
  /// setExcludedPositions.
  PlanResult plan(const Pose2& start, const Eigen::Vector2d& tree, std::optional<double> reference_yaw_rad,
                  const std::vector<Eigen::Vector2d>& excluded_positions, double excluded_radius_m) const;
  /// The same with another time budget / planner (the target selection's generous check).
  PlanResult plan(const Pose2& start, const Eigen::Vector2d& tree, const BasePlannerConfig& planner,
                  std::optional<double> reference_yaw_rad = std::nullopt) const;
  /// Visiting order and legs (MissionPlanner) with the same approach-pose tests.
  MissionPlan planMission(const Pose2& start, const std::vector<Eigen::Vector2d>& trees,
                          const MissionPlannerConfig& config) const;

  /// Sets free the drive-layer cells under `footprint_in_map` (the machine stands there, so
  /// they are free whatever the map says) and rebuilds the drive checker. Returns the cells
  /// changed.
  std::int64_t clearFootprint(const Polygon2& footprint_in_map);

  /// The checker of the drive layer (the path and approach footprints).
  const FootprintChecker& driveChecker() const { return *drive_checker_; }
  /// The obstacles without the drive layer's margin, which a start inside the margin is
  /// driven out along without coming nearer to them (BasePlanner::setContactChecker; the
  /// occupancy with the step filter's halo eroded off by the map's traversability
  /// parameters, PlanningLayersConfig::traversability, and the stem cells grown by what the
  /// cell-centre test needs); null when the map has no occupancy layer. plan() and
  /// planMission() both use it.
  const FootprintChecker* contactChecker() const { return contact_checker_.get(); }
  /// Null when the map has no arm layer (the slab is then tested on the drive layer).
  const FootprintChecker* reachChecker() const { return reach_checker_.get(); }
  /// Null without the manoeuvre check or the stem layer.
  std::shared_ptr<const GrabManoeuvreChecker> grabChecker() const { return grab_checker_; }
  /// The drive's body test (BasePlanner::setBodyCheck); null without check_manoeuvre, the
  /// stem layer or drive_body.check.
  std::shared_ptr<const DriveBodyCheck> bodyCheck() const { return body_check_; }
  /// The approach poses' swing test; null without the grab checker or approach_swings.check.
  std::shared_ptr<const ApproachSwingCheck> swingCheck() const { return swing_check_; }
  /// The base planner (its approach-pose generator carries the checks; heuristics may be added).
  BasePlanner& basePlanner() { return *planner_; }
  /// The base planner.
  const BasePlanner& basePlanner() const { return *planner_; }
  /// The configuration (validated).
  const HarvestPlannerConfig& config() const { return config_; }
  /// The machine model the footprints and the grab check come from.
  const machine::MachineModel& model() const { return model_; }
  /// Number of trunks the grab check tests against (0 without it).
  std::size_t trunkCount() const;

 private:
  machine::MachineModel model_;
  HarvestPlannerConfig config_;
  mapping::GridMap drive_map_;  ///< the drive layer alone (clearFootprint edits it)
  std::unique_ptr<FootprintChecker> drive_checker_;
  std::shared_ptr<const FootprintChecker> contact_checker_;  ///< the escape's obstacles (null without occupancy)
  std::shared_ptr<const FootprintChecker> reach_checker_;
  std::shared_ptr<const GrabManoeuvreChecker> grab_checker_;
  std::shared_ptr<const ApproachSwingCheck> swing_check_;
  std::shared_ptr<const DriveBodyCheck> body_check_;
  std::unique_ptr<BasePlanner> planner_;
};

}  // namespace sylva::planning
