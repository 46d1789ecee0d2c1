#include "sylva/planning/base_planner.hpp"

#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/goals/GoalStates.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/ReedsSheppStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/planners/informedtrees/BITstar.h>
#include <ompl/geometric/planners/rrt/InformedRRTstar.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>

#include "sylva/core/cpu_clock.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"
#include "hybrid_astar.hpp"
#include "path_repair.hpp"
#include "rs_motion.hpp"
#include "start_escape.hpp"

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace sylva::planning {

const char* toString(PlanStatus status) {
  switch (status) {
    case PlanStatus::Success: return "success";
    case PlanStatus::NoApproachPose: return "no_approach_pose";
    case PlanStatus::NoPath: return "no_path";
    case PlanStatus::InvalidStart: return "invalid_start";
  }
  return "unknown";
}

std::vector<Pose2> PlanResult::densePath() const {
  std::vector<Pose2> out;
  for (const PathSegment& s : path) {
    for (std::size_t i = 0; i < s.poses.size(); ++i) {
      if (i == 0 && !out.empty()) {
        const Pose2& b = out.back();
        if (std::hypot(b.x - s.poses[0].x, b.y - s.poses[0].y) < 1e-9) continue;
      }
      out.push_back(s.poses[i]);
    }
  }
  return out;
}

double pathLength(const std::vector<Pose2>& poses) {
  double length = 0.0;
  for (std::size_t i = 1; i < poses.size(); ++i) length += std::hypot(poses[i].x - poses[i - 1].x, poses[i].y - poses[i - 1].y);
  return length;
}

void BasePlannerConfig::validate() const {
  require(planner == "rrtstar" || planner == "rrtconnect" || planner == "informed_rrtstar" || planner == "bitstar" ||
              planner == "rrtconnect_rrtstar" || planner == "hybrid_astar",
          "BasePlannerConfig.planner must be one of rrtstar, rrtconnect, informed_rrtstar, bitstar, rrtconnect_rrtstar, "
          "hybrid_astar (got '" + planner + "')");
  require(std::isfinite(time_budget_s) && time_budget_s > 0.0, "BasePlannerConfig.time_budget_s must be > 0");
  require(time_budget_clock == "cpu" || time_budget_clock == "wall",
          "BasePlannerConfig.time_budget_clock must be 'cpu' or 'wall' (got '" + time_budget_clock + "')");
  require(std::isfinite(wall_time_limit_s) && wall_time_limit_s >= 0.0,
          "BasePlannerConfig.wall_time_limit_s must be >= 0 (0 = no cap)");
  require(std::isfinite(stop_cost_ratio) && (stop_cost_ratio == 0.0 || stop_cost_ratio >= 1.0),
          "BasePlannerConfig.stop_cost_ratio must be 0 (off) or >= 1");
  require(std::isfinite(interpolation_step_m) && interpolation_step_m > 0.0,
          "BasePlannerConfig.interpolation_step_m must be > 0");
  require(std::isfinite(collision_check_step_m) && collision_check_step_m >= 0.0,
          "BasePlannerConfig.collision_check_step_m must be >= 0");
  require(std::isfinite(range_m) && range_m >= 0.0, "BasePlannerConfig.range_m must be >= 0");
  require(std::isfinite(goal_bias) && goal_bias >= 0.0 && goal_bias <= 1.0,
          "BasePlannerConfig.goal_bias must be in [0, 1]");
  require(std::isfinite(lattice_cell_m) && lattice_cell_m > 0.0, "BasePlannerConfig.lattice_cell_m must be > 0");
  require(lattice_headings >= 8 && lattice_headings <= 720, "BasePlannerConfig.lattice_headings must be in [8, 720]");
  require(std::isfinite(cusp_cost_m) && cusp_cost_m >= 0.0, "BasePlannerConfig.cusp_cost_m must be >= 0");
  require(std::isfinite(lattice_heuristic_weight) && lattice_heuristic_weight >= 1.0,
          "BasePlannerConfig.lattice_heuristic_weight must be >= 1");
  require(lattice_improve_expansions >= 0, "BasePlannerConfig.lattice_improve_expansions must be >= 0 (0 = off)");
  require(std::isfinite(start_escape_max_m) && start_escape_max_m >= 0.0,
          "BasePlannerConfig.start_escape_max_m must be >= 0 (0 = off)");
  require(std::isfinite(start_escape_step_m) && start_escape_step_m > 0.0,
          "BasePlannerConfig.start_escape_step_m must be > 0");
  require(lattice_heading_cost_after >= 0, "BasePlannerConfig.lattice_heading_cost_after must be >= 0 (0 = off)");
  require(body_repair_expansions >= 1, "BasePlannerConfig.body_repair_expansions must be >= 1");
  require(seed >= 0 && seed <= std::int64_t{0xffffffff}, "BasePlannerConfig.seed must be in [0, 2^32)");
  approach.validate();
  occupancy.validate();
}

namespace {

Pose2 toPose(const ob::State* s) { return detail::se2Pose(s); }
void fromPose(const Pose2& p, ob::State* s) { detail::setSe2State(p, s); }

/// GoalStates whose distance uses a Euclidean pre-filter: with hundreds of candidates the
/// Reeds-Shepp distance to every goal on every iteration would dominate RRT*'s time. The
/// value only matters near zero (goal satisfaction) and for approximate solutions.
class CandidateGoals : public ob::GoalStates {
 public:
  explicit CandidateGoals(const ob::SpaceInformationPtr& si) : ob::GoalStates(si) {}
  double distanceGoal(const ob::State* st) const override {
    const auto* s = st->as<ob::SE2StateSpace::StateType>();
    double best = std::numeric_limits<double>::infinity();
    std::size_t best_i = 0;
    for (std::size_t i = 0; i < states_.size(); ++i) {
      const auto* g = states_[i]->as<ob::SE2StateSpace::StateType>();
      const double d = std::hypot(g->getX() - s->getX(), g->getY() - s->getY());
      if (d < best) {
        best = d;
        best_i = i;
      }
    }
    if (states_.empty()) return best;
    if (best < 1e-6) return si_->distance(st, states_[best_i]);
    return best;
  }
};

/// The planning budget's clock: CPU time of the thread that plans (OMPL's planners used
/// here run on the calling thread) or wall time, with an optional wall-time cap. The
/// termination conditions built from it are evaluated by OMPL on the planning thread, and
/// the CPU stopwatch reads that thread's clock id, so it is right from any thread.
class BudgetClock {
 public:
  BudgetClock(bool cpu, double wall_cap_s) : cpu_(cpu), wall_cap_s_(wall_cap_s) {}
  double elapsed() const { return cpu_ ? cpu_watch_.elapsedSeconds() : wall_watch_.elapsedSeconds(); }
  double wallSeconds() const { return wall_watch_.elapsedSeconds(); }
  double cpuSeconds() const { return cpu_watch_.elapsedSeconds(); }
  bool reached(double deadline_s) const {
    if (elapsed() >= deadline_s) return true;
    return cpu_ && wall_cap_s_ > 0.0 && wall_watch_.elapsedSeconds() >= wall_cap_s_;
  }
  /// True once `deadline_s` (on this clock, from its start) is reached.
  ob::PlannerTerminationCondition until(double deadline_s) const {
    return ob::PlannerTerminationCondition([this, deadline_s]() { return reached(deadline_s); });
  }

 private:
  bool cpu_;
  double wall_cap_s_;
  Stopwatch wall_watch_;
  ThreadCpuStopwatch cpu_watch_;
};

/// Cells (map resolution) 8-connected to the start's cell through cells whose clearance
/// allows the footprint's inscribed disc: a free pose at base q keeps every obstacle centre
/// at least r_in - |c| from q (c the circle centre in the base frame), and the checker's
/// clearance is exact up to s = res/sqrt(2), so every cell a valid path's base passes has
/// clearance >= r_in - |c| - s. Returns for each goal whether its cell was reached.
std::vector<bool> discReachable(const FootprintChecker& checker, const FootprintShape& shape, const Pose2& start,
                                const std::vector<Pose2>& goals) {
  const int nx = checker.cellsX();
  const int ny = checker.cellsY();
  const double res = checker.resolution();
  const double need = shape.inscribed_radius_m - shape.centre.norm() - res * M_SQRT1_2 - 1e-9;
  const Eigen::Vector2d origin = checker.minCorner();
  auto cellOf = [&](double x, double y, int& ix, int& iy) {
    ix = static_cast<int>(std::floor((x - origin.x()) / res));
    iy = static_cast<int>(std::floor((y - origin.y()) / res));
    return ix >= 0 && iy >= 0 && ix < nx && iy < ny;
  };
  auto idx = [nx](int ix, int iy) { return static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix); };
  std::vector<std::uint8_t> seen(static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny), 0);
  std::vector<bool> out(goals.size(), false);
  int sx = 0, sy = 0;
  if (!cellOf(start.x, start.y, sx, sy)) return out;
  std::vector<std::size_t> stack{idx(sx, sy)};
  seen[stack.back()] = 1;
  while (!stack.empty()) {
    const std::size_t i = stack.back();
    stack.pop_back();
    const int ix = static_cast<int>(i % static_cast<std::size_t>(nx));
    const int iy = static_cast<int>(i / static_cast<std::size_t>(nx));
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int jx = ix + dx, jy = iy + dy;
        if (jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
        const std::size_t j = idx(jx, jy);
        if (seen[j]) continue;
        seen[j] = 1;
        const Eigen::Vector2d p = origin + res * Eigen::Vector2d(jx + 0.5, jy + 0.5);
        if (checker.clearance(p) >= need) stack.push_back(j);
        else seen[j] = 2;  // blocked (visited, not expanded)
      }
    }
  }
  for (std::size_t g = 0; g < goals.size(); ++g) {
    int gx = 0, gy = 0;
    out[g] = cellOf(goals[g].x, goals[g].y, gx, gy) && seen[idx(gx, gy)] == 1;
  }
  return out;
}

