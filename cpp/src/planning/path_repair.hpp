#pragma once
// Internal: the local repair of a found path against a test its search left out (the drive's
// upper-body test, BasePlanner::setBodyCheck). Each stretch of the path that fails the test
// is replaced by a hybrid A* path, with the test in every check, between poses of the path
// before and after it. Not a public header: it speaks OMPL types.
#include <ompl/base/SpaceInformation.h>

#include <cstddef>
#include <functional>
#include <vector>

#include "hybrid_astar.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/planning/footprint_checker.hpp"

namespace sylva::planning::detail {

struct PathRepairParams {
  /// The lattice search between two anchors; its improve_expansions caps the expansions of one
  /// repair (a stretch it cannot mend within them is left to the caller's whole search).
  HybridAStarParams search;
  /// The anchors lie at least this far (m) along the path before and after a failing motion:
  /// the length a car-like base needs to step aside and back (about its turning radius).
  double anchor_length_m = 8.0;
  /// A repair may cost (length plus cusp costs, as the search counts) at most this factor
  /// times the stretch it replaces plus detour_m: what stays local; a passage the test closes
  /// takes a longer way round, which is the whole search's to find.
  double detour_factor = 1.5;
  double detour_m = 4.0;
  /// At most this many stretches are replaced in one path.
  int max_repairs = 4;
};

struct PathRepairOutcome {
  bool valid = false;          ///< every motion of the returned waypoints passes `si`
  int repairs = 0;             ///< stretches replaced
  std::size_t expansions = 0;  ///< lattice expansions the repairs took
};

/// Tests every motion of `waypoints` (consecutive poses joined by their Reeds-Shepp curves,
/// the first and the last valid in `si`) with `si`'s motion validator and replaces each failing
/// stretch in place: from the last valid waypoint at least anchor_length_m before it to the
/// first valid one at least that far after it, by hybridAStar in `si` (the footprint
/// `checker` and `shape` for its cost-to-go), bounded as PathRepairParams says. `valid` false:
/// a stretch could not be mended (`waypoints` then holds what was done so far), or `stop`.
PathRepairOutcome repairPath(const ompl::base::SpaceInformationPtr& si, const FootprintChecker& checker,
                             const FootprintShape& shape, double turning_radius_m, std::vector<Pose2>& waypoints,
                             const PathRepairParams& params, const std::function<bool()>& stop);

}  // namespace sylva::planning::detail
