#pragma once
// Internal: hybrid A* over SE(2) with Reeds-Shepp motion primitives and analytic
// Reeds-Shepp expansions to a set of goal poses (Dolgov et al., "Path planning for
// autonomous vehicles in unknown semi-structured environments", IJRR 2010), used by
// BasePlanner as planner "hybrid_astar". Not a public header: it speaks OMPL types.
#include <ompl/base/SpaceInformation.h>

#include <algorithm>
#include <cstddef>
#include <functional>
#include <limits>
#include <utility>
#include <vector>

#include "sylva/core/pose.hpp"
#include "sylva/planning/footprint_checker.hpp"

namespace sylva::planning::detail {

struct HybridAStarParams {
  double cell_m = 0.5;          ///< xy cell of the search lattice and of the heuristic grid
  int headings = 72;            ///< heading bins (5 deg)
  double step_m = 0.75;         ///< arc length of one motion primitive (> cell diagonal)
  double reverse_factor = 1.0;  ///< cost factor of backward driving (HEAP drives both ways)
  double switch_cost_m = 2.0;   ///< extra cost of a change of driving direction (a cusp)
  double shot_radius_m = 12.0;  ///< try analytic shots at every expansion this close to a goal
  int shot_every = 10;          ///< otherwise at every shot_every-th expansion
  int shot_goals = 3;           ///< goals of the lowest cost (what the lattice charges) tried per analytic shot
  double heuristic_weight = 1.0;  ///< f = g + w h (weighted A*: w > 1 trades length for speed)
  /// After the first solution, keep searching for a cheaper one (anytime): until the best
  /// open node's g + h reaches the best solution's cost, the budget ends, or this many
  /// extra expansions (at least; also as many as the first solution took) were spent.
  /// 0 = return the first solution.
  std::size_t improve_expansions = 0;
  /// Cost of a solution found elsewhere (e.g. BasePlanner's direct Reeds-Shepp shot to a
  /// farther candidate): only cheaper solutions are searched for, as in the improvement
  /// phase (nodes and shots with g + h >= the bound are pruned), for at most
  /// improve_expansions expansions; `found` stays false if none is cheaper.
  double cost_bound = std::numeric_limits<double>::infinity();
  /// Once the search has spent this many expansions, build the heading- and footprint-aware
  /// coarse cost-to-go (heading_cost_to_go.hpp) and order the open nodes by
  /// g + w max(2-D, coarse) from then on (pruning stays on g + 2-D: the coarse one is a
  /// guide, not a lower bound); 0 = never. A search that needs fewer, and a bounded one
  /// (finite cost_bound), is unchanged.
  std::size_t heading_cost_after = 0;
};

struct HybridAStarOutcome {
  bool found = false;
  /// True when the open list ran empty: no path exists at the lattice's resolution.
  bool exhausted = false;
  std::vector<Pose2> poses;  ///< start, lattice nodes, goal (consecutive poses joined by RS arcs)
  std::size_t goal_index = 0;
  std::size_t expansions = 0;
  /// The first solution found (equal to `poses` without improvement) and its search cost
  /// (driven length + cusp costs along the lattice, + the final shot's length).
  std::vector<Pose2> first_poses;
  double first_cost = 0.0;
  double cost = 0.0;  ///< search cost of `poses`
  std::size_t improvements = 0;  ///< solutions found after the first that were cheaper
  std::size_t heading_cost_states = 0;  ///< coarse states the heading-aware cost-to-go settled (0: not built)
  std::size_t first_expansions = 0;     ///< expansions when the first solution was found
  bool stopped_at_first = false;        ///< on_first_solution ended the search at the first solution
};

/// The goals in increasing order of a cheap lower bound of the length of any curve of
/// curvature at most 1 / rho from a pose to them, produced one at a time (a heap: O(n) to
/// build, O(log n) a goal), so a scan that stops after a few goals sorts no more. The bound
/// is max(straight line, rho |heading change|): a curve is never shorter than the line, and
/// turning by an angle takes at least rho times it of arc. The candidates around a tree share
/// a few positions and differ in heading, so the distance alone ties them all, and a scan
/// for the cheapest curves computed the Reeds-Shepp curve to nearly every one.
class GoalsByBound {
 public:
  /// `goals` must outlive the object; `rho` is the minimum turning radius (m).
  GoalsByBound(const std::vector<Pose2>& goals, double rho) : goals_(goals), rho_(rho) { heap_.reserve(goals.size()); }
  /// The bounds from `p` (no order yet); returns the Euclidean distance to the nearest goal.
  double reset(const Pose2& p);
  /// Orders the goals of the last reset() for top() / pop().
  void order() { std::make_heap(heap_.begin(), heap_.end(), std::greater<>()); }
  /// Whether every goal of the last order() was produced.
  bool empty() const { return heap_.empty(); }
  /// The goal of the lowest bound not produced yet: (bound in metres, index).
  const std::pair<double, std::size_t>& top() const { return heap_.front(); }
  /// Drops top().
  void pop() {
    std::pop_heap(heap_.begin(), heap_.end(), std::greater<>());
    heap_.pop_back();
  }

 private:
  const std::vector<Pose2>& goals_;
  double rho_;
  std::vector<std::pair<double, std::size_t>> heap_;
};

/// Searches from `start` to any of `goals` (all valid). Motions are validated with
/// `si->checkMotion` on the Reeds-Shepp space of `si`, so the returned pose sequence,
/// interpolated along Reeds-Shepp paths, is exactly what was checked. `shape` is the path
/// footprint (for the obstacle-aware 2-D heuristic); `stop` ends the search (budget);
/// `on_first_solution` is called once with the first solution's poses when it is found
/// (t_init); false ends the search there (`stopped_at_first`).
HybridAStarOutcome hybridAStar(const ompl::base::SpaceInformationPtr& si, const FootprintChecker& checker,
                               const FootprintShape& shape, double turning_radius_m, const Pose2& start,
                               const std::vector<Pose2>& goals, const HybridAStarParams& params,
                               const std::function<bool()>& stop,
                               const std::function<bool(const std::vector<Pose2>&)>& on_first_solution = {});

}  // namespace sylva::planning::detail
