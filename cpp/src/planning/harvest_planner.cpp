#include "sylva/planning/harvest_planner.hpp"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/core/text_format.hpp"
#include "sylva/mapping/occupancy.hpp"
#include "sylva/mapping/traversability.hpp"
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
  v.nested("approach_swings", approach_swings);
  v.nested("drive_body", drive_body);
}

void HarvestPlannerConfig::validate() const {
  layers.validate();
  planner.validate();
  reach_occupancy.validate();
  grab_check.validate();
  approach_swings.validate();
  drive_body.validate();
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

/// The obstacles the chassis must never come nearer to along the escape from a start inside
/// the drive layer's margin (BasePlanner::setContactChecker). The drive layer grows every
/// obstacle twice: the traversability's step filter marks the ground around it out to its
/// windows (its first window, then the patch of its second, whose count of steep cells
/// makes the mark), and the stem cells are grown by drive_stem_margin_m. Here:
/// - the occupancy the step filter made is eroded by its patch (a cell stays an obstacle
///   when every cell within patchRadiusAt of it is one, or unknown, or off the map). The
///   patch is the reach every such obstacle has in full: a cell of the first window's ring
///   about an obstacle counts in the patch of every cell within the patch radius, while
///   the outer ring of the two windows together is marked only where enough steep cells
///   fall in the patch, so eroding by both would erase a small rock. A trunk keeps a core
///   about a cell wider than itself, a rock or a second trunk beside a stem stays;
/// - the occupancy the step filter did not make is kept as it is: unknown cells, the
///   mapper's walls, an operator's correction (a cell whose traversability is not the one
///   its slope, step and roughness give) and every cell whose step height alone would not
///   make it an obstacle (a slope, or a low score for another reason);
/// - the stem cells are added grown only by the least margin that keeps a trunk out of a
///   footprint under the checker's cell-centre test: half a cell (the trunk past its cells'
///   centres) plus half a cell diagonal (a footprint edge past the centres it avoids),
///   never more than the drive margin. The detected stem may be off the true trunk; the
///   trunk's eroded occupancy stays either way.
/// Null when the map has no occupancy layer.
std::shared_ptr<const FootprintChecker> buildContactChecker(const mapping::GridMap& source,
                                                            const HarvestPlannerConfig& config) {
  const PlanningLayersConfig& layers = config.layers;
  if (!source.has(layers.occupancy_layer)) return nullptr;
  const OccupancyConfig& rule = config.planner.occupancy;
  const mapping::Layer& occupancy = source.get(layers.occupancy_layer);
  const mapping::Layer* traversability =
      source.has(mapping::layers::kTraversability) ? &source.get(mapping::layers::kTraversability) : nullptr;
  const std::string wall_layer = mapping::OccupancyConfig{}.obstacle_layer;
  const mapping::Layer* wall = source.has(wall_layer) ? &source.get(wall_layer) : nullptr;
  auto layer = [&](const char* name) { return source.has(name) ? &source.get(name) : nullptr; };
  const mapping::Layer* slope = layer(mapping::layers::kSlope);
  const mapping::Layer* step = layer(mapping::layers::kStepHeight);
  const mapping::Layer* roughness = layer(mapping::layers::kRoughness);
  const mapping::TraversabilityConfig& tc = layers.traversability;
  const double weight_sum = tc.weight_slope + tc.weight_step + tc.weight_roughness;
  const double obstacle_below = mapping::OccupancyConfig{}.obstacle_below;
  auto score = [](double value, double critical) { return std::clamp(1.0 - value / critical, 0.0, 1.0); };
  // Whether the cell is an obstacle of the step filter's making: its traversability is the
  // one its own slope, step and roughness give (no correction wrote it), and its step alone,
  // with the best slope and roughness, would make it an obstacle.
  auto byStep = [&](int ix, int iy) {
    if (traversability == nullptr || slope == nullptr || step == nullptr || roughness == nullptr) return false;
    if (std::isnan(occupancy(iy, ix)) || (wall != nullptr && (*wall)(iy, ix) >= 0.5f)) return false;
    const double t = (*traversability)(iy, ix), sl = (*slope)(iy, ix), st = (*step)(iy, ix), ro = (*roughness)(iy, ix);
    if (!std::isfinite(t) || !std::isfinite(sl) || !std::isfinite(st) || !std::isfinite(ro)) return false;
    const double step_score = tc.weight_step * score(st, tc.critical_step_m);
    const double own = (tc.weight_slope * score(sl, tc.critical_slope_deg * M_PI / 180.0) + step_score +
                        tc.weight_roughness * score(ro, tc.critical_roughness_m)) /
                       weight_sum;
    if (std::abs(own - t) > 1e-3) return false;
    return (tc.weight_slope + step_score + tc.weight_roughness) / weight_sum < obstacle_below;
  };
  const int nx = source.cellsX(), ny = source.cellsY();
  auto blocked = [&](int ix, int iy) {
    if (ix < 0 || iy < 0 || ix >= nx || iy >= ny) return true;
    const float v = occupancy(iy, ix);
    return std::isnan(v) ? rule.unknown_is_obstacle : static_cast<double>(v) >= rule.obstacle_threshold;
  };
  const double res = source.resolution();
  const double patch_m = layers.traversability.patchRadiusAt(res);
  const int reach = static_cast<int>(std::floor(patch_m / res + 1e-9));
  std::vector<std::pair<int, int>> patch;
  for (int dy = -reach; dy <= reach; ++dy)
    for (int dx = -reach; dx <= reach; ++dx)
      if ((dx * dx + dy * dy) * res * res <= patch_m * patch_m * (1.0 + 1e-9)) patch.emplace_back(dx, dy);

  mapping::GridMap contact = source.emptyLike();
  mapping::Layer& kept = contact.add("contact_ground", 0.0f);
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      if (!blocked(ix, iy)) continue;
      bool keep = true;
      if (byStep(ix, iy)) {
        for (const auto& [dx, dy] : patch) {
          if (!blocked(ix + dx, iy + dy)) {
            keep = false;
            break;
          }
        }
      }
      if (keep) kept(iy, ix) = 1.0f;
    }
  OccupancyConfig contact_rule = rule;
  contact_rule.layer = "contact_ground";
  contact_rule.obstacle_threshold = 0.5;
  if (source.has(layers.stem_layer)) {
    contact.add(layers.stem_layer, source.get(layers.stem_layer));
    mapping::StemObstacleConfig grow;
    grow.occupancy_layer = "contact_ground";
    grow.stem_layer = layers.stem_layer;
    grow.output_layer = "contact_occupancy";
    grow.dilation_m = std::min(layers.drive_stem_margin_m, res * (0.5 + M_SQRT1_2));
    mapping::addStemObstacles(contact, grow);
    contact_rule.layer = grow.output_layer;
  }
  return std::make_shared<const FootprintChecker>(contact, contact_rule);
}

}  // namespace