std::mutex& seedMutex() {
  static std::mutex m;
  return m;
}

void setOmplSeed(std::int64_t seed) {
  if (seed <= 0) return;
  std::lock_guard<std::mutex> lock(seedMutex());
  const auto level = ompl::msg::getLogLevel();
  ompl::msg::setLogLevel(ompl::msg::LOG_NONE);  // OMPL complains if RNGs already exist; the reseed still applies.
  ompl::RNG::setSeed(static_cast<std::uint_fast32_t>(seed));
  ompl::msg::setLogLevel(level);
}

/// A length for a message: centimetres, no trailing digits.
std::string metres(double m) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  os << m;
  return os.str();
}

/// The plan `rest` from an escape's end with the escape prepended (path, lengths, times).
PlanResult afterEscape(const detail::StartEscape& escape, PlanResult rest, const Pose2& start,
                       double escape_cpu_s, const Stopwatch& watch) {
  rest.start_escape_m = escape.length_m;
  // The escape ran before the planning stage: its CPU counts in both planning times.
  rest.t_init_cpu_s += escape_cpu_s;
  rest.t_plan_cpu_s += escape_cpu_s;
  if (!rest.success()) {
    rest.message = "after a " + metres(escape.length_m) + " m drive out of the drive layer's margin around the start: " +
                   rest.message;
  } else {
    rest.path = detail::joinSegments(escape.segments, rest.path);
    rest.d_init_m += escape.length_m;
    rest.d_final_m += escape.length_m;
    rest.d_lb_m = std::hypot(rest.approach_pose.x - start.x, rest.approach_pose.y - start.y);
  }
  rest.t_total_s = watch.elapsedSeconds();
  return rest;
}

}  // namespace

