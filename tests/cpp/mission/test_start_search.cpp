// The mission's start found with its targets: the valid start nearest the preferred pose,
// then the stand's edges and corners when that start reaches no tree; what was tried is said.
#include <gtest/gtest.h>

#include <cmath>

#include "../planning/planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mission/start_search.hpp"

using namespace sylva;
using namespace sylva::mission;

namespace {

const machine::MachineModel kModel = machine::MachineModel::heapDefault();

TargetTree tree(const std::string& id, double x, double y) {
  TargetTree t;
  t.id = id;
  t.position_m = {x, y};
  t.dbh_m = 0.4;
  return t;
}

/// A 40 x 40 m map at 0.2 m: a closed ring of 90 trunks 7 m around the centre (a pocket a
/// start near the centre cannot leave far) and the trees to harvest outside it; `walled`:
/// every tree inside an obstacle disc of 8 m as well (no start reaches any).
mapping::GridMap pocketStand(const std::vector<TargetTree>& trees, bool walled) {
  std::vector<planning::plantest::Circle> c;
  for (int k = 0; k < 90; ++k) {
    const double a = 2.0 * M_PI * k / 90.0;
    c.push_back({20.0 + 7.0 * std::cos(a), 20.0 + 7.0 * std::sin(a), 0.25});
  }
  std::vector<planning::plantest::Circle> walls = c;
  for (const TargetTree& t : trees) {
    c.push_back({t.position_m.x(), t.position_m.y(), 0.2});
    walls.push_back({t.position_m.x(), t.position_m.y(), walled ? 8.0 : 0.2});
  }
  mapping::GridMap map = planning::plantest::circleMap(40, 40, 0.2, walls);
  map.add("stem", 0.0f) = planning::plantest::circleMap(40, 40, 0.2, c).get("occupancy");
  map.add("elevation", 0.0f);
  return map;
}

planning::HarvestPlannerConfig quickPlanning() {
  planning::HarvestPlannerConfig c;
  c.planner.planner = "hybrid_astar";
  c.planner.time_budget_s = 2.0;
  return c;
}

TargetSelectionConfig quick(std::size_t count) {
  TargetSelectionConfig c;
  c.count = count;
  c.time_budget_s = 2.0;
  return c;
}

}  // namespace

TEST(StartSearch, LeavesAPocketForTheStandsEdgesWhenNoTreeIsReachable) {
  const std::vector<TargetTree> trees = {tree("a", 6.0, 12.0), tree("b", 6.0, 28.0), tree("c", 34.0, 12.0)};
  const mapping::GridMap map = pocketStand(trees, false);
  const planning::HarvestPlanner planner(kModel, map, quickPlanning());
  const Pose2 centre(20.0, 20.0, 0.0);
  // The start nearest the centre is valid but in the pocket: nothing is reachable from it.
  const planning::StartPoseSearch own = planning::findStartPose(planner, centre);
  ASSERT_TRUE(own.found) << own.check.detail;
  EXPECT_LT((own.pose.translation() - centre.translation()).norm(), 6.5);
  EXPECT_TRUE(selectReachableTargets(planner, own.pose, trees, quick(2)).selected.empty());

  const StartAndTargets r = findStartAndTargets(planner, centre, trees, quick(2));
  ASSERT_TRUE(r.start.found) << r.start.check.detail;
  EXPECT_TRUE(r.from_stand_edge);
  EXPECT_GE(r.edge_poses_searched, 1);
  EXPECT_LE(r.edge_poses_searched, 8);
  EXPECT_GE(r.edge_starts_tried, 1);
  ASSERT_TRUE(r.has_selection);
  EXPECT_TRUE(r.selection.complete()) << r.selection.message;
  EXPECT_GT((r.start.pose.translation() - centre.translation()).norm(), 7.5);
  EXPECT_TRUE(planning::checkStartPose(planner, r.start.pose).ok);
  // The kept start was found from one of the stand's edge and corner poses.
  bool from_edge_pose = false;
  for (const Pose2& p : planning::standEdgePoses(planner)) from_edge_pose = from_edge_pose || (p.translation() - r.preferred.translation()).norm() < 1e-9;
  EXPECT_TRUE(from_edge_pose);

  // The candidates may depend on the start: the function is asked once per start tried.
  int asked = 0;
  const StartAndTargets again = findStartAndTargets(
      planner, centre,
      [&](const Pose2&) {
        ++asked;
        return trees;
      },
      quick(2));
  EXPECT_EQ(asked, 1 + again.edge_starts_tried);
  EXPECT_EQ(again.selection.selected.size(), r.selection.selected.size());

  // Without the edge search: the pocket's start, and nothing selected.
  StartSearchConfig own_only;
  own_only.search_stand_edges = false;
  const StartAndTargets pocket = findStartAndTargets(planner, centre, trees, quick(2), own_only);
  EXPECT_TRUE(pocket.start.found);
  EXPECT_FALSE(pocket.from_stand_edge);
  EXPECT_EQ(pocket.edge_poses_searched, 0);
  EXPECT_TRUE(pocket.selection.selected.empty());
}

TEST(StartSearch, SaysTheEdgesWereTriedWhenNoStartReachesATreeOrNoneIsValid) {
  const std::vector<TargetTree> trees = {tree("a", 6.0, 12.0), tree("b", 6.0, 28.0), tree("c", 34.0, 12.0)};
  const mapping::GridMap walled = pocketStand(trees, true);
  const planning::HarvestPlanner planner(kModel, walled, quickPlanning());
  const StartAndTargets r = findStartAndTargets(planner, Pose2(20.0, 20.0, 0.0), trees, quick(2));
  EXPECT_TRUE(r.start.found);
  EXPECT_EQ(r.edge_poses_searched, 8);
  EXPECT_TRUE(r.selection.selected.empty());
  EXPECT_NE(r.selection.message.find("edges and corners"), std::string::npos) << r.selection.message;

  mapping::GridMap blocked = planning::plantest::circleMap(40, 40, 0.2, {{20.0, 20.0, 40.0}});
  blocked.add("stem", 0.0f);
  blocked.add("elevation", 0.0f);
  const planning::HarvestPlanner none_planner(kModel, blocked, quickPlanning());
  const StartAndTargets none = findStartAndTargets(none_planner, Pose2(20.0, 20.0, 0.0), trees, quick(2));
  EXPECT_FALSE(none.start.found);
  EXPECT_FALSE(none.has_selection);
  EXPECT_EQ(none.edge_poses_searched, 8);
  EXPECT_NE(none.start.check.detail.find("edges and corners"), std::string::npos) << none.start.check.detail;

  // Bad input is named.
  StartSearchConfig bad;
  bad.edge_margin_m = -1.0;
  EXPECT_THROW(findStartAndTargets(planner, Pose2(20.0, 20.0, 0.0), trees, quick(2), bad), InvalidArgument);
  EXPECT_THROW(findStartAndTargets(planner, Pose2(std::nan(""), 20.0, 0.0), trees, quick(2)), InvalidArgument);
  EXPECT_THROW(findStartAndTargets(planner, Pose2(20.0, 20.0, 0.0), CandidatesForStart{}, quick(2)), InvalidArgument);
  EXPECT_THROW(planning::standEdgePoses(planner, std::nan("")), InvalidArgument);
}