HarvestPlanner::HarvestPlanner(const machine::MachineModel& model, const mapping::GridMap& map,
                               const HarvestPlannerConfig& config, const machine::HeapKinematics& kinematics)
    : model_(model), config_(config) {
  model_.validate();
  config_.validate();
  // One retracted arm, for a model and kinematics built in code as for the machine file's
  // (whose loaders run the same check): the footprint every start and path is planned with
  // holds it, and the swing check swings it, not a copy of another.
  machine::requireRetractedArmInFootprint(model_, kinematics, "HarvestPlanner");
  const machine::ArmJoints r = kinematics.retractPose();
  const ApproachSwingConfig& s = config_.approach_swings;
  constexpr double kSame = 1e-9;  // the same numbers (copies of the kinematics'), as ArmPlanner holds them
  require(std::abs(s.arm_boom_rad - r.boom_rad) <= kSame && std::abs(s.arm_dipper_rad - r.dipper_rad) <= kSame &&
              std::abs(s.arm_telescope_m - r.telescope_m) <= kSame,
          format("HarvestPlannerConfig.approach_swings: the arm its swings are checked with (arm_boom_rad %.4f, "
                 "arm_dipper_rad %.4f, arm_telescope_m %.4f) is not the kinematics' retracted arm "
                 "(kinematics.retract_boom_rad %.4f, retract_dipper_rad %.4f, retract_telescope_m %.4f), the arm "
                 "the mission swings and scans with; set the retract pose in the machine file's kinematics "
                 "(HarvestMissionConfig::harvestPlanner copies it)",
                 s.arm_boom_rad, s.arm_dipper_rad, s.arm_telescope_m, r.boom_rad, r.dipper_rad, r.telescope_m));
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
  contact_checker_ = buildContactChecker(*source, config_);
  planner_->setContactChecker(contact_checker_);
  if (source->has(config_.reach_occupancy.layer)) {
    reach_checker_ = std::make_shared<const FootprintChecker>(*source, config_.reach_occupancy);
    planner_->approachPoseGenerator().setReachabilityChecker(reach_checker_);
  }
  if (config_.check_manoeuvre && source->has(config_.layers.stem_layer)) {
    // The cabin turn and the arm extension against the neighbours' trunks, so that a pose
    // whose manoeuvre hits one is never driven to. The terrain is left to the 2-D slab.
    std::vector<Trunk> trunks = trunksFromStemLayer(*source, config_.layers.stem_layer);
    if (config_.drive_body.check) {
      // The cabin and the retracted arm lean with the chassis out of the path footprint.
      body_check_ = std::make_shared<const DriveBodyCheck>(trunks, kinematics, *source,
                                                           config_.approach_swings.elevation_layer, config_.drive_body);
      planner_->setBodyCheck(body_check_);
    }
    grab_checker_ = std::make_shared<const GrabManoeuvreChecker>(model_, std::move(trunks), nullptr, config_.grab_check);
    planner_->approachPoseGenerator().setGrabChecker(grab_checker_);
    if (config_.approach_swings.check) {
      // The swings the mission checks where it stops, at the roll and pitch the map's ground
      // gives the base there: the planar estimate above passes poses whose every scan
      // station's swing meets a neighbour.
      swing_check_ = std::make_shared<const ApproachSwingCheck>(grab_checker_, kinematics, *source,
                                                                config_.approach_swings);
      planner_->approachPoseGenerator().setSwingCheck(swing_check_);
    }
  }
}