BasePlanner::BasePlanner(const machine::MachineModel& model, const BasePlannerConfig& config)
    : model_(model), config_(config), generator_(model, config.approach) {
  config_.validate();
  path_shape_ = FootprintShape(model_.pathFootprint());
  if (ompl::msg::getLogLevel() < ompl::msg::LOG_WARN) ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
}

bool BasePlanner::isPoseFree(const FootprintChecker& checker, const Pose2& pose) const {
  return checker.isFree(path_shape_, pose);
}

PlanResult BasePlanner::plan(const mapping::GridMap& map, const Pose2& start, const Eigen::Vector2d& tree,
                             std::optional<double> reference_yaw_rad) const {
  const FootprintChecker checker(map, config_.occupancy);
  return plan(checker, start, tree, reference_yaw_rad);
}

PlanResult BasePlanner::plan(const FootprintChecker& checker, const Pose2& start, const Eigen::Vector2d& tree,
                             std::optional<double> reference_yaw_rad) const {
  require(tree.allFinite(), "BasePlanner.plan: tree position must be finite");
  require(!reference_yaw_rad || std::isfinite(*reference_yaw_rad), "BasePlanner.plan: reference_yaw_rad must be finite");
  // Without headings from the start the candidates do not depend on any heading.
  const bool other_heading = reference_yaw_rad && config_.approach.headings_from_start &&
                             std::abs(std::remainder(*reference_yaw_rad - start.yaw_rad, 2.0 * M_PI)) > 1e-12;
  if (!other_heading) return planAround(checker, start, tree, start.yaw_rad);
  Stopwatch watch;
  PlanResult first = planAround(checker, start, tree, *reference_yaw_rad);
  // An invalid start is invalid whatever the candidates.
  if (first.success() || first.status == PlanStatus::InvalidStart) return first;
  PlanResult second = planAround(checker, start, tree, start.yaw_rad);
  second.attempts = 2;
  second.t_approach_s += first.t_approach_s;
  second.t_init_s += first.t_plan_s;
  second.t_init_cpu_s += first.t_plan_cpu_s;
  second.t_plan_cpu_s += first.t_plan_cpu_s;
  second.t_plan_s += first.t_plan_s;
  second.body_repairs += first.body_repairs;
  second.body_searches += first.body_searches;
  second.t_total_s = watch.elapsedSeconds();
  // Proven only if the reference heading's candidates were too (or there were none).
  second.proven_unreachable =
      second.proven_unreachable && (first.proven_unreachable || first.status == PlanStatus::NoApproachPose);
  if (!second.success()) {
    second.message += "; the candidates around the reference heading (" + std::to_string(*reference_yaw_rad) +
                      " rad) first: " + toString(first.status) + ": " + first.message;
  }
  return second;
}

PlanResult BasePlanner::planAround(const FootprintChecker& checker, const Pose2& start, const Eigen::Vector2d& tree,
                                   double candidates_yaw_rad) const {
  Stopwatch watch;
  ApproachPoseResult approach = generator_.generate(checker, tree, Pose2(start.x, start.y, candidates_yaw_rad));
  const double t_approach = watch.elapsedSeconds();
  PlanResult result;
  if (approach.poses.empty()) {
    result.status = PlanStatus::NoApproachPose;
    result.message = "no feasible approach pose: of " + std::to_string(approach.num_candidates) + " candidates " +
                     std::to_string(approach.removed_unreachable) + " unreachable, " +
                     std::to_string(approach.removed_in_collision) + " in collision, " +
                     std::to_string(approach.removed_by_grab_check) + " failed the grab check, " +
                     std::to_string(approach.removed_by_swing_check) + " failed the swing check, " +
                     (approach.removed_excluded > 0
                          ? std::to_string(approach.removed_excluded) + " at excluded positions, "
                          : std::string()) +
                     std::to_string(approach.removed_by_heuristics) + " removed by heuristics";
  } else {
    result = planToPoses(checker, start, approach.poses);
    if (!result.success() && result.status != PlanStatus::InvalidStart && !approach.part_scan_poses.empty()) {
      // No path to a pose with the mission's whole scan: the poses it scans from with part
      // of its stations.
      PlanResult part = planToPoses(checker, start, approach.part_scan_poses);
      part.attempts = result.attempts + 1;
      part.t_init_s += result.t_plan_s;
      part.t_init_cpu_s += result.t_plan_cpu_s;
      part.t_plan_cpu_s += result.t_plan_cpu_s;
      part.t_plan_s += result.t_plan_s;
      part.body_repairs += result.body_repairs;
      part.body_searches += result.body_searches;
      // "Proven" only if neither set can be reached: a full-sweep set the budget ran out on
      // may still be reached with more time (MissionPlanner retries such a leg).
      part.proven_unreachable = part.proven_unreachable && result.proven_unreachable;
      if (!part.success()) {
        part.message += std::string("; to the poses with the whole scan first: ") + toString(result.status) + ": " + result.message;
      }
      result = std::move(part);
    }
  }
  result.candidates_yaw_rad = candidates_yaw_rad;
  result.t_approach_s = t_approach;
  result.approach = std::move(approach);
  result.t_total_s = watch.elapsedSeconds();
  return result;
}

