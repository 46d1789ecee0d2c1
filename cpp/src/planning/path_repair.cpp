#include "path_repair.hpp"

#include <ompl/base/ScopedState.h>

#include <algorithm>

#include "rs_motion.hpp"
#include "sylva/core/error.hpp"

namespace sylva::planning::detail {

namespace ob = ompl::base;

PathRepairOutcome repairPath(const ob::SpaceInformationPtr& si, const FootprintChecker& checker,
                             const FootprintShape& shape, double turning_radius_m, std::vector<Pose2>& waypoints,
                             const PathRepairParams& params, const std::function<bool()>& stop) {
  PathRepairOutcome out;
  const auto* space = dynamic_cast<const RsSpace*>(si->getStateSpace().get());
  require(space != nullptr, "repairPath: the state space must be the planner's Reeds-Shepp space");
  ob::ScopedState<> a(si->getStateSpace()), b(si->getStateSpace());
  const auto motionFree = [&](const Pose2& p, const Pose2& q) {
    setSe2State(p, a.get());
    setSe2State(q, b.get());
    return si->checkMotion(a.get(), b.get());
  };
  const auto poseFree = [&](const Pose2& p) {
    setSe2State(p, a.get());
    return si->isValid(a.get());
  };
  const auto length = [&](const Pose2& p, const Pose2& q) {
    setSe2State(p, a.get());
    setSe2State(q, b.get());
    return si->distance(a.get(), b.get());
  };
  // The stretch's cost as the lattice counts it: length plus switch_cost_m per cusp.
  const auto cost = [&](std::size_t from, std::size_t to) {
    std::vector<ob::State*> owned;
    for (std::size_t k = from; k <= to; ++k) {
      owned.push_back(space->allocState());
      setSe2State(waypoints[k], owned.back());
    }
    double c = 0.0;
    for (std::size_t k = from; k < to; ++k) c += length(waypoints[k], waypoints[k + 1]);
    const std::vector<const ob::State*> states(owned.begin(), owned.end());
    c += params.search.switch_cost_m * pathCusps(*space, states);
    for (ob::State* s : owned) space->freeState(s);
    return c;
  };

  std::size_t i = 0;
  while (i + 1 < waypoints.size()) {
    if (motionFree(waypoints[i], waypoints[i + 1])) {
      ++i;
      continue;
    }
    if (out.repairs >= params.max_repairs || stop()) return out;
    // The anchors: far enough along the path for the base to step aside and back, and valid
    // themselves (the first and the last waypoint are).
    std::size_t from = i;
    for (double along = 0.0; from > 0 && along < params.anchor_length_m; --from)
      along += length(waypoints[from - 1], waypoints[from]);
    while (from > 0 && !poseFree(waypoints[from])) --from;
    std::size_t to = i + 1;
    for (double along = 0.0; to + 1 < waypoints.size() && along < params.anchor_length_m; ++to)
      along += length(waypoints[to], waypoints[to + 1]);
    while (to + 1 < waypoints.size() && !poseFree(waypoints[to])) ++to;

    HybridAStarParams search = params.search;
    search.cost_bound = params.detour_factor * cost(from, to) + params.detour_m;
    // The first path within the bound mends the stretch: stop there (the bounded search would
    // otherwise go on looking for a cheaper one).
    const HybridAStarOutcome mended =
        hybridAStar(si, checker, shape, turning_radius_m, waypoints[from], {waypoints[to]}, search, stop,
                    [](const std::vector<Pose2>&) { return false; });
    out.expansions += mended.expansions;
    if (!mended.found) return out;
    std::vector<Pose2> next(waypoints.begin(), waypoints.begin() + static_cast<std::ptrdiff_t>(from));
    next.insert(next.end(), mended.poses.begin(), mended.poses.end());
    next.insert(next.end(), waypoints.begin() + static_cast<std::ptrdiff_t>(to) + 1, waypoints.end());
    i = from + mended.poses.size() - 1;  // the motions up to the anchor after the stretch passed the search's checks
    waypoints = std::move(next);
    ++out.repairs;
  }
  out.valid = true;
  return out;
}

}  // namespace sylva::planning::detail
