#pragma once
// Joint approach-pose and path planning (paper Algorithm 2): candidate approach poses of
// Algorithm 1 are all offered to an OMPL planner over a Reeds-Shepp state space as goals,
// so the planner picks the attainable one. The path-planning footprint is checked exactly
// on the occupancy map. The result is densely interpolated and split at cusps.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/machine/machine_model.hpp"
#include "sylva/mapping/grid_map.hpp"
#include "sylva/planning/approach_pose_generator.hpp"
#include "sylva/planning/drive_body_check.hpp"
#include "sylva/planning/footprint_checker.hpp"

namespace sylva::planning {

/// The outcome of a base plan.
enum class PlanStatus {
  Success,         ///< path to an approach pose found
  NoApproachPose,  ///< every candidate approach pose was removed (Algorithm 1)
  NoPath,          ///< candidates exist but none was attainable within the time budget
  InvalidStart,    ///< the start pose's path footprint is in collision or off the map
};
/// "success", "no_approach_pose", "no_path" or "invalid_start".
const char* toString(PlanStatus status);

/// A piece of the path driven in one direction: +1 forward, -1 backward.
struct PathSegment {
  int direction = 1;         ///< +1 forward, -1 backward
  std::vector<Pose2> poses;  ///< base poses in the map frame, interpolation_step_m apart
};

/// A base plan: the status, the path to the chosen approach pose and its figures (times in
/// seconds, lengths in metres, poses in the map frame).
struct PlanResult {
  PlanStatus status = PlanStatus::NoPath;  ///< Success, or why there is no path
  std::string message;                     ///< what failed and what to change, when not a success
  std::vector<PathSegment> path;  ///< dense, split at cusps (cusp poses repeated)
  Pose2 approach_pose;            ///< the chosen candidate (path end)
  double t_approach_s = 0.0;      ///< approach-pose generation time
  double t_init_s = 0.0;          ///< until the first solution (planner only), wall time
  double t_total_s = 0.0;         ///< approach generation + planning + post-processing, wall time
  /// CPU time of the planning thread until the first solution (the paper's t_cpu).
  double t_init_cpu_s = 0.0;
  /// CPU time of the planning thread for the whole planning stage (direct shot, sampling,
  /// shortcutting, interpolation; not the parallel approach-pose generation).
  double t_plan_cpu_s = 0.0;
  /// Wall time of the same planning stage.
  double t_plan_s = 0.0;
  double d_init_m = 0.0;          ///< length of the first solution
  double d_final_m = 0.0;         ///< length of the returned path
  double d_lb_m = 0.0;            ///< straight-line distance start -> approach pose
  ApproachPoseResult approach;    ///< Algorithm 1's counts and the candidates offered
  /// True when the path is the direct (obstacle-free optimal) Reeds-Shepp curve to a
  /// candidate, found before any sampling (BasePlannerConfig.direct_connection).
  bool direct_connection = false;
  /// The obstacle-free Reeds-Shepp distance from the start to the nearest offered goal: a
  /// lower bound on any path's length that respects the turning radius (>= d_lb_m's kind).
  double d_rs_lb_m = 0.0;
  /// min_i RS(start, g_i) / |g_i - start| over the offered goals: no path to any of them can
  /// have d_final / d_lb below this (d_final >= RS(start, chosen) and d_lb = |chosen - start|),
  /// whatever the planner. 1 when a goal lies straight ahead or behind; above 1 when every
  /// candidate needs a turn, e.g. a random start heading next to the tree (the paper's d_lb
  /// ignores the 8.3 m turning radius).
  double d_ratio_floor = 0.0;
  /// NoPath proven before planning (BasePlannerConfig.reachability_check): not even the
  /// footprint's inscribed disc can move from the start to any candidate, so no planner and
  /// no budget could find a path. With more than one candidate set planned to (the part-scan
  /// poses after the full-sweep ones, the start heading's after the reference heading's),
  /// true only when every set was proven so (a set without candidates counts as proven).
  bool proven_unreachable = false;
  /// The heading the offered candidates' headings are spaced from
  /// (ApproachPoseConfig::headings_from_start): the start's, or the request's reference
  /// heading when its candidates gave the path.
  double candidates_yaw_rad = 0.0;
  /// Candidate sets planned to: 2 when the reference heading's candidates gave no path and
  /// those around the start's heading were planned to next (every time above then adds the
  /// first attempt's time of the same kind: its approach generation to t_approach_s, its
  /// planning stage to t_init_s / t_init_cpu_s / t_plan_s / t_plan_cpu_s, both to t_total_s).
  int attempts = 1;
  /// Length (m) of the escape the path starts with when the start's footprint lay in the
  /// drive layer's safety margin (BasePlanner::setContactChecker); 0 for a free start. The
  /// path, d_init_m, d_final_m and d_lb_m count from the start itself; d_rs_lb_m and
  /// d_ratio_floor from the escape's end.
  double start_escape_m = 0.0;
  /// With a body check (BasePlanner::setBodyCheck): the stretches of found paths that failed
  /// the body and were replanned locally (BasePlannerConfig::body_repair_expansions), also
  /// those of a path that was then searched again; summed over the candidate sets planned to.
  int body_repairs = 0;
  /// With a body check: the searches run again because a found path's body failed and could
  /// not be mended (with the trunks it failed against, then with every trunk); summed over
  /// the candidate sets planned to.
  int body_searches = 0;
  /// With a body check: true when the last search tested the body against every trunk.
  bool body_search_all = false;

