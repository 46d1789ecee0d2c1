// Target selection as the operator makes it: the first candidates the machine can reach
// from its start, far enough apart, within the DBH rule; what falls short is said.
#include <gtest/gtest.h>

#include "../planning/planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mission/target_selection.hpp"

using namespace sylva;
using namespace sylva::mission;

namespace {

TargetTree tree(const std::string& id, double x, double y, double dbh) {
  TargetTree t;
  t.id = id;
  t.position_m = {x, y};
  t.dbh_m = dbh;
  return t;
}

/// A 40 x 30 m map: an open lane along y = 15 with trunks beside it, and a walled pen at
/// x 27-39, y 0.6-12.6 holding one trunk no machine gets to (every approach pose inside).
mapping::GridMap laneAndPen() {
  std::vector<planning::plantest::Circle> c = {{16, 18.8, 0.2}, {25.5, 18.8, 0.2}, {20, 11.2, 0.25}, {33, 6.6, 0.2}};
  for (double t = 0.0; t <= 12.0; t += 0.3) {
    c.push_back({27.0 + t, 0.6, 0.2});
    c.push_back({27.0 + t, 12.6, 0.2});
    c.push_back({27.0, 0.6 + t, 0.2});
    c.push_back({39.0, 0.6 + t, 0.2});
  }
  return planning::plantest::circleMap(40, 30, 0.2, c);
}

TargetSelectionConfig quick(std::size_t count) {
  TargetSelectionConfig c;
  c.count = count;
  c.min_dbh_m = 0.15;
  c.max_dbh_m = 0.6;
  c.time_budget_s = 2.0;
  return c;
}

}  // namespace

TEST(TargetSelection, TakesTheReachableTreesInOrderAndSaysWhatFellShort) {
  const mapping::GridMap map = laneAndPen();
  const std::vector<TargetTree> candidates = {
      tree("pen", 33, 6.6, 0.4),      // walled in: unreachable
      tree("a", 16, 18.8, 0.4),       // reachable
      tree("a_twin", 17.5, 18.8, 0.4),  // 1.5 m from a: too close
      tree("thin", 20, 11.2, 0.08),   // outside the DBH rule
      tree("b", 25.5, 18.8, 0.4),     // reachable
      tree("c", 20, 11.2, 0.5),       // reachable (the same trunk as "thin", with its real DBH)
  };
  const Pose2 start(5.0, 15.0, 0.0);
  const TargetSelection s = selectReachableTargets(map, start, candidates, quick(5));
  EXPECT_TRUE(s.start.ok) << s.start.detail;
  ASSERT_EQ(s.selected.size(), 3u) << s.message;
  EXPECT_EQ(s.selected[0].id, "a");
  EXPECT_EQ(s.selected[1].id, "b");
  EXPECT_EQ(s.selected[2].id, "c");
  ASSERT_EQ(s.candidates.size(), candidates.size());
  EXPECT_EQ(s.candidates[0].verdict, "unreachable");
  EXPECT_NE(s.candidates[0].detail.find("no_"), std::string::npos) << s.candidates[0].detail;
  EXPECT_EQ(s.candidates[2].verdict, "too_close");
  EXPECT_EQ(s.candidates[3].verdict, "dbh_outside_rule");
  EXPECT_TRUE(s.candidates[1].selected());
  EXPECT_GT(s.candidates[1].path_length_m, 0.0);
  EXPECT_FALSE(s.complete());
  EXPECT_EQ(s.checked, 4u);
  EXPECT_NE(s.message.find("3 of 5 trees selected"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("1 unreachable"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("runs the 3"), std::string::npos) << s.message;

  // Enough trees: the rest is not checked.
  const TargetSelection two = selectReachableTargets(map, start, candidates, quick(2));
  EXPECT_TRUE(two.complete());
  EXPECT_EQ(two.message, "2 of 2 trees selected");
  EXPECT_EQ(two.candidates.back().verdict, "not_checked");
}

TEST(TargetSelection, AnInvalidStartSelectsNothingAndSaysWhy) {
  const mapping::GridMap map = laneAndPen();
  const TargetSelection s = selectReachableTargets(map, Pose2(16.0, 18.8, 0.0), {tree("a", 25.5, 18.8, 0.4)}, quick(1));
  EXPECT_FALSE(s.start.ok);
  EXPECT_EQ(s.start.reason, "in_collision");
  EXPECT_TRUE(s.selected.empty());
  EXPECT_EQ(s.candidates[0].verdict, "not_checked");
  EXPECT_NE(s.message.find("the start pose is not valid"), std::string::npos) << s.message;
  // Bad input is named.
  EXPECT_THROW(selectReachableTargets(map, Pose2(5, 15, 0), {tree("nan", std::nan(""), 1.0, 0.3)}, quick(1)),
               InvalidArgument);
  TargetSelectionConfig bad = quick(1);
  bad.planner = "dijkstra";
  EXPECT_THROW(selectReachableTargets(map, Pose2(5, 15, 0), {}, bad), InvalidArgument);
  bad = quick(0);
  EXPECT_THROW(selectReachableTargets(map, Pose2(5, 15, 0), {}, bad), InvalidArgument);
}

TEST(TargetSelection, SkipsSnagsUnlessTheyAreKept) {
  const mapping::GridMap map = laneAndPen();
  TargetTree snag = tree("snag", 16, 18.8, 0.4);  // reachable (the lane's first trunk) but a snag
  snag.snag = true;
  const std::vector<TargetTree> candidates = {snag, tree("b", 25.5, 18.8, 0.4)};
  const Pose2 start(5.0, 15.0, 0.0);
  const TargetSelection s = selectReachableTargets(map, start, candidates, quick(2));
  ASSERT_EQ(s.selected.size(), 1u) << s.message;
  EXPECT_EQ(s.selected[0].id, "b");
  EXPECT_EQ(s.candidates[0].verdict, "snag");
  EXPECT_NE(s.candidates[0].detail.find("keep_snags"), std::string::npos) << s.candidates[0].detail;
  EXPECT_EQ(s.checked, 1u);  // a snag costs no reachability check
  EXPECT_NE(s.message.find("1 snags (keep_snags is off)"), std::string::npos) << s.message;

  TargetSelectionConfig keep = quick(2);
  keep.keep_snags = true;
  const TargetSelection k = selectReachableTargets(map, start, candidates, keep);
  ASSERT_EQ(k.selected.size(), 2u) << k.message;
  EXPECT_EQ(k.selected[0].id, "snag");
  EXPECT_TRUE(k.selected[0].snag);
  EXPECT_EQ(k.message, "2 of 2 trees selected");
}
