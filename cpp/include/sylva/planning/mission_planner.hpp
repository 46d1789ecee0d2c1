#pragma once
// Visiting order of the trees of a mission (the paper's future work, Sec. 8.1): the
// operator's order, or the order minimising the total driven path, with costs from
// planned path lengths (exact Held-Karp for small missions, else nearest neighbour +
// 2-opt). Trees without a feasible approach pose (or unreachable) are skipped with a reason.
#include <Eigen/Core>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/planning/base_planner.hpp"

namespace sylva::planning {

/// Parameters of the visiting order: the order rule, the solver and the planners of the
/// cost matrix and of the legs.
struct MissionPlannerConfig {
  /// "operator": the given order; "optimized": minimise the total path.
  std::string order = "optimized";
  /// Held-Karp (exact, O(2^n n^2)) up to this many trees, nearest neighbour + 2-opt above.
  int exact_max_trees = 12;
  /// Time budget of each planning call filling the cost matrix (the final legs use
  /// planner.time_budget_s; a tree the cost planner cannot reach from the start gets one
  /// more try with `planner` before it is skipped).
  double cost_time_budget_s = 0.5;
  /// Planner for the cost matrix ("rrtconnect": fast first solutions + shortcutting).
  std::string cost_planner = "rrtconnect";
  BasePlannerConfig planner;  ///< the planner of the final legs (and the retry of a tree the cost planner missed)

  /// The fields for YAML and the CLI, by their C++ names (planner nested).
  void visitFields(FieldVisitor& v) {
    v.field("order", order);
    v.field("exact_max_trees", exact_max_trees);
    v.field("cost_time_budget_s", cost_time_budget_s);
    v.field("cost_planner", cost_planner);
    v.nested("planner", planner);
  }
  /// Throws InvalidArgument, naming the field, for an unknown order or cost planner,
  /// exact_max_trees outside [0, 16], a cost budget that is not > 0 or an invalid planner.
  void validate() const;
};

/// A tree of the input the plan does not visit, and why.
struct SkippedTree {
  std::size_t index = 0;  ///< into the input list
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  ///< the tree (map frame, m)
  std::string reason;     ///< why it was skipped (no approach pose, no path, ...)
};

/// The visiting order of a mission's trees and the planned leg to each (map frame, metres).
struct MissionPlan {
  std::vector<std::size_t> order;   ///< indices into the input list, visited in this order
  std::vector<PlanResult> legs;     ///< one per visited tree, leg k ends at tree order[k]
  std::vector<SkippedTree> skipped;  ///< the trees not visited, in input order
  std::string method;               ///< "operator", "exact" or "nearest_neighbour+2opt"
  double total_length_m = 0.0;      ///< sum of the legs' d_final
  /// Cost-matrix estimates of the total for the operator's order and the chosen order
  /// (infinite if a leg of that order had no path).
  double estimated_operator_length_m = std::numeric_limits<double>::infinity();
  double estimated_length_m = std::numeric_limits<double>::infinity();  ///< of the chosen order, as above
  double time_s = 0.0;  ///< wall time of plan() (s)
};

/// Orders a mission's trees (the operator's order or the shortest total path) and plans
/// the legs from the start pose through them.
class MissionPlanner {
 public:
  /// Throws InvalidArgument for an invalid model or config (the message names the field).
  MissionPlanner(const machine::MachineModel& model, const MissionPlannerConfig& config = {});

  /// Plans the mission from `start` (map frame) over the trees (map frame, m) on the
  /// checker's obstacles. Trees without an approach pose or a path are skipped, with the
  /// reason. Throws InvalidArgument for a non-finite tree position.
  MissionPlan plan(const FootprintChecker& checker, const Pose2& start, const std::vector<Eigen::Vector2d>& trees) const;
  /// The same on a map, through a checker of config().planner.occupancy (InvalidArgument
  /// when the map lacks that layer).
  MissionPlan plan(const mapping::GridMap& map, const Pose2& start, const std::vector<Eigen::Vector2d>& trees) const;

  /// Best open tour from node 0 over cost matrix rows/cols 1..n (cost[i][j]: i -> j);
  /// returns the visiting order of nodes 1..n (as 0-based tree indices). Exact up to
  /// exact_max_trees, heuristic above; `method` is set accordingly.
  std::vector<std::size_t> solveOrder(const std::vector<std::vector<double>>& cost, std::string& method) const;
  /// Cost of visiting `order` (0-based tree indices) starting at node 0.
  static double orderCost(const std::vector<std::vector<double>>& cost, const std::vector<std::size_t>& order);

  /// The approach-pose tests of every planning call (cost matrix and legs): set its grab and
  /// reachability checkers and heuristics as on a BasePlanner, or assign the generator of
  /// the planner that will drive the legs, so the order and the drive agree on which poses
  /// exist. Its config is used as is (normally config().planner.approach).
  ApproachPoseGenerator& approachPoseGenerator() { return approach_; }
  /// The approach-pose tests of every planning call.
  const ApproachPoseGenerator& approachPoseGenerator() const { return approach_; }
  /// The contact checker of every planning call (BasePlanner::setContactChecker): a start
  /// inside the drive layer's margin is driven out of it first, for the cost matrix as for
  /// the legs. Null (the default): such a start gives no tree.
  void setContactChecker(std::shared_ptr<const FootprintChecker> checker) { contact_checker_ = std::move(checker); }
  /// The body check of every planning call (BasePlanner::setBodyCheck); null: none.
  void setBodyCheck(std::shared_ptr<const DriveBodyCheck> check) { body_check_ = std::move(check); }
  /// The configuration (validated).
  const MissionPlannerConfig& config() const { return config_; }

 private:
  machine::MachineModel model_;
  MissionPlannerConfig config_;
  ApproachPoseGenerator approach_;
  std::shared_ptr<const FootprintChecker> contact_checker_;
  std::shared_ptr<const DriveBodyCheck> body_check_;
};

}  // namespace sylva::planning