  /// Whether status is Success.
  bool success() const { return status == PlanStatus::Success; }
  /// All poses of the path in order (cusp duplicates removed).
  std::vector<Pose2> densePath() const;
};

/// Parameters of the base planner: the sampling or lattice planner, its budget and the
/// post-processing, with the approach pose generation and the occupancy it plans on.
struct BasePlannerConfig {
  /// "rrtstar" (the paper), "rrtconnect" (bidirectional; every candidate roots the goal
  /// tree), "informed_rrtstar", "bitstar", "rrtconnect_rrtstar" (beyond the paper: the first
  /// solution from RRT-Connect, then RRT* improves for the rest of the budget, the shorter
  /// path is kept), "hybrid_astar" (beyond the paper, named in its outlook: a deterministic
  /// lattice search with Reeds-Shepp primitives and analytic Reeds-Shepp shots to the
  /// candidates, resolution-complete: it also proves "no path" by exhausting its lattice).
  /// All share the state space, footprint checker and post-processing.
  std::string planner = "rrtstar";
  /// Planning time budget (paper Sec. 8.2: 5 s).
  double time_budget_s = 5.0;
  /// The clock the budget is measured on: "cpu" (CPU time of the planning thread, the
  /// paper's Algorithm 2 "while t_cpu < T_max": results do not depend on the machine's
  /// load) or "wall" (elapsed time: bounds the latency on a shared machine).
  std::string time_budget_clock = "cpu";
  /// With the "cpu" clock, also stop at this wall time (beyond the paper: a safety cap on a
  /// starved machine; 0 = no cap).
  double wall_time_limit_s = 0.0;
  /// Return as soon as the first solution is found (no improvement).
  bool stop_at_first_solution = false;
  /// Stop improving once the path is within this factor of the obstacle-free Reeds-Shepp
  /// distance to its goal (beyond the paper: saves the rest of the budget; 0 disables).
  double stop_cost_ratio = 1.02;
  /// Shortcut the solution (OMPL PathSimplifier) before interpolation.
  bool simplify_path = true;
  /// Spacing of the returned dense path.
  double interpolation_step_m = 0.1;
  /// Spacing of collision checks along motions; 0 = half the map resolution.
  double collision_check_step_m = 0.0;
  /// RRT extension range; 0 = OMPL's default (a fifth of the space's extent).
  double range_m = 0.0;
  /// Probability of sampling a candidate approach pose (RRT*'s goal bias).
  double goal_bias = 0.05;
  /// Beyond the paper (hybrid A*'s "analytic expansion"): before sampling, try the direct
  /// Reeds-Shepp curve to the candidates in increasing Reeds-Shepp distance and return the
  /// first collision-free one (optimal to its goal; the global optimum when it is the
  /// nearest candidate, see docs/planning.md), skipping the sampling planner.
  bool direct_connection = true;
  /// hybrid_astar, beyond the paper: when the direct curve ends on a later candidate (the
  /// nearer candidates' curves are blocked) it is optimal to that candidate only; search the
  /// lattice for a cheaper path, bounded by the curve's length (<= lattice_improve_expansions
  /// expansions), and return the shorter (t_init / d_init stay the curve's). Unstructured
  /// 0.05: d_final/d_rs_lb median 1.146 -> 1.104; on by default (the
  /// mission evaluation runs with it: `docs/benchmarks.md#mission`).
  bool improve_direct_connection = true;
  /// hybrid_astar: xy cell of the search lattice and of its 2-D obstacle-aware heuristic
  /// (a fifth of the 2.4 m footprint width: passages narrower than the footprint plus a
  /// cell are still found).
  double lattice_cell_m = 0.5;
  /// hybrid_astar: heading bins (72 = 5 deg, about one primitive's heading change at 8.3 m).
  int lattice_headings = 72;
  /// hybrid_astar: cost of a cusp (change of driving direction) in metres of path; the
  /// returned d_final is the plain length.
  double cusp_cost_m = 2.0;
  /// hybrid_astar: weight w of the heuristic, f = g + w h (weighted A*: the first path is at
  /// most about w times the lattice optimum, found with far fewer expansions in dense
  /// stands; the shortcutting afterwards recovers most of the difference).
  double lattice_heuristic_weight = 1.0;
  /// hybrid_astar (beyond the paper, anytime): after the first solution keep searching for a
  /// cheaper one until no open node can lead to one (g + h >= best cost), the budget ends, or
  /// max(this, the expansions of the first solution) more expansions; the shorter of the two
  /// shortcut paths is returned. t_init / d_init stay those of the first solution. 0 = off.
  int lattice_improve_expansions = 4000;
  /// hybrid_astar (beyond the paper): after this many expansions the search builds a coarse
  /// cost-to-go over heading and driving direction on the path footprint (a search from the
  /// candidates towards the start driving the machine's own arcs backwards, on twice the
  /// lattice cell and 10 deg bins) and orders its open nodes by g + w max(2-D, it): a start in a pocket of
  /// trunks or facing away from candidates that all face one way costs several times the
  /// 2-D cost-to-go, which expanded every heading of the pocket. A guide, not a proven lower
  /// bound (docs/planning.md gives the measured cost of it). 1000: the table costs about as
  /// much CPU as that many expansions, and a search that needs fewer (most plans) or a
  /// bounded one (after a direct curve) is unchanged. 0 = off.
  int lattice_heading_cost_after = 1000;
  /// With a body check (BasePlanner::setBodyCheck) and hybrid_astar: the most lattice
  /// expansions the mending of one stretch of a found path that fails the body may take (a
  /// hybrid A* between poses of the path a turning radius before and after it, at most 1.5
  /// times that stretch's cost plus 4 m); a path not mended within them has the search run
  /// again with the trunks its body failed against (docs/planning.md). >= 1.
  int body_repair_expansions = 2000;
  /// Beyond the paper: before planning, a flood fill at the map resolution of the cells the
  /// base can occupy (clearance >= inscribed radius of the path footprint minus the cell
  /// slack, a necessary condition of a free pose) from the start; if no candidate's cell is
  /// reached, NoPath is returned at once (proven_unreachable) instead of after the budget.
  bool reachability_check = true;
  /// Beyond the paper: a start whose path footprint the drive layer refuses but which is
  /// clear of the contact layer (BasePlanner::setContactChecker: the obstacles without the
  /// drive layer's safety margin) is left by the cheapest drive of short arcs, forward and
  /// backward, along which the footprint's clearance to the contact obstacles never drops
  /// below the start's, up to this length; the plan continues from the first pose the drive
  /// layer accepts. 3 m: enough to slide lengthwise past a 1 m trunk and its margins with
  /// the 6.2 m chassis' corner; a machine stopped 0.1-0.2 m off its pose needs far less.
  /// 0 = off.
  double start_escape_max_m = 3.0;
  /// Arc length (m) of one escape primitive: three of the dense path's 0.1 m steps, short
  /// enough that the escape ends close to where the margin ends.
  double start_escape_step_m = 0.3;
  /// OMPL random seed for reproducible plans; 0 leaves the seed alone.
  std::int64_t seed = 0;
  ApproachPoseConfig approach;  ///< the candidate approach poses (Algorithm 1)
  OccupancyConfig occupancy;    ///< the obstacle layer and threshold plan(map, ...) builds its checker with

