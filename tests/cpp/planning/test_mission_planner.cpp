#include <gtest/gtest.h>

#include "planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/mission_planner.hpp"

using namespace sylva;
using namespace sylva::planning;

TEST(MissionPlanner, ExactOrderBeatsOrEqualsHeuristic) {
  // Symmetric points on a line: start at 0, trees at 5, 1, 4, 2, 3 -> best order by position.
  const std::vector<double> x = {0, 5, 1, 4, 2, 3};
  std::vector<std::vector<double>> cost(6, std::vector<double>(6));
  for (std::size_t i = 0; i < 6; ++i)
    for (std::size_t j = 0; j < 6; ++j) cost[i][j] = std::abs(x[i] - x[j]);
  MissionPlannerConfig cfg;
  MissionPlanner exact(machine::MachineModel::heapDefault(), cfg);
  std::string method;
  const auto order = exact.solveOrder(cost, method);
  EXPECT_EQ(method, "exact");
  EXPECT_EQ(order, (std::vector<std::size_t>{1, 3, 4, 2, 0}));
  EXPECT_DOUBLE_EQ(MissionPlanner::orderCost(cost, order), 5.0);
  cfg.exact_max_trees = 0;
  MissionPlanner heuristic(machine::MachineModel::heapDefault(), cfg);
  const auto order2 = heuristic.solveOrder(cost, method);
  EXPECT_EQ(method, "nearest_neighbour+2opt");
  EXPECT_DOUBLE_EQ(MissionPlanner::orderCost(cost, order2), 5.0);
}

TEST(MissionPlanner, OrdersTreesAndSkipsInfeasibleOnes) {
  std::vector<plantest::Circle> c = {{14, 15, 0.3}, {32, 15, 0.3}, {23, 16, 0.3}, {45, 15, 0.3}};
  for (int k = 0; k < 24; ++k) c.push_back({45 + 2.5 * std::cos(k * M_PI / 12), 15 + 2.5 * std::sin(k * M_PI / 12), 0.3});
  const mapping::GridMap map = plantest::circleMap(55, 30, 0.2, c);
  MissionPlannerConfig cfg;
  cfg.cost_time_budget_s = 0.3;
  cfg.planner.planner = "rrtconnect";
  cfg.planner.time_budget_s = 0.5;
  cfg.planner.seed = 3;
  const MissionPlanner planner(machine::MachineModel::heapDefault(), cfg);
  // Operator order zig-zags: far, enclosed (infeasible), near, middle.
  const std::vector<Eigen::Vector2d> trees = {{32, 15}, {45, 15}, {14, 15}, {23, 16}};
  const MissionPlan plan = planner.plan(map, Pose2(4, 15, 0), trees);
  ASSERT_EQ(plan.skipped.size(), 1u);
  EXPECT_EQ(plan.skipped[0].index, 1u);
  EXPECT_NE(plan.skipped[0].reason.find("no_approach_pose"), std::string::npos);
  ASSERT_EQ(plan.order.size(), 3u);
  EXPECT_EQ(plan.legs.size(), 3u);
  EXPECT_EQ(plan.method, "exact");
  EXPECT_LE(plan.estimated_length_m, plan.estimated_operator_length_m + 1e-9);
  EXPECT_EQ(plan.order.front(), 2u);  // nearest first
  // Legs chain: each starts where the previous ended.
  for (std::size_t k = 1; k < plan.legs.size(); ++k) {
    const Pose2 a = plan.legs[k - 1].approach_pose;
    const Pose2 b = plan.legs[k].densePath().front();
    EXPECT_NEAR(a.x, b.x, 1e-6);
    EXPECT_NEAR(a.y, b.y, 1e-6);
  }
  MissionPlannerConfig bad = cfg;
  bad.order = "random";
  EXPECT_THROW(MissionPlanner(machine::MachineModel::heapDefault(), bad), InvalidArgument);
}

TEST(MissionPlanner, TreeTheCostPlannerMissesFromTheStartIsRetriedWithTheLegPlanner) {
  // The cost planner gets far too little time to find any path (no direct shot), the leg
  // planner enough: no tree may be skipped because of the cost planner's budget.
  const mapping::GridMap map = plantest::circleMap(55, 30, 0.2, {{14, 15, 0.3}, {32, 15, 0.3}, {23, 16, 0.3}});
  MissionPlannerConfig cfg;
  cfg.cost_planner = "rrtconnect";
  cfg.cost_time_budget_s = 1e-6;
  cfg.planner.planner = "hybrid_astar";
  cfg.planner.direct_connection = false;
  cfg.planner.time_budget_s = 5.0;
  const MissionPlanner planner(machine::MachineModel::heapDefault(), cfg);
  const std::vector<Eigen::Vector2d> trees = {{32, 15}, {14, 15}, {23, 16}};
  const MissionPlan plan = planner.plan(map, Pose2(4, 15, 0), trees);
  for (const SkippedTree& s : plan.skipped) ADD_FAILURE() << "tree " << s.index << " skipped: " << s.reason;
  EXPECT_EQ(plan.order.size(), 3u);
  EXPECT_EQ(plan.legs.size(), 3u);
}

TEST(MissionPlanner, UsesItsApproachPoseTestsForCostsAndLegs) {
  // A heuristic on the mission planner's generator (as the mission sets its arm-layer and
  // FCL checks there) must decide which trees have approach poses.
  const mapping::GridMap map = plantest::circleMap(55, 30, 0.2, {{14, 15, 0.3}, {32, 15, 0.3}});
  MissionPlannerConfig cfg;
  cfg.planner.planner = "hybrid_astar";
  MissionPlanner planner(machine::MachineModel::heapDefault(), cfg);
  planner.approachPoseGenerator().addHeuristic(
      "not_the_far_tree", [](const Pose2&, const Eigen::Vector2d& target, const Pose2&) { return target.x() < 20.0; });
  const MissionPlan plan = planner.plan(map, Pose2(4, 15, 0), {{32, 15}, {14, 15}});
  ASSERT_EQ(plan.skipped.size(), 1u);
  EXPECT_EQ(plan.skipped[0].index, 0u);
  EXPECT_NE(plan.skipped[0].reason.find("no_approach_pose"), std::string::npos) << plan.skipped[0].reason;
  ASSERT_EQ(plan.order, (std::vector<std::size_t>{1}));
  EXPECT_EQ(plan.legs.size(), 1u);
}
