#include "sylva/mission/start_search.hpp"

#include <cmath>
#include <sstream>

#include "sylva/core/error.hpp"

namespace sylva::mission {

void StartSearchConfig::visitFields(FieldVisitor& v) {
  v.field("search_stand_edges", search_stand_edges);
  v.field("edge_margin_m", edge_margin_m);
  v.field("min_separation_m", min_separation_m);
}

void StartSearchConfig::validate() const {
  require(std::isfinite(edge_margin_m) && edge_margin_m >= 0.0, "StartSearchConfig.edge_margin_m must be >= 0");
  require(std::isfinite(min_separation_m) && min_separation_m >= 0.0,
          "StartSearchConfig.min_separation_m must be >= 0");
}

StartAndTargets findStartAndTargets(const planning::HarvestPlanner& planner, const Pose2& preferred,
                                    const CandidatesForStart& candidates, const TargetSelectionConfig& selection,
                                    const StartSearchConfig& search) {
  selection.validate();
  search.validate();
  require(static_cast<bool>(candidates), "findStartAndTargets: no candidate function given");
  StartAndTargets best;
  best.preferred = preferred;
  best.start = planning::findStartPose(planner, preferred, selection.start);
  if (best.start.found) {
    best.selection = selectReachableTargets(planner, best.start.pose, candidates(best.start.pose), selection);
    best.has_selection = true;
  }
  std::vector<Eigen::Vector2d> tried;
  if (best.start.found) tried.push_back(best.start.pose.translation());
  int searched = 0, edge_starts = 0;
  if (search.search_stand_edges && best.selection.selected.empty()) {
    for (const Pose2& from : planning::standEdgePoses(planner, search.edge_margin_m)) {
      ++searched;
      const planning::StartPoseSearch other = planning::findStartPose(planner, from, selection.start);
      if (!other.found) continue;
      bool seen = false;
      for (const Eigen::Vector2d& p : tried) seen = seen || (other.pose.translation() - p).norm() < search.min_separation_m;
      if (seen) continue;
      tried.push_back(other.pose.translation());
      ++edge_starts;
      TargetSelection s = selectReachableTargets(planner, other.pose, candidates(other.pose), selection);
      if (!best.has_selection || s.selected.size() > best.selection.selected.size()) {
        best.start = other;
        best.preferred = from;
        best.from_stand_edge = true;
        best.has_selection = true;
        best.selection = std::move(s);
      }
      if (best.selection.complete()) break;
    }
  }
  best.edge_poses_searched = searched;
  best.edge_starts_tried = edge_starts;
  if (!best.start.found && searched > 0) {
    best.start.check.detail += "; no valid start near the stand's edges and corners either";
  } else if (best.selection.selected.empty() && searched > 0 && best.has_selection) {
    std::ostringstream os;
    os << "; the " << edge_starts << " distinct valid starts found near the stand's edges and corners (from "
       << searched << " poses searched) reach none either";
    best.selection.message += os.str();
  }
  return best;
}

StartAndTargets findStartAndTargets(const planning::HarvestPlanner& planner, const Pose2& preferred,
                                    const std::vector<TargetTree>& candidates, const TargetSelectionConfig& selection,
                                    const StartSearchConfig& search) {
  return findStartAndTargets(planner, preferred, [&candidates](const Pose2&) { return candidates; }, selection, search);
}

}  // namespace sylva::mission
