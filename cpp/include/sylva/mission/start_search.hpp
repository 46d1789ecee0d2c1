#pragma once
// The start of a mission and its targets, found together: the valid start nearest the
// operator's preferred pose (planning::findStartPose) and the trees reachable from it
// (selectReachableTargets); when there is no valid start there, or no tree is reachable from
// it, the valid starts nearest each of the stand's edges and corners (planning::standEdgePoses)
// are tried in turn and the one whose selection holds the most trees is kept (the first that
// holds all that were asked for). A stand with neither an alley nor a clearing (a uniform
// stand) often has no valid start near its centre, or one in a pocket among the trunks that
// the machine can leave by a few metres but from which no tree is reachable; a machine
// arrives at a stand from a road along its edge. `sylva demo`, `sylva eval mission`, the
// operator console and `sylva plan --search-start` call this one function (Python:
// sylva.mission.find_start_and_targets).
#include <functional>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/mission/target_selection.hpp"
#include "sylva/planning/harvest_planner.hpp"
#include "sylva/planning/start_pose.hpp"

namespace sylva::mission {

/// Parameters of the search for a start beyond the preferred pose.
struct StartSearchConfig {
  /// Try the stand's edges and corners when the preferred pose gives no valid start or no
  /// reachable tree. Off: the valid start nearest the preferred pose only (as findStartPose).
  bool search_stand_edges = true;
  /// How far inside the map the edge and corner poses lie (planning::standEdgePoses: about
  /// the machine's half length and more).
  double edge_margin_m = 4.0;
  /// A valid start found from an edge pose within this distance of a start already tried is
  /// not tried again (its selection would be the same trees): 1 m, less than the machine's
  /// 2.4 m width.
  double min_separation_m = 1.0;

  /// The fields for YAML and the CLI, by their C++ names.
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument, naming the field, for a margin or separation that is not finite
  /// and >= 0.
  void validate() const;
};

/// The outcome of findStartAndTargets().
struct StartAndTargets {
  /// The start kept (found false: no valid start near the preferred pose nor, when searched,
  /// near any edge or corner; its check then says why, and what was tried).
  planning::StartPoseSearch start;
  Pose2 preferred;               ///< the pose the kept start was found from
  bool from_stand_edge = false;  ///< the kept start was found from an edge or corner pose
  int edge_poses_searched = 0;   ///< edge and corner poses searched from (0: the preferred start sufficed)
  /// Distinct valid starts found from them (one within StartSearchConfig::min_separation_m of
  /// a start tried already is not counted again) whose selection ran.
  int edge_starts_tried = 0;
  /// Whether a selection ran (there is a valid start); `selection` is empty otherwise.
  bool has_selection = false;
  /// The selection from the kept start; its message says, when no start reaches a tree, that
  /// the edges and corners were tried too.
  TargetSelection selection;
};

/// The candidates, in the order of preference, for a start pose: the order may depend on the
/// start (the trees nearest the machine first, those beyond its start area in an alley).
using CandidatesForStart = std::function<std::vector<TargetTree>(const Pose2& start)>;

/// Finds the start and selects from it on `planner` (whose map carries the planning layers),
/// from the `preferred` pose (map frame): see the file's comment. The start check and search
/// use `selection.start`. InvalidArgument for a non-finite preferred pose or a bad config.
StartAndTargets findStartAndTargets(const planning::HarvestPlanner& planner, const Pose2& preferred,
                                    const CandidatesForStart& candidates, const TargetSelectionConfig& selection = {},
                                    const StartSearchConfig& search = {});
/// The same with one candidate list, in its order for every start.
StartAndTargets findStartAndTargets(const planning::HarvestPlanner& planner, const Pose2& preferred,
                                    const std::vector<TargetTree>& candidates,
                                    const TargetSelectionConfig& selection = {}, const StartSearchConfig& search = {});

}  // namespace sylva::mission