  /// The fields for YAML and the CLI, by their C++ names (approach and occupancy nested).
  void visitFields(FieldVisitor& v) {
    v.field("planner", planner);
    v.field("time_budget_s", time_budget_s);
    v.field("time_budget_clock", time_budget_clock);
    v.field("wall_time_limit_s", wall_time_limit_s);
    v.field("stop_at_first_solution", stop_at_first_solution);
    v.field("stop_cost_ratio", stop_cost_ratio);
    v.field("simplify_path", simplify_path);
    v.field("interpolation_step_m", interpolation_step_m);
    v.field("collision_check_step_m", collision_check_step_m);
    v.field("range_m", range_m);
    v.field("goal_bias", goal_bias);
    v.field("direct_connection", direct_connection);
    v.field("improve_direct_connection", improve_direct_connection);
    v.field("reachability_check", reachability_check);
    v.field("lattice_cell_m", lattice_cell_m);
    v.field("lattice_headings", lattice_headings);
    v.field("cusp_cost_m", cusp_cost_m);
    v.field("lattice_heuristic_weight", lattice_heuristic_weight);
    v.field("lattice_improve_expansions", lattice_improve_expansions);
    v.field("start_escape_max_m", start_escape_max_m);
    v.field("start_escape_step_m", start_escape_step_m);
    v.field("lattice_heading_cost_after", lattice_heading_cost_after);
    v.field("body_repair_expansions", body_repair_expansions);
    v.field("seed", seed);
    v.nested("approach", approach);
    v.nested("occupancy", occupancy);
  }
  /// Throws InvalidArgument, naming the field, for an unknown planner or clock, a budget,
  /// step or weight out of range, or an invalid approach or occupancy config.
  void validate() const;
};

/// Plans the base from a start pose to an approach pose of a tree (Algorithm 2) on an
/// occupancy map, or to given goal poses.
class BasePlanner {
 public:
  /// Throws InvalidArgument for an invalid config (the message names the field).
  explicit BasePlanner(const machine::MachineModel& model, const BasePlannerConfig& config = {});

