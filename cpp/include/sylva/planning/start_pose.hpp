#pragma once
// The operator's start pose, checked before the mission: the machine's path footprint is
// free in the drive layer, inside the map, and a path leads out of the spot (the machine is
// not boxed in by trunks and clutter). findStartPose() looks for the nearest such pose to
// a preferred one (the demo's start in each stand layout; an operator's rough click);
// standEdgePoses() gives the poses a wider search starts from when that finds nothing useful.
#include <cstdint>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/planning/harvest_planner.hpp"

namespace sylva::planning {

/// Parameters of the start pose check and search (metres, radians, seconds; poses in the map frame).
struct StartPoseConfig {
  /// "A path out": the planner finds a path from the start to a free pose this far away
  /// (any heading, on a ring around the start). 5 m is about the machine's length (6.2 m
  /// footprint, base 3.1 m from its ends): the machine can leave the spot it stands on.
  double path_out_distance_m = 5.0;
  /// A clearing about the machine's size (the paper's 10 x 10 m one in the unstructured
  /// stand, a dense stand around it) has no free pose 5 m out that the machine can reach:
  /// rings 1 m nearer, down to this distance, are goals too (the machine moves by more than
  /// its 2.4 m width; a boxed-in start reaches none of them). Whether the trees are
  /// reachable from there is the target selection's.
  double min_path_out_distance_m = 2.0;
  int path_out_directions = 16;   ///< goal positions on the ring
  int path_out_headings = 8;      ///< goal headings per position
  /// Budget of the path-out search (hybrid A*: a boxed-in start exhausts its lattice in
  /// milliseconds; an open one is left by a direct Reeds-Shepp curve).
  double time_budget_s = 2.0;
  /// findStartPose: positions on rings every search_step_m out to search_radius_m around
  /// the preferred pose, each with search_headings headings from the preferred yaw.
  double search_radius_m = 12.0;
  double search_step_m = 0.5;  ///< spacing of the search rings (m), see search_radius_m
  int search_headings = 8;     ///< headings tried per ring position, see search_radius_m
  /// findStartPose: at most this many path-out searches (each up to time_budget_s).
  int max_path_out_checks = 60;
  /// How far the machine may stand from the start when it plans its first drive (the
  /// operator's placement, the legs settling, the localization's error: 1-3 cm, up to 6 cm
  /// in the mission eval): the footprint and the path out must hold from every pose this far
  /// off too (8 directions, and the yaw +- placement_tolerance_rad), and the target
  /// selection's paths as well. In a stand about as dense as the machine is wide, a start
  /// whose only way out threads the trunks with less clearance than that is no start: the
  /// planner found its path from the exact pose and none from 5 cm beside it. 0 = the exact
  /// pose only.
  double placement_tolerance_m = 0.05;
  double placement_tolerance_rad = 0.02;  ///< see placement_tolerance_m (about 1 deg)

  /// The fields for YAML and the CLI, by their C++ names.
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument, naming the field, for a distance, budget or step that is not
  /// finite and > 0, too few directions, headings or checks, a negative search radius, or a
  /// placement tolerance outside [0, 1) m or [0, 0.5) rad.
  void validate() const;
};

/// The verdict on a start pose.
struct StartPoseCheck {
  bool ok = false;  ///< the start is valid: footprint free and inside the map, a path out
  /// "" when ok; "not_finite", "off_map", "in_collision" (obstacle cells under the path
  /// footprint), "boxed_in" (no path out).
  std::string reason;
  std::string detail;            ///< for the operator: what is wrong and what to do
  std::int64_t obstacle_cells = 0;  ///< drive-layer obstacle cells under the footprint
  /// The footprint lies inside the drive layer's margin around an obstacle but clear of the
  /// obstacle itself (HarvestPlanner::contactChecker); such a start is valid when the escape
  /// leaves the margin (escape_m), and `detail` says so.
  bool in_margin = false;
  double escape_m = 0.0;  ///< length (m) of the drive out of the margin every plan starts with (0: free start)
};

/// The poses placement_tolerance_m (8 directions) and placement_tolerance_rad (both ways)
/// off `start`, where the machine may stand when it leaves it; empty for zero tolerances.
std::vector<Pose2> placementPoses(const Pose2& start, const StartPoseConfig& config);

/// Checks `start` on the planner's drive layer, and the placement poses around it. A start
/// inside the drive layer's margin around an obstacle but clear of the obstacle itself is
/// valid when the plans' escape leaves the margin from it (StartPoseCheck::in_margin,
/// escape_m, the detail says so), else in_collision with the escape's reason. Never throws
/// for a bad pose (the verdict says it).
StartPoseCheck checkStartPose(const HarvestPlanner& planner, const Pose2& start, const StartPoseConfig& config = {});

/// The outcome of findStartPose().
struct StartPoseSearch {
  bool found = false;         ///< a valid start was found within the search radius
  Pose2 pose;                 ///< the valid start nearest to the preferred pose (when found)
  StartPoseCheck check;       ///< of `pose`, or of the preferred pose when nothing was found
  int poses_tried = 0;        ///< footprints tested
  int path_out_checks = 0;    ///< path-out searches run
  double distance_m = 0.0;    ///< of `pose` from the preferred position
};

/// The preferred pose itself if it is valid, else the nearest valid one on the search rings
/// (headings nearest the preferred yaw first). InvalidArgument for a non-finite preferred pose.
StartPoseSearch findStartPose(const HarvestPlanner& planner, const Pose2& preferred, const StartPoseConfig& config = {});

/// Preferred poses over the whole mapped stand, for a start search beyond one preferred pose:
/// the midpoints of the map's four edges (west, east, south, north), then its four corners
/// (south-west, north-east, north-west, south-east), each `margin_m` inside the map and facing
/// the map's centre (a machine arrives at a stand from a road along its edge). 4 m (the
/// default) is about the machine's half length (3.1 m from the base to its ends) and more, so
/// that its footprint fits inside the map. InvalidArgument for a margin that is not finite
/// and >= 0.
std::vector<Pose2> standEdgePoses(const HarvestPlanner& planner, double margin_m = 4.0);

}  // namespace sylva::planning
