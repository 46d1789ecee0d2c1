#pragma once
// Target selection as the paper's operator made it: of the candidate trees (an inventory, the
// stand detection, or the trees an operator clicked, in the order of preference), the
// first `count` the machine can reach from its start: the tree is not a snag (unless snags
// are kept), passes the DBH rule, stands far enough from the trees already chosen, and an
// approach pose and a path to it exist within a generous planning budget
// (planning::HarvestPlanner, the mission's own planning problem). Reeds-Shepp paths can be
// driven both ways, so every tree reachable from the start is reachable from every other
// chosen one through the start: the order of the visits is free. The CLI (`sylva demo`), the evaluations and the operator console call this one
// function (Python: sylva.mission.select_reachable_targets).
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/machine/machine_model.hpp"
#include "sylva/mapping/grid_map.hpp"
#include "sylva/mission/tree_list.hpp"
#include "sylva/planning/base_planner.hpp"
#include "sylva/planning/harvest_planner.hpp"
#include "sylva/planning/start_pose.hpp"

namespace sylva::mission {

/// Parameters of the selection of reachable target trees: how many, the DBH rule, the
/// spacing, snags, and the reachability check's planner.
struct TargetSelectionConfig {
  std::size_t count = 5;           ///< trees wanted (the demo's five)
  /// DBH rule (a tree without a known DBH passes only an unrestricted rule: 0 and infinity).
  double min_dbh_m = 0.0;
  double max_dbh_m = std::numeric_limits<double>::infinity();  ///< upper bound of the DBH rule (m)
  /// A chosen tree keeps this distance to the others (the demo's rule): each approach pose lies
  /// at one of the approach distances from its tree (the mission's planner,
  /// planning::HarvestPlannerConfig::defaultPlanner, has none below this spacing), so two trees
  /// this far apart still get separate approach poses.
  double min_spacing_m = 4.0;
  /// Whether snags (TargetTree::snag: standing dead stems broken off with no crown, as the
  /// stand detection marks them) are candidates. Off by default, as a harvest operator leaves
  /// them: a snag holds little sound timber, its decayed broken top can come down on the
  /// machine when the gripper closes on the stem, and standing dead wood is commonly left in
  /// the stand as habitat. On: snags are candidates like live trees (e.g. an operator clearing
  /// hazard trees).
  bool keep_snags = false;
  /// The reachability check: "a generous budget". Hybrid A* (resolution-complete: it proves
  /// "no path" by exhausting its lattice) with twice the paper's 5 s.
  std::string planner = "hybrid_astar";
  double time_budget_s = 10.0;  ///< budget of each reachability check (s, on the planner's clock)
  /// The check from the start stops at the first path: existence is the question. Off: it is
  /// the full plan of the planner's config with this planner and budget
  /// (CandidateVerdict::plan), so a caller that plans the selected trees from the start with
  /// that planner takes the selection's plans instead of planning each tree again (`sylva
  /// plan --trees`). The checks from the placement poses stop at the first path either way.
  bool first_solution_only = true;
  /// Stop after checking this many candidates for reachability (0 = no limit): a console
  /// answering a click bounds its wait.
  std::size_t max_checks = 0;
  planning::StartPoseConfig start;  ///< the start pose's check

  /// The fields for YAML and the CLI, by their C++ names (start nested).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument, naming the field, for a count of 0, a DBH rule that is negative
  /// or inverted, a negative spacing, an unknown planner or bad budget, or an invalid start check.
  void validate() const;
};

/// What the selection found for one candidate.
struct CandidateVerdict {
  TargetTree tree;  ///< the candidate
  /// "selected"; "snag" (a snag, TargetSelectionConfig::keep_snags off), "dbh_outside_rule",
  /// "too_close" (to a chosen tree), "unreachable"
  /// (no approach pose, no path from the start, or none from one of its placement poses,
  /// planning::placementPoses: `detail` says which, naming the pose), "not_checked" (count
  /// reached, max_checks used up, or the start is invalid).
  std::string verdict;
  std::string detail;  ///< the reason in words (e.g. the planner's message)
  planning::PlanStatus plan_status = planning::PlanStatus::NoPath;  ///< when checked
  double path_length_m = std::numeric_limits<double>::quiet_NaN();  ///< when reachable
  Pose2 approach_pose;                                               ///< when reachable
  double check_time_s = 0.0;                                         ///< wall time of its check
  /// The check's plan from the start (when checked; the full plan without
  /// TargetSelectionConfig::first_solution_only).
  planning::PlanResult plan;
  /// Whether the verdict is "selected".
  bool selected() const { return verdict == "selected"; }
};

/// The outcome of a target selection: the trees chosen and a verdict for every candidate.
struct TargetSelection {
  std::vector<TargetTree> selected;         ///< in the candidates' order
  std::vector<CandidateVerdict> candidates;  ///< every candidate, in the input order
  std::size_t requested = 0;                 ///< trees wanted (TargetSelectionConfig::count)
  planning::StartPoseCheck start;            ///< the start pose's verdict
  std::size_t checked = 0;                   ///< reachability checks run
  /// One sentence for the operator: "5 of 5 trees selected" or what fell short and why.
  std::string message;
  double time_s = 0.0;                       ///< wall time of the selection (s)
  /// Whether as many trees were selected as requested.
  bool complete() const { return selected.size() >= requested; }
};

/// Selects on `planner` (whose map carries the planning layers) from `start`.
TargetSelection selectReachableTargets(const planning::HarvestPlanner& planner, const Pose2& start,
                                       const std::vector<TargetTree>& candidates,
                                       const TargetSelectionConfig& config = {});
/// The same on `map` (building the planning layers as the mission does), with the HEAP
/// model and kinematics unless others are given (the machine file's two parts: the swing
/// check moves `kinematics`' arm).
TargetSelection selectReachableTargets(const mapping::GridMap& map, const Pose2& start,
                                       const std::vector<TargetTree>& candidates,
                                       const TargetSelectionConfig& config = {},
                                       const planning::HarvestPlannerConfig& planning = {},
                                       const machine::MachineModel& model = {},
                                       const machine::HeapKinematics& kinematics = machine::HeapKinematics());

}  // namespace sylva::mission