  /// Plans from `start` to any attainable approach pose of the tree at `tree`.
  ///
  /// `reference_yaw_rad`: the heading the tree was found reachable from (the mission's
  /// start heading for a later tree, the heading of a tree's first candidates for its
  /// replan). The candidates' headings are spaced from the start's heading, so a machine
  /// turned by its drive gets other candidates around the tree, and in a tight stand none
  /// of those may fit or connect where the reference's did. With a reference heading other
  /// than the start's, its candidates are planned to first and those around the start's
  /// heading only if that gives no path (PlanResult::attempts, candidates_yaw_rad). The CLI,
  /// the console, the mission planner and the mission all plan a tree through this call.
  PlanResult plan(const mapping::GridMap& map, const Pose2& start, const Eigen::Vector2d& tree,
                  std::optional<double> reference_yaw_rad = std::nullopt) const;
  /// Same with a prebuilt checker (reuse it across many targets on one map).
  PlanResult plan(const FootprintChecker& checker, const Pose2& start, const Eigen::Vector2d& tree,
                  std::optional<double> reference_yaw_rad = std::nullopt) const;
  /// Plans to any of the given goal poses (no approach-pose generation).
  PlanResult planToPoses(const FootprintChecker& checker, const Pose2& start, const std::vector<Pose2>& goals) const;