PlanResult BasePlanner::planToPoses(const FootprintChecker& checker, const Pose2& start,
                                    const std::vector<Pose2>& goals) const {
  return planToPosesAllowing(checker, start, goals, nullptr);
}

PlanResult BasePlanner::planToPosesAllowing(const FootprintChecker& checker, const Pose2& start,
                                            const std::vector<Pose2>& goals,
                                            const DriveBodyCheck::Start* start_allowance) const {
  Stopwatch watch;
  PlanResult result;
  require(std::isfinite(start.x) && std::isfinite(start.y) && std::isfinite(start.yaw_rad),
          "BasePlanner.plan: start pose must be finite");
  if (!isPoseFree(checker, start)) {
    result.status = PlanStatus::InvalidStart;
    result.message = "the start pose's path footprint is in collision or leaves the map";
    if (contact_checker_ && config_.start_escape_max_m > 0.0) {
      const ThreadCpuStopwatch escape_cpu;
      detail::StartEscapeParams ep;
      ep.max_length_m = config_.start_escape_max_m;
      ep.step_m = config_.start_escape_step_m;
      ep.dense_step_m = config_.interpolation_step_m;
      ep.check_step_m = config_.collision_check_step_m > 0.0 ? config_.collision_check_step_m : 0.5 * checker.resolution();
      ep.cusp_cost_m = config_.cusp_cost_m;
      const detail::StartEscape escape =
          detail::findStartEscape(checker, *contact_checker_, path_shape_, model_.turning_radius_m, start, ep);
      // The drive out is driven like the plan: the body keeps its clearance there too, from
      // the allowance of the machine's own start.
      const DriveBodyCheck::Start escape_start = body_check_ ? body_check_->atStart(start) : DriveBodyCheck::Start{};
      bool escape_body_free = true;
      if (escape.found && body_check_)
        for (const PathSegment& seg : escape.segments)
          for (const Pose2& p : seg.poses) escape_body_free = escape_body_free && body_check_->isFree(p, &escape_start);
      if (escape.found && escape_body_free) {
        const double escape_cpu_s = escape_cpu.elapsedSeconds();
        return afterEscape(escape, planToPosesAllowing(checker, escape.end, goals, &escape_start), start, escape_cpu_s, watch);
      }
      if (escape.found) {
        result.message += "; the drive out of the drive layer's margin (" + metres(escape.length_m) +
                          " m) brings the cabin or the arm nearer to a trunk than drive_body.clearance_m";
        result.t_total_s = watch.elapsedSeconds();
        return result;
      }
      result.message += escape.start_contact_free
                            ? "; it is clear of the obstacles themselves (" + metres(escape.start_clearance_m) +
                                  " m), but no drive of up to " + metres(config_.start_escape_max_m) +
                                  " m leaves the drive layer's margin without coming nearer to them"
                            : "; it touches the obstacles themselves, not only the drive layer's margin";
    }
    result.t_total_s = watch.elapsedSeconds();
    return result;
  }
  // The upper body's test (setBodyCheck), with what the start allows: a trunk the body is
  // nearer to than the clearance where the machine stands must not come nearer. The lattice
  // search tests the body against the trunks in body_among only, none at first; its first
  // solution and its path are tested against every trunk, a path that fails is mended where it
  // fails (detail::repairPath), and one that cannot be mended so has the search run again with
  // the trunks it failed against added; the kBodySearches-th search again tests every trunk.
  // The body against every trunk in every test of the search about doubled the CPU of the
  // mission's longest plans (past 1 s a tree): the search went round poses it refused far from
  // the path it then found, and paid the body's test at every pose it tried.
  const DriveBodyCheck::Start body_start =
      start_allowance != nullptr ? *start_allowance
                                 : (body_check_ ? body_check_->atStart(start) : DriveBodyCheck::Start{});
  std::vector<std::size_t> body_among;
  // The body against every trunk. OMPL's planners test it in every check: an optimizing one
  // spends the whole budget, leaving none for a mending or a search again.
  bool body_all = config_.planner != "hybrid_astar";
  const auto free = [this, &checker, &body_start, &body_among, &body_all](const Pose2& p) {
    return isPoseFree(checker, p) &&
           (!body_check_ || body_check_->isFree(p, &body_start, body_all ? nullptr : &body_among));
  };
  std::vector<Pose2> valid_goals;
  std::size_t body_refused = 0;
  for (const Pose2& g : goals) {
    if (!isPoseFree(checker, g)) continue;
    if (body_check_ && !body_check_->isFree(g, &body_start)) {
      ++body_refused;
      continue;
    }
    valid_goals.push_back(g);
  }
  if (valid_goals.empty()) {
    result.status = PlanStatus::NoPath;
    result.message = body_refused == 0
                         ? "no goal pose has a collision-free path footprint"
                         : "no goal pose has a collision-free path footprint and the cabin and arm clear of the "
                           "trunks on the ground's tilt (" + std::to_string(body_refused) + " refused by the body check)";
    result.t_total_s = watch.elapsedSeconds();
    return result;
  }
  if (config_.reachability_check) {
    const std::vector<bool> reach = discReachable(checker, path_shape_, start, valid_goals);
    if (std::none_of(reach.begin(), reach.end(), [](bool b) { return b; })) {
      result.status = PlanStatus::NoPath;
      result.proven_unreachable = true;
      result.message = "no path to any of " + std::to_string(valid_goals.size()) +
                       " approach poses: not even the footprint's inscribed disc gets from the start to one "
                       "(a passage narrower than the machine)";
      result.t_total_s = watch.elapsedSeconds();
      return result;
    }
  }

  setOmplSeed(config_.seed);
  const double rho = model_.turning_radius_m;
  auto space = std::make_shared<detail::RsSpace>(rho);
  ob::RealVectorBounds bounds(2);
  bounds.setLow(0, checker.minCorner().x());
  bounds.setLow(1, checker.minCorner().y());
  bounds.setHigh(0, checker.maxCorner().x());
  bounds.setHigh(1, checker.maxCorner().y());
  space->setBounds(bounds);
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker([&free](const ob::State* s) { return free(toPose(s)); });
  const double step = config_.collision_check_step_m > 0.0 ? config_.collision_check_step_m : 0.5 * checker.resolution();
  si->setStateValidityCheckingResolution(std::min(1.0, step / space->getMaximumExtent()));
  // Motions are checked at the dense path's samples (and `step` between them), so the
  // returned dense path consists of checked poses only.
  const double ds = config_.interpolation_step_m;
  const int subdivision = detail::checkSubdivision(ds, step);
  si->setMotionValidator(std::make_shared<detail::RsMotionValidator>(si, space, ds, subdivision));
  si->setup();

  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  ob::ScopedState<> s0(space);
  fromPose(start, s0.get());
  pdef->addStartState(s0);
  auto goal = std::make_shared<CandidateGoals>(si);
  for (const Pose2& g : valid_goals) {
    ob::ScopedState<> gs(space);
    fromPose(g, gs.get());
    goal->addState(gs);
  }
  pdef->setGoal(goal);
  pdef->setOptimizationObjective(std::make_shared<ob::PathLengthOptimizationObjective>(si));

  // Lower bound of every path's length: the obstacle-free Reeds-Shepp distance to the
  // nearest goal. The goals in increasing Reeds-Shepp distance also order the direct shots.
  const double budget = config_.time_budget_s;
  const BudgetClock budget_clock(config_.time_budget_clock == "cpu", config_.wall_time_limit_s);
  std::vector<std::pair<double, unsigned int>> by_rs;  // OMPL indexes goal states by unsigned int
  by_rs.reserve(goal->getStateCount());
  for (unsigned int i = 0; i < static_cast<unsigned int>(goal->getStateCount()); ++i) {
    by_rs.emplace_back(si->distance(s0.get(), goal->getState(i)), i);
  }
  std::sort(by_rs.begin(), by_rs.end());
  result.d_rs_lb_m = by_rs.front().first;
  result.d_ratio_floor = std::numeric_limits<double>::infinity();
  for (const auto& [d, i] : by_rs) {
    const Pose2 g = toPose(goal->getState(i));
    const double e = std::hypot(g.x - start.x, g.y - start.y);
    if (e > 1e-9) result.d_ratio_floor = std::min(result.d_ratio_floor, d / e);
  }
  if (!std::isfinite(result.d_ratio_floor)) result.d_ratio_floor = 1.0;  // every goal at the start

  og::PathGeometric path(si);
  bool have_path = false;
  // Whether the poses (consecutive ones joined by their curves) keep the body clear of every
  // trunk; true without a body check or when the search already tests every trunk.
  const auto bodyFree = [&](const std::vector<Pose2>& poses) {
    if (!body_check_ || body_all) return true;
    body_all = true;
    ob::ScopedState<> a(space), b(space);
    bool ok = true;
    for (std::size_t i = 0; ok && i + 1 < poses.size(); ++i) {
      fromPose(poses[i], a.get());
      fromPose(poses[i + 1], b.get());
      ok = si->checkMotion(a.get(), b.get());
    }
    body_all = false;
    return ok;
  };
  // What a failed search again owes to the body (the footprint's own search found a path).
  const auto bodyNote = [&result]() {
    return result.body_searches == 0
               ? std::string()
               : "; searched again (" + std::to_string(result.body_searches) +
                     " times) because the footprint's paths brought the cabin or the arm nearer to a trunk than "
                     "drive_body.clearance_m on the ground's tilt";
  };
  constexpr int kBodySearches = 3;
  for (int search = 0;; ++search) {  // again with more trunks when the body fails the path
    pdef->clearSolutionPaths();
    path.clear();
    have_path = false;
    result.direct_connection = false;
    if (config_.direct_connection) {
      // The first collision-free direct curve in this order is optimal to its goal and no
      // later candidate can be reached by a shorter path (each is at least its obstacle-free
      // distance); only a detour to an earlier, directly blocked candidate could be shorter.
      for (const auto& [d, i] : by_rs) {
        (void)d;
        if (si->checkMotion(s0.get(), goal->getState(i))) {
          path.append(s0.get());
          path.append(goal->getState(i));
          have_path = true;
          result.direct_connection = true;
          break;
        }
        if (budget_clock.reached(budget)) break;
      }
      if (have_path) {
        result.t_init_s = budget_clock.wallSeconds();
        result.t_init_cpu_s = budget_clock.cpuSeconds();
        result.d_init_m = path.length();
      }
    }
    // A first path the body fails is mended or searched again below, not improved.
    bool first_body_fails = false;

    detail::HybridAStarParams hp;
    hp.cell_m = config_.lattice_cell_m;
    hp.headings = config_.lattice_headings;
    // One primitive leaves its cell (1.5 cells of arc) and turns about one heading bin.
    hp.step_m = std::max(1.5 * hp.cell_m, 0.5 * checker.resolution());
    hp.switch_cost_m = config_.cusp_cost_m;
    hp.heuristic_weight = config_.lattice_heuristic_weight;
    // A search again for the body keeps its first solution: the plans that need one are the
    // long ones whose first search and mending already spent the most CPU.
    hp.improve_expansions = config_.stop_at_first_solution || search > 0
                                ? 0
                                : static_cast<std::size_t>(config_.lattice_improve_expansions);
    hp.heading_cost_after = static_cast<std::size_t>(config_.lattice_heading_cost_after);
    auto toPath = [&](const std::vector<Pose2>& poses) {
      og::PathGeometric p(si);
      ob::ScopedState<> st(space);
      for (const Pose2& q : poses) {
        fromPose(q, st.get());
        p.append(st.get());
      }
      return p;
    };
    // The lattice's cost of a path: its length plus cusp_cost_m per change of driving
    // direction. OMPL's shortcutting minimises length alone, and the shortest Reeds-Shepp
    // curve between two poses a little beside each other backs and fills; each cusp is a stop
    // and a short segment, what the follower tracks worst. Every choice between paths below
    // (shortcut or not, the direct curve or the lattice's, the first solution or the
    // improved one) is made on this cost, as the search makes its own.
    auto costOf = [&](const og::PathGeometric& p) {
      std::vector<const ob::State*> states;
      for (std::size_t i = 0; i < p.getStateCount(); ++i) states.push_back(p.getState(static_cast<unsigned int>(i)));
      return p.length() + config_.cusp_cost_m * detail::pathCusps(*space, states);
    };
    auto shortcut = [&](const og::PathGeometric& in) {
      if (!config_.simplify_path) return in;
      og::PathGeometric out(in);
      og::PathSimplifier simplifier(si, pdef->getGoal());
      const double simplify_s = std::min(0.2, 0.1 * budget + 0.02);
      simplifier.simplify(out, budget_clock.until(budget_clock.elapsed() + simplify_s));
      // OMPL's B-spline smoothing can leave a motion that touches an obstacle ("may slightly
      // touch on an invalid region"): keep the shortcut only if every motion is still free,
      // and only if it is no dearer than the lattice path in length and cusps.
      bool valid = goal->isSatisfied(out.getStates().back()) && out.length() <= in.length() && costOf(out) <= costOf(in);
      for (std::size_t i = 0; valid && i + 1 < out.getStateCount(); ++i) {
        valid = si->checkMotion(out.getState(static_cast<unsigned int>(i)), out.getState(static_cast<unsigned int>(i + 1)));
      }
      return valid ? out : in;
    };

    if (have_path && !bodyFree({toPose(path.getState(0)), toPose(path.getState(1))})) first_body_fails = true;
    if (have_path && !first_body_fails && config_.improve_direct_connection && config_.planner == "hybrid_astar" &&
        hp.improve_expansions > 0 && path.length() > result.d_rs_lb_m + 1e-6) {
      // The direct curve went to a later candidate (the nearer ones' curves are blocked): it is
      // optimal to its goal only, and a detour to a nearer candidate can be cheaper (before:
      // unstructured 0.05, 11 of 50 targets, e.g. 23.5 m where 15.0 m existed). The lattice
      // search looks for a cheaper path, bounded by the curve's cost (pruning every node
      // with g + h >= it); t_init / d_init stay the direct curve's. A direct curve to the
      // nearest candidate is kept even with cusps: searching for one with fewer made the
      // planning eval's unstructured clearing 600 times slower (1 ms to 0.67 s a plan) for
      // paths 7 % longer.
      detail::HybridAStarParams bounded = hp;
      bounded.cost_bound = costOf(path);
      const detail::HybridAStarOutcome better = detail::hybridAStar(
          si, checker, path_shape_, rho, start, valid_goals, bounded,
          [&budget_clock, budget]() { return budget_clock.reached(budget); });
      if (better.found) {
        const og::PathGeometric improved = shortcut(toPath(better.poses));
        if (costOf(improved) < costOf(path) - 1e-9) {
          path = improved;
          result.direct_connection = false;
        }
      }
    }

    if (!have_path && config_.planner == "hybrid_astar") {
      double t_first = -1.0, t_first_cpu = -1.0;
      const detail::HybridAStarOutcome found = detail::hybridAStar(
          si, checker, path_shape_, rho, start, valid_goals, hp, [&budget_clock, budget]() { return budget_clock.reached(budget); },
          [&](const std::vector<Pose2>& first) {
            t_first = budget_clock.wallSeconds();
            t_first_cpu = budget_clock.cpuSeconds();
            first_body_fails = !bodyFree(first);
            return !first_body_fails;
          });
      if (!found.found) {
        result.status = PlanStatus::NoPath;
        result.message = found.exhausted
                             ? "no path to any of " + std::to_string(valid_goals.size()) +
                                   " approach poses: the hybrid A* lattice is exhausted after " +
                                   std::to_string(found.expansions) + " expansions"
                             : "no path to any of " + std::to_string(valid_goals.size()) + " approach poses within " +
                                   std::to_string(budget) + " s of " + config_.time_budget_clock + " time (" +
                                   std::to_string(found.expansions) + " hybrid A* expansions)";
        result.message += bodyNote();
        result.t_init_s = budget_clock.wallSeconds();
        result.t_init_cpu_s = budget_clock.cpuSeconds();
        result.t_plan_s = budget_clock.wallSeconds();
        result.t_plan_cpu_s = budget_clock.cpuSeconds();
        result.t_total_s = watch.elapsedSeconds();
        return result;
      }
      result.t_init_s = t_first;
      result.t_init_cpu_s = t_first_cpu;
      const og::PathGeometric first_path = toPath(found.first_poses);
      result.d_init_m = first_path.length();
      path = shortcut(first_path);
      if (found.improvements > 0) {
        // The cheapest lattice solution need not be the cheapest after shortcutting: keep
        // the cheaper of the two (length and cusps, as the search counts).
        const og::PathGeometric improved = shortcut(toPath(found.poses));
        if (costOf(improved) < costOf(path)) path = improved;
      }
      have_path = true;
    }

    if (!have_path) {
      auto makePlanner = [this, &si](const std::string& name) -> ob::PlannerPtr {
        if (name == "rrtstar") {
          auto p = std::make_shared<og::RRTstar>(si);
          p->setGoalBias(config_.goal_bias);
          if (config_.range_m > 0.0) p->setRange(config_.range_m);
          return p;
        }
        if (name == "informed_rrtstar") {
          auto p = std::make_shared<og::InformedRRTstar>(si);
          p->setGoalBias(config_.goal_bias);
          if (config_.range_m > 0.0) p->setRange(config_.range_m);
          return p;
        }
        if (name == "bitstar") return std::make_shared<og::BITstar>(si);
        auto p = std::make_shared<og::RRTConnect>(si);
        if (config_.range_m > 0.0) p->setRange(config_.range_m);
        return p;
      };
      // "rrtconnect_rrtstar": the bidirectional planner finds the first solution (every
      // candidate roots the goal tree, which gets through narrow passages RRT* misses), RRT*
      // then improves on it for the rest of the budget; the shorter path is kept.
      const bool hybrid = config_.planner == "rrtconnect_rrtstar";
      const std::string first_name = hybrid ? std::string("rrtconnect") : config_.planner;
      const bool optimizing = first_name != "rrtconnect";
      ob::PlannerPtr planner = makePlanner(first_name);
      // RRT* hands its path to the problem definition only when solve() returns, but reports
      // every improvement through this callback (same thread): it gives the exact t_init and
      // d_init and lets stage 1 stop at the first solution.
      double t_first = -1.0;
      double t_first_cpu = -1.0;
      double c_first = std::numeric_limits<double>::infinity();
      pdef->setIntermediateSolutionCallback([&t_first, &t_first_cpu, &c_first, &budget_clock](
                                                const ob::Planner*, const std::vector<const ob::State*>&, const ob::Cost c) {
        if (t_first < 0.0) {
          t_first = budget_clock.wallSeconds();
          t_first_cpu = budget_clock.cpuSeconds();
          c_first = c.value();
        }
      });
      planner->setProblemDefinition(pdef);
      planner->setup();

      // Stage 1: until the first exact solution (t_init) or the budget.
      ob::PlannerStatus status = ob::PlannerStatus::TIMEOUT;
      if (!budget_clock.reached(budget)) {
        status = planner->solve(ob::plannerOrTerminationCondition(
            ob::plannerOrTerminationCondition(budget_clock.until(budget), ob::exactSolnPlannerTerminationCondition(pdef)),
            ob::PlannerTerminationCondition([&t_first]() { return t_first >= 0.0; })));
      }
      if (!pdef->hasExactSolution()) {
        result.status = PlanStatus::NoPath;
        result.message = "no path to any of " + std::to_string(valid_goals.size()) + " approach poses within " +
                         std::to_string(budget) + " s of " + config_.time_budget_clock + " time (" + status.asString() +
                         ")" + bodyNote();
        result.t_init_s = budget_clock.wallSeconds();
        result.t_init_cpu_s = budget_clock.cpuSeconds();
        result.t_plan_s = budget_clock.wallSeconds();
        result.t_plan_cpu_s = budget_clock.cpuSeconds();
        result.t_total_s = watch.elapsedSeconds();
        return result;
      }
      result.t_init_s = t_first >= 0.0 ? t_first : budget_clock.wallSeconds();
      result.t_init_cpu_s = t_first_cpu >= 0.0 ? t_first_cpu : budget_clock.cpuSeconds();
      auto solutionOf = [](const ob::ProblemDefinitionPtr& pd) {
        return std::dynamic_pointer_cast<og::PathGeometric>(pd->getSolutionPath());
      };
      result.d_init_m = std::isfinite(c_first) ? c_first : solutionOf(pdef)->length();

      // Shortcutting (OMPL PathSimplifier), keeping a path that still ends on a candidate.
      auto simplified = [&](const og::PathGeometric& in, double time_s) {
        og::PathGeometric out(in);
        if (!config_.simplify_path) return out;
        og::PathSimplifier simplifier(si, pdef->getGoal());
        simplifier.simplify(out, budget_clock.until(budget_clock.elapsed() + time_s));
        if (!goal->isSatisfied(out.getStates().back())) return og::PathGeometric(in);
        return out;
      };
      const double simplify_s = std::min(0.2, 0.1 * budget + 0.02);

      // Stage 2: improve within the rest of the budget, in short slices so the path can be
      // compared with its own goal's obstacle-free distance (stop_cost_ratio) between slices.
      const double ratio = config_.stop_cost_ratio;
      auto goodEnough = [&](const og::PathGeometric& p) {
        if (ratio <= 0.0 || p.getStateCount() < 2) return false;
        return p.length() <= ratio * si->distance(s0.get(), p.getState(static_cast<unsigned int>(p.getStateCount() - 1))) + 1e-9;
      };
      constexpr double kSlice_s = 0.1;
      auto improve = [&](const ob::PlannerPtr& pl, const ob::ProblemDefinitionPtr& pd) {
        while (true) {
          auto sol = solutionOf(pd);
          if (sol && pd->hasExactSolution() && goodEnough(*sol)) break;
          const double now = budget_clock.elapsed();
          if (budget - now <= 1e-3 || budget_clock.reached(budget)) break;
          pl->solve(budget_clock.until(std::min(now + kSlice_s, budget)));
        }
      };
      if (hybrid) {
        path = simplified(*solutionOf(pdef), simplify_s);
        if (!config_.stop_at_first_solution && !goodEnough(path) && !budget_clock.reached(budget)) {
          auto pdef2 = std::make_shared<ob::ProblemDefinition>(si);
          pdef2->addStartState(s0);
          pdef2->setGoal(goal);
          pdef2->setOptimizationObjective(pdef->getOptimizationObjective());
          ob::PlannerPtr star = makePlanner("rrtstar");
          star->setProblemDefinition(pdef2);
          star->setup();
          improve(star, pdef2);
          if (pdef2->hasExactSolution()) {
            og::PathGeometric other = simplified(*solutionOf(pdef2), simplify_s);
            if (other.length() < path.length()) path = other;
          }
        }
      } else {
        if (optimizing && !config_.stop_at_first_solution) improve(planner, pdef);
        path = simplified(*solutionOf(pdef), simplify_s);
      }
    }

    if (!body_check_ || body_all) break;
    // The found path against every trunk: every motion tested, the stretches that fail mended.
    std::vector<Pose2> waypoints;
    for (const ob::State* s : path.getStates()) waypoints.push_back(toPose(s));
    if (!first_body_fails && bodyFree(waypoints)) break;
    const std::vector<Pose2> found_path = waypoints;
    detail::PathRepairParams rp;
    rp.search = hp;
    rp.search.improve_expansions = static_cast<std::size_t>(config_.body_repair_expansions);
    rp.anchor_length_m = rho;
    body_all = true;
    const detail::PathRepairOutcome mended = detail::repairPath(si, checker, path_shape_, rho, waypoints, rp,
                                                                [&budget_clock, budget]() { return budget_clock.reached(budget); });
    result.body_repairs += mended.repairs;
    if (mended.valid) {
      path = toPath(waypoints);
      if (mended.repairs > 0) result.direct_connection = false;
      break;
    }
    // Searched again: with the trunks the found path's body failed against, or every trunk.
    ++result.body_searches;
    const std::size_t before = body_among.size();
    if (search + 1 < kBodySearches) {
      std::vector<ob::State*> found_states;
      for (const Pose2& q : found_path) {
        found_states.push_back(space->allocState());
        fromPose(q, found_states.back());
      }
      for (const PathSegment& seg : detail::denseSegments(*space, found_states, step, 1))
        for (const Pose2& q : seg.poses)
          for (std::size_t i : body_check_->refusing(q, &body_start))
            if (std::find(body_among.begin(), body_among.end(), i) == body_among.end()) body_among.push_back(i);
      for (ob::State* st : found_states) space->freeState(st);
    }
    body_all = body_among.size() == before;  // no new trunk (or the last search): every trunk
    result.body_search_all = body_all;
  }

  // Dense interpolation along each Reeds-Shepp edge, split into segments at cusps: the
  // dense samples of the motion validator (bitwise the poses it checked).
  const auto& states = path.getStates();
  const Pose2 first = toPose(states.front());
  std::vector<PathSegment> segments = detail::denseSegments(*space, states, ds, subdivision);
  if (segments.empty()) {  // start already on a goal
    PathSegment seg;
    seg.poses = {first, first};
    segments.push_back(seg);
  }
  result.path = std::move(segments);
  result.approach_pose = toPose(states.back());
  result.d_final_m = path.length();
  result.d_lb_m = std::hypot(result.approach_pose.x - start.x, result.approach_pose.y - start.y);
  // Independent verification of every returned pose (the checker is exact; motions were
  // validated at a finer step, so a failure here means a bug, reported not hidden); the body
  // against every trunk.
  body_all = true;
  for (const PathSegment& seg : result.path) {
    for (const Pose2& p : seg.poses) {
      if (!free(p)) {
        result.status = PlanStatus::NoPath;
        result.message = body_check_ ? "the interpolated path failed the dense footprint or body check"
                                     : "the interpolated path failed the dense footprint check";
        result.t_plan_s = budget_clock.wallSeconds();
        result.t_plan_cpu_s = budget_clock.cpuSeconds();
        result.t_total_s = watch.elapsedSeconds();
        return result;
      }
    }
  }
  result.status = PlanStatus::Success;
  result.message = "path to approach pose found (" + std::to_string(valid_goals.size()) + " candidate goals)";
  result.t_plan_s = budget_clock.wallSeconds();
  result.t_plan_cpu_s = budget_clock.cpuSeconds();
  result.t_total_s = watch.elapsedSeconds();
  return result;
}

}  // namespace sylva::planning