HarvestPlanner::~HarvestPlanner() = default;

PlanResult HarvestPlanner::plan(const Pose2& start, const Eigen::Vector2d& tree,
                                std::optional<double> reference_yaw_rad) const {
  return planner_->plan(*drive_checker_, start, tree, reference_yaw_rad);
}

PlanResult HarvestPlanner::plan(const Pose2& start, const Eigen::Vector2d& tree, std::optional<double> reference_yaw_rad,
                                const std::vector<Eigen::Vector2d>& excluded_positions, double excluded_radius_m) const {
  require(std::isfinite(excluded_radius_m) && excluded_radius_m >= 0.0,
          "HarvestPlanner.plan: the exclusion radius must be finite and >= 0");
  if (excluded_positions.empty()) return plan(start, tree, reference_yaw_rad);
  BasePlanner other(model_, config_.planner);
  other.approachPoseGenerator() = planner_->approachPoseGenerator();
  other.approachPoseGenerator().setExcludedPositions(excluded_positions, excluded_radius_m);
  other.setContactChecker(contact_checker_);
  other.setBodyCheck(body_check_);
  return other.plan(*drive_checker_, start, tree, reference_yaw_rad);
}

PlanResult HarvestPlanner::plan(const Pose2& start, const Eigen::Vector2d& tree, const BasePlannerConfig& planner,
                                std::optional<double> reference_yaw_rad) const {
  BasePlanner other(model_, planner);
  other.approachPoseGenerator() = planner_->approachPoseGenerator();
  other.setContactChecker(contact_checker_);
  other.setBodyCheck(body_check_);
  return other.plan(*drive_checker_, start, tree, reference_yaw_rad);
}

MissionPlan HarvestPlanner::planMission(const Pose2& start, const std::vector<Eigen::Vector2d>& trees,
                                        const MissionPlannerConfig& config) const {
  MissionPlanner mp(model_, config);
  // The same approach-pose tests as the legs the machine drives (arm layer, grab check).
  mp.approachPoseGenerator() = planner_->approachPoseGenerator();
  mp.setContactChecker(contact_checker_);
  mp.setBodyCheck(body_check_);
  return mp.plan(*drive_checker_, start, trees);
}

std::int64_t HarvestPlanner::clearFootprint(const Polygon2& footprint_in_map) {
  const std::int64_t cleared = clearCells(drive_map_, config_.planner.occupancy.layer, footprint_in_map);
  if (cleared > 0) drive_checker_ = std::make_unique<FootprintChecker>(drive_map_, config_.planner.occupancy);
  return cleared;
}

std::size_t HarvestPlanner::trunkCount() const { return grab_checker_ ? grab_checker_->trunkCount() : 0; }

}  // namespace sylva::planning