  /// The obstacles without the drive layer's safety margin (HarvestPlanner::contactChecker:
  /// the occupancy with the step filter's halo eroded off and the stems grown only by what
  /// the cell-centre test needs): a start inside the margin but clear of these is driven out
  /// of the margin first, never nearer to them than it stands (BasePlannerConfig::
  /// start_escape_max_m). Null (the default): such a start is InvalidStart. The checker must
  /// cover the planning checker's extent.
  void setContactChecker(std::shared_ptr<const FootprintChecker> checker) { contact_checker_ = std::move(checker); }
  /// The contact checker (null when none is set).
  const std::shared_ptr<const FootprintChecker>& contactChecker() const { return contact_checker_; }

  /// The driving machine's upper body against the trunks (HarvestPlanner builds it from the
  /// map's stems and elevation): every pose a path or an approach pose of planToPoses()
  /// holds must keep its clearance as well as a free footprint; a trunk the body is nearer
  /// to at the start already must not come nearer (the machine stands there). Null (the
  /// default): the footprint alone.
  void setBodyCheck(std::shared_ptr<const DriveBodyCheck> check) { body_check_ = std::move(check); }
  /// The body check (null when none is set).
  const std::shared_ptr<const DriveBodyCheck>& bodyCheck() const { return body_check_; }

  /// Path-footprint validity of a pose (the footprint alone; planToPoses adds the body
  /// check, setBodyCheck).
  bool isPoseFree(const FootprintChecker& checker, const Pose2& pose) const;

  /// The approach pose generator (to add heuristics or set the grab and reachability checkers).
  ApproachPoseGenerator& approachPoseGenerator() { return generator_; }
  /// The approach pose generator.
  const ApproachPoseGenerator& approachPoseGenerator() const { return generator_; }
  /// The configuration (validated).
  const BasePlannerConfig& config() const { return config_; }
  /// The machine model the footprints come from.
  const machine::MachineModel& model() const { return model_; }
  /// The path footprint (base frame): the chassis while driving.
  const FootprintShape& pathFootprint() const { return path_shape_; }

 private:
  /// One attempt: the candidates spaced from `candidates_yaw_rad`, then the path to them.
  // planToPoses with the body check's allowance of the machine's own start (null: at `start`;
  // a plan after the drive out of a trunk's margin keeps the allowance of where it began).
  PlanResult planToPosesAllowing(const FootprintChecker& checker, const Pose2& start, const std::vector<Pose2>& goals,
                                 const DriveBodyCheck::Start* body_start) const;
  PlanResult planAround(const FootprintChecker& checker, const Pose2& start, const Eigen::Vector2d& tree,
                        double candidates_yaw_rad) const;

  machine::MachineModel model_;
  BasePlannerConfig config_;
  ApproachPoseGenerator generator_;
  FootprintShape path_shape_;
  std::shared_ptr<const FootprintChecker> contact_checker_;
  std::shared_ptr<const DriveBodyCheck> body_check_;
};

/// Length of a sequence of poses (sum of straight segments).
double pathLength(const std::vector<Pose2>& poses);

}  // namespace sylva::planning
