#include <gtest/gtest.h>

#include "planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/base_planner.hpp"

using namespace sylva;
using namespace sylva::planning;
using sylva::planning::plantest::circleMap;
using sylva::planning::plantest::expectValidPlan;

namespace {
const machine::MachineModel kModel = machine::MachineModel::heapDefault();

// A 40 x 30 m stand at 0.2 m with an open corridor along y = 15.
mapping::GridMap smallForest() {
  std::vector<plantest::Circle> c = {{25, 15, 0.3}, {30, 21, 0.3}, {28, 9, 0.35}, {20, 22, 0.3},
                                    {34, 14, 0.3}, {22, 8, 0.25}, {15, 24, 0.3}, {10, 6, 0.3}};
  return circleMap(40, 30, 0.2, c);
}

// The direct Reeds-Shepp shot is off so that the sampling planner itself is tested.
BasePlannerConfig quickConfig(const std::string& planner, bool direct = false) {
  BasePlannerConfig cfg;
  cfg.planner = planner;
  cfg.time_budget_s = 1.0;
  cfg.seed = 42;
  cfg.direct_connection = direct;
  return cfg;
}
}  // namespace

class PlannerKinds : public ::testing::TestWithParam<std::string> {};

TEST_P(PlannerKinds, ValidPlanToATree) {
  const mapping::GridMap map = smallForest();
  BasePlannerConfig cfg = quickConfig(GetParam());
  cfg.time_budget_s = 2.5;  // wall-clock: room for a shared, loaded CI machine
  const BasePlanner planner(kModel, cfg);
  const Pose2 start(6, 15, 0.0);
  const Eigen::Vector2d tree(25, 15);
  const PlanResult r = planner.plan(map, start, tree);
  expectValidPlan(map, kModel, r, start, tree, planner.config().approach.target_clearance_m);
  EXPECT_GT(r.approach.poses.size(), 0u);
  EXPECT_GT(r.t_approach_s, 0.0);
  EXPECT_GE(r.t_total_s, r.t_init_s);
  EXPECT_GT(r.d_lb_m, 5.0);
  EXPECT_LE(r.d_final_m, r.d_init_m + 1e-6);
  EXPECT_FALSE(r.direct_connection);
  // No path respecting the turning radius is shorter than the obstacle-free optimum.
  EXPECT_GE(r.d_final_m, r.d_rs_lb_m - 0.05);
}

INSTANTIATE_TEST_SUITE_P(All, PlannerKinds,
                         ::testing::Values("rrtstar", "rrtconnect", "informed_rrtstar", "hybrid_astar"));

TEST(BasePlanner, BackingUpIsUsedWhenTheTreeIsBehind) {
  // Tree behind the start in a corridor too narrow to turn around: the plan must reverse.
  std::vector<plantest::Circle> walls;
  for (double x = 1; x < 39; x += 0.6) {
    walls.push_back({x, 11.6, 0.3});
    walls.push_back({x, 18.4, 0.3});
  }
  walls.push_back({8, 15, 0.3});  // the target, behind the start
  const mapping::GridMap map = circleMap(40, 30, 0.2, walls);
  BasePlannerConfig cfg = quickConfig("rrtconnect");
  cfg.time_budget_s = 2.0;
  const BasePlanner planner(kModel, cfg);
  const Pose2 start(22, 15, 0.0);
  const PlanResult r = planner.plan(map, start, {8, 15});
  expectValidPlan(map, kModel, r, start, {8, 15}, cfg.approach.target_clearance_m);
  bool backward = false;
  for (const auto& s : r.path) backward = backward || s.direction < 0;
  EXPECT_TRUE(backward);
}

TEST(BasePlanner, StatusesForInfeasibleProblems) {
  // Tree enclosed by a dense ring: no approach pose survives.
  std::vector<plantest::Circle> ring = {{20, 15, 0.3}};
  for (int k = 0; k < 24; ++k) ring.push_back({20 + 2.5 * std::cos(k * M_PI / 12), 15 + 2.5 * std::sin(k * M_PI / 12), 0.3});
  const mapping::GridMap map = circleMap(40, 30, 0.2, ring);
  const BasePlanner planner(kModel, quickConfig("rrtstar"));
  const PlanResult r = planner.plan(map, Pose2(5, 5, 0), {20, 15});
  EXPECT_EQ(r.status, PlanStatus::NoApproachPose);
  EXPECT_EQ(r.approach.poses.size(), 0u);
  EXPECT_NE(r.message.find("unreachable"), std::string::npos);
  // Start in collision.
  const PlanResult r2 = planner.plan(map, Pose2(20, 17, 0), {5, 5});
  EXPECT_EQ(r2.status, PlanStatus::InvalidStart);
  // Start off the map.
  const PlanResult r3 = planner.plan(map, Pose2(1, 1, 0), {5, 5});
  EXPECT_EQ(r3.status, PlanStatus::InvalidStart);
}

