#pragma once
// Internal: the way out for a start inside the drive layer's safety margin. A machine that
// stopped a few centimetres off its planned pose (tracking error after a drive, a push by a
// grab) can stand with its footprint over cells of the margin the drive layer grows around
// each trunk, while the trunk itself is clear. Every path from such a start fails the drive
// layer's check at its first pose, so no plan exists, though the machine could simply drive
// out. The escape is that drive: short arcs at the turning radius, forward and backward,
// along which the footprint never touches a real obstacle (the contact layer: the obstacles
// without the margin) and its clearance to them never drops below the start's, so that no
// pose of it is nearer an obstacle than the machine already stands, until a pose whose
// footprint the drive layer accepts. The normal search starts from there.
#include <cstddef>
#include <vector>

#include "sylva/core/pose.hpp"
#include "sylva/planning/base_planner.hpp"
#include "sylva/planning/footprint_checker.hpp"

namespace sylva::planning::detail {

/// How the escape searches (metres).
struct StartEscapeParams {
  double max_length_m = 3.0;  ///< longest escape driven (BasePlannerConfig::start_escape_max_m)
  double step_m = 0.3;        ///< arc length of one escape primitive
  double dense_step_m = 0.1;  ///< spacing of the returned poses (the plan's interpolation step)
  double check_step_m = 0.05; ///< spacing of the footprint checks along a primitive
  double cusp_cost_m = 2.0;   ///< extra cost of a change of driving direction
};

/// The escape found, or why none was.
struct StartEscape {
  bool found = false;
  /// The start's footprint is free of the contact layer's obstacles (else no escape is tried).
  bool start_contact_free = false;
  /// Clearance (m) of the start's footprint to the contact layer's obstacle cell centres
  /// (FootprintChecker::footprintClearance): the bound every pose of the escape keeps to.
  double start_clearance_m = 0.0;
  std::vector<PathSegment> segments;  ///< dense, split at cusps, from the start to `end`
  Pose2 end;                          ///< the first pose the drive layer accepts
  double length_m = 0.0;              ///< driven length of the escape
  std::size_t expansions = 0;         ///< escape nodes expanded
};

/// The cheapest escape (length + cusp costs; Dijkstra over the primitives) from `start`,
/// whose footprint `shape` the drive checker refuses. Every pose checked (each check_step_m
/// along each primitive, the returned dense poses among them) lies inside the map and keeps
/// a clearance to the obstacles of `contact` of at least the start's (which is > 0: a start
/// whose footprint covers a contact obstacle has no escape); the end is free on `drive`.
/// `rho`: the turning radius (m).
StartEscape findStartEscape(const FootprintChecker& drive, const FootprintChecker& contact, const FootprintShape& shape,
                            double rho, const Pose2& start, const StartEscapeParams& params);

/// The start's path followed by `rest` (a path from the escape's end): segments of one
/// direction across the junction are merged, otherwise the junction is a cusp.
std::vector<PathSegment> joinSegments(std::vector<PathSegment> first, const std::vector<PathSegment>& rest);

}  // namespace sylva::planning::detail
