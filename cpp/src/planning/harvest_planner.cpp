#include "sylva/planning/harvest_planner.hpp"

#include <algorithm>
#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/planning/map_trunks.hpp"

namespace sylva::planning {

BasePlannerConfig HarvestPlannerConfig::defaultPlanner() {
  BasePlannerConfig c;
  // Hybrid A* (beyond the paper) rather than the paper's RRT*, with the paper's 5 s of CPU:
  // in `sylva eval planning` it solves every feasible target of the alley and unstructured
  // grids and the forest patch, where RRT* misses the hard ones, and it proves "no path" by
  // exhausting its lattice; in the mission eval RRT* with 1 s skipped trees with "no_path"
  // (seed 8: 3 of 5 grabbed, 5 of 5 with hybrid A*). The CLI, the console, the demo and a
  // C++ embedder all get this planner.
  c.planner = "hybrid_astar";
  // 4.5-5.6 m: at 3.9 m from the slewing axis the steeply folded dipper met the trunk above
  // the grasp point in the simulator and the gripper stopped 7.5 cm short of it (seed 3);
  // beyond 5.6 m see the header.
  c.approach.distances_m = {4.5, 5.0, 5.6};
  // 8 headings (every 45 deg) instead of the paper's example 5: 5 uniform headings over
  // [-pi, pi) are -180, -108, -36, 36, 108 deg, so in an alley along x only the pose facing
  // back (-180 deg) fits (a 6.2 x 2.4 m footprint at 36 deg is 4.7 m wide, the alley 4 m):
  // the machine had to turn round in the alley (measured: a 46 m path with 12 cusps to a
  // tree 10 m ahead, which the follower could not track). The headings start at the start
  // yaw (the library default), so 8 include the current heading, its reverse and the two
  // perpendicular ones wherever the alley points.
  c.approach.num_headings = 8;
  c.occupancy.layer = PlanningLayersConfig{}.drive_layer;
  return c;
}

OccupancyConfig HarvestPlannerConfig::defaultReachOccupancy() {
  OccupancyConfig c;
  c.layer = PlanningLayersConfig{}.arm_layer;
  c.unknown_is_obstacle = false;
  return c;
}

void HarvestPlannerConfig::visitFields(FieldVisitor& v) {
  v.field("build_layers", build_layers);
  v.nested("layers", layers);
  v.nested("planner", planner);
  v.nested("reach_occupancy", reach_occupancy);
  v.field("check_manoeuvre", check_manoeuvre);
  v.nested("grab_check", grab_check);
}

void HarvestPlannerConfig::validate() const {
  layers.validate();
  planner.validate();
  reach_occupancy.validate();
  grab_check.validate();
}

namespace {

std::int64_t clearCells(mapping::GridMap& map, const std::string& layer, const Polygon2& footprint_in_map) {
  footprint_in_map.validate("HarvestPlanner.clearFootprint footprint");
  Eigen::Vector2d lo, hi;
  footprint_in_map.boundingBox(lo, hi);
  const mapping::CellIndex a = map.indexUnchecked(lo), b = map.indexUnchecked(hi);
  mapping::Layer& cells = map.get(layer);
  std::int64_t cleared = 0;
  for (int y = std::max(0, a.y()); y <= std::min(map.cellsY() - 1, b.y()); ++y)
    for (int x = std::max(0, a.x()); x <= std::min(map.cellsX() - 1, b.x()); ++x) {
      if (!footprint_in_map.contains(map.position(mapping::CellIndex(x, y)))) continue;
      float& v = cells(y, x);
      if (std::isnan(v) || v != 0.0f) {
        v = 0.0f;
        ++cleared;
      }
    }
  return cleared;
}

}  // namespace

HarvestPlanner::HarvestPlanner(const machine::MachineModel& model, const mapping::GridMap& map,
                               const HarvestPlannerConfig& config)
    : model_(model), config_(config) {
  model_.validate();
  config_.validate();
  mapping::GridMap prepared;
  const mapping::GridMap* source = &map;
  if (config_.build_layers) {
    prepared = map;
    addPlanningLayers(prepared, {}, config_.layers);
    source = &prepared;
  }
  const std::string& drive = config_.planner.occupancy.layer;
  require(source->has(drive), "HarvestPlanner: the map has no layer '" + drive +
                                  "' (planner.occupancy.layer; build_layers adds 'drive_occupancy')");
  drive_map_ = source->emptyLike();
  drive_map_.add(drive, source->get(drive));
  drive_checker_ = std::make_unique<FootprintChecker>(drive_map_, config_.planner.occupancy);
  planner_ = std::make_unique<BasePlanner>(model_, config_.planner);
  if (source->has(config_.reach_occupancy.layer)) {
    reach_checker_ = std::make_shared<const FootprintChecker>(*source, config_.reach_occupancy);
    planner_->approachPoseGenerator().setReachabilityChecker(reach_checker_);
  }
  if (config_.check_manoeuvre && source->has(config_.layers.stem_layer)) {
    // The cabin turn and the arm extension against the neighbours' trunks, so that a pose
    // whose manoeuvre hits one is never driven to. The terrain is left to the 2-D slab.
    grab_checker_ = std::make_shared<const GrabManoeuvreChecker>(
        model_, trunksFromStemLayer(*source, config_.layers.stem_layer), nullptr, config_.grab_check);
    planner_->approachPoseGenerator().setGrabChecker(grab_checker_);
  }
}

HarvestPlanner::~HarvestPlanner() = default;

PlanResult HarvestPlanner::plan(const Pose2& start, const Eigen::Vector2d& tree,
                                std::optional<double> reference_yaw_rad) const {
  return planner_->plan(*drive_checker_, start, tree, reference_yaw_rad);
}

PlanResult HarvestPlanner::plan(const Pose2& start, const Eigen::Vector2d& tree, const BasePlannerConfig& planner,
                                std::optional<double> reference_yaw_rad) const {
  BasePlanner other(model_, planner);
  other.approachPoseGenerator() = planner_->approachPoseGenerator();
  return other.plan(*drive_checker_, start, tree, reference_yaw_rad);
}

MissionPlan HarvestPlanner::planMission(const Pose2& start, const std::vector<Eigen::Vector2d>& trees,
                                        const MissionPlannerConfig& config) const {
  MissionPlanner mp(model_, config);
  // The same approach-pose tests as the legs the machine drives (arm layer, grab check).
  mp.approachPoseGenerator() = planner_->approachPoseGenerator();
  return mp.plan(*drive_checker_, start, trees);
}

std::int64_t HarvestPlanner::clearFootprint(const Polygon2& footprint_in_map) {
  const std::int64_t cleared = clearCells(drive_map_, config_.planner.occupancy.layer, footprint_in_map);
  if (cleared > 0) drive_checker_ = std::make_unique<FootprintChecker>(drive_map_, config_.planner.occupancy);
  return cleared;
}

std::size_t HarvestPlanner::trunkCount() const { return grab_checker_ ? grab_checker_->trunkCount() : 0; }

}  // namespace sylva::planning