TEST(BasePlanner, NoPathWhenWalledOff) {
  // A wall across the map separates start and tree.
  std::vector<plantest::Circle> wall = {{30, 15, 0.3}};
  for (double y = 0.2; y < 30; y += 0.4) wall.push_back({20, y, 0.3});
  const mapping::GridMap map = circleMap(40, 30, 0.2, wall);
  BasePlannerConfig cfg = quickConfig("rrtconnect");
  cfg.time_budget_s = 0.3;
  cfg.reachability_check = false;  // let the sampler fail on its own
  const BasePlanner planner(kModel, cfg);
  const PlanResult r = planner.plan(map, Pose2(8, 15, 0), {30, 15});
  EXPECT_EQ(r.status, PlanStatus::NoPath);
  EXPECT_GT(r.approach.poses.size(), 0u);
  EXPECT_TRUE(r.path.empty());
}

TEST(BasePlanner, AReferenceHeadingsCandidatesComeFirstAndThoseAroundTheStartsHeadingAfter) {
  // An open square (x < 20) and an alley along x beyond it, 4.6 m between the trunks'
  // edges, the tree in the alley. With 8 headings from the start's, a start turned 22.5 deg
  // gets candidates all askew in the alley (the 6.2 x 2.4 m footprint at 22.5 deg is 4.6 m
  // wide): none fits. The candidates around the reference heading 0 (along the alley) do.
  std::vector<plantest::Circle> walls = {{40, 15, 0.3}};
  for (double x = 20; x < 59; x += 0.6) {
    walls.push_back({x, 12.4, 0.3});
    walls.push_back({x, 17.6, 0.3});
  }
  const mapping::GridMap map = circleMap(60, 30, 0.2, walls);
  BasePlannerConfig cfg = quickConfig("hybrid_astar", true);
  cfg.approach.num_headings = 8;
  const BasePlanner planner(kModel, cfg);
  const FootprintChecker checker(map);
  const Eigen::Vector2d tree(40, 15);
  const double turned = M_PI / 8.0;
  const Pose2 start(8, 15, turned);
  const PlanResult own = planner.plan(checker, start, tree);
  EXPECT_EQ(own.status, PlanStatus::NoApproachPose) << own.message;
  EXPECT_EQ(own.attempts, 1);
  EXPECT_DOUBLE_EQ(own.candidates_yaw_rad, turned);

  const PlanResult ref = planner.plan(checker, start, tree, 0.0);
  expectValidPlan(map, kModel, ref, start, tree, cfg.approach.target_clearance_m);
  EXPECT_EQ(ref.attempts, 1);
  EXPECT_DOUBLE_EQ(ref.candidates_yaw_rad, 0.0);

  // From a start along the alley, the turned reference's candidates fail first: the plan is
  // the one around the start's own heading, and its times count both attempts.
  const Pose2 along(8, 15, 0.0);
  const PlanResult plain = planner.plan(checker, along, tree);
  const PlanResult fallback = planner.plan(checker, along, tree, turned);
  expectValidPlan(map, kModel, fallback, along, tree, cfg.approach.target_clearance_m);
  EXPECT_EQ(fallback.attempts, 2);
  EXPECT_DOUBLE_EQ(fallback.candidates_yaw_rad, 0.0);
  EXPECT_DOUBLE_EQ(fallback.approach_pose.x, plain.approach_pose.x);
  EXPECT_DOUBLE_EQ(fallback.approach_pose.y, plain.approach_pose.y);
  EXPECT_DOUBLE_EQ(fallback.d_final_m, plain.d_final_m);
  EXPECT_EQ(fallback.approach.poses.size(), plain.approach.poses.size());
  EXPECT_GE(fallback.t_total_s, fallback.t_approach_s);
  // The same heading as the start's is no second attempt.
  EXPECT_EQ(planner.plan(checker, along, tree, 2.0 * M_PI).attempts, 1);
  EXPECT_THROW(planner.plan(checker, along, tree, std::nan("")), InvalidArgument);
  // An invalid start is not retried.
  const PlanResult blocked = planner.plan(checker, Pose2(40, 15, turned), tree, 0.0);
  EXPECT_EQ(blocked.status, PlanStatus::InvalidStart);
  EXPECT_EQ(blocked.attempts, 1);
}

TEST(BasePlanner, SeededPlansAreReproducible) {
  const mapping::GridMap map = smallForest();
  BasePlannerConfig cfg = quickConfig("rrtconnect");
  cfg.simplify_path = false;
  const BasePlanner planner(kModel, cfg);
  const FootprintChecker checker(map);
  const PlanResult a = planner.plan(checker, Pose2(6, 15, 0), {25, 15});
  const PlanResult b = planner.plan(checker, Pose2(6, 15, 0), {25, 15});
  ASSERT_TRUE(a.success() && b.success());
  EXPECT_DOUBLE_EQ(a.approach_pose.x, b.approach_pose.x);
  EXPECT_DOUBLE_EQ(a.approach_pose.y, b.approach_pose.y);
  EXPECT_DOUBLE_EQ(a.d_final_m, b.d_final_m);
}

TEST(BasePlanner, DirectConnectionIsTheShortestCandidatePath) {
  const mapping::GridMap map = smallForest();
  const FootprintChecker checker(map);
  const Pose2 start(6, 15, 0.0);
  const Eigen::Vector2d tree(25, 15);
  const PlanResult direct = BasePlanner(kModel, quickConfig("rrtstar", true)).plan(checker, start, tree);
  expectValidPlan(map, kModel, direct, start, tree, ApproachPoseConfig{}.target_clearance_m);
  EXPECT_TRUE(direct.direct_connection);
  EXPECT_NEAR(direct.d_final_m, direct.d_rs_lb_m, 0.05);
  EXPECT_NEAR(direct.d_init_m, direct.d_final_m, 1e-6);
  EXPECT_LE(direct.t_init_s, direct.t_total_s);
  // Sampling for the whole budget never beats it (it is optimal over all candidates).
  BasePlannerConfig cfg = quickConfig("rrtstar");
  cfg.stop_cost_ratio = 0.0;
  const PlanResult sampled = BasePlanner(kModel, cfg).plan(checker, start, tree);
  ASSERT_TRUE(sampled.success()) << sampled.message;
  EXPECT_GE(sampled.d_final_m, direct.d_final_m - 0.05);
}

TEST(BasePlanner, PlansAroundABlockageAreValid) {
  // A trunk on the straight line and a start facing away: no direct curve to the
  // candidates in front of the tree is free, the sampler must find the way.
  std::vector<plantest::Circle> c = {{25, 15, 0.3}, {16, 15, 0.3}, {16, 13.5, 0.3}, {16, 16.5, 0.3}};
  const mapping::GridMap map = circleMap(40, 30, 0.2, c);
  BasePlannerConfig cfg = quickConfig("rrtconnect", true);
  cfg.time_budget_s = 3.0;
  const Pose2 start(6, 15, 0.0);
  const PlanResult r = BasePlanner(kModel, cfg).plan(map, start, {25, 15});
  expectValidPlan(map, kModel, r, start, {25, 15}, cfg.approach.target_clearance_m);
  EXPECT_GE(r.d_final_m, r.d_rs_lb_m - 0.05);
}

TEST(BasePlanner, TimeToFirstSolutionIsRecordedForRrtStar) {
  // RRT* hands its path over only when solve() returns; t_init must still be the time of
  // the first solution, not the whole budget, and the improvement must not lengthen it.
  const mapping::GridMap map = smallForest();
  BasePlannerConfig cfg = quickConfig("rrtstar");
  cfg.time_budget_s = 3.0;
  cfg.stop_cost_ratio = 0.0;  // use the whole budget
  const PlanResult r = BasePlanner(kModel, cfg).plan(map, Pose2(6, 15, 0.0), {25, 15});
  ASSERT_TRUE(r.success()) << r.message;
  EXPECT_GT(r.t_init_s, 0.0);
  EXPECT_LT(r.t_init_s, cfg.time_budget_s);
  EXPECT_GE(r.t_total_s, cfg.time_budget_s * 0.99);
  EXPECT_GT(r.d_init_m, 0.0);
  EXPECT_LE(r.d_final_m, r.d_init_m + 1e-6);
}

TEST(BasePlanner, ConfigValidation) {
  BasePlannerConfig cfg;
  cfg.planner = "prm";
  EXPECT_THROW(BasePlanner(kModel, cfg), InvalidArgument);
  cfg = BasePlannerConfig{};
  cfg.time_budget_s = 0;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg = BasePlannerConfig{};
  cfg.start_escape_max_m = -1.0;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg = BasePlannerConfig{};
  cfg.start_escape_step_m = 0.0;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  const BasePlannerConfig back = configFromYaml<BasePlannerConfig>(configToYaml(BasePlannerConfig{}));
  EXPECT_EQ(configToYaml(back), configToYaml(BasePlannerConfig{}));
  EXPECT_THROW(configFromYaml<BasePlannerConfig>("approach:\n  num_headings: -2\n"), InvalidArgument);
}
