// The "hybrid_astar" planner: deterministic lattice search with Reeds-Shepp primitives and
// analytic shots to the candidate approach poses.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/base_planner.hpp"

using namespace sylva;
using namespace sylva::planning;
using sylva::planning::plantest::circleMap;
using sylva::planning::plantest::expectValidPlan;

namespace {
const machine::MachineModel kModel = machine::MachineModel::heapDefault();

BasePlannerConfig hybridConfig() {
  BasePlannerConfig cfg;
  cfg.planner = "hybrid_astar";
  cfg.direct_connection = false;  // test the search, not the direct shot
  cfg.time_budget_s = 10.0;
  return cfg;
}

// A wall of trunks across x = 20 with one gap centred at y = gap_y, `gap_m` between the trunk
// edges; the tree stands behind it.
mapping::GridMap wallWithGap(double gap_y, double gap_m) {
  std::vector<plantest::Circle> c = {{30, 15, 0.3}};
  for (double y = gap_y + 0.5 * gap_m + 0.3; y < 30.3; y += 0.3) c.push_back({20, y, 0.3});
  for (double y = gap_y - 0.5 * gap_m - 0.3; y > -0.3; y -= 0.3) c.push_back({20, y, 0.3});
  return circleMap(40, 30, 0.1, c);
}
}  // namespace

TEST(HybridAStar, FindsTheOnlyGapThroughAWall) {
  // 3.0 m between trunk edges for a 2.4 m wide footprint, off the straight line.
  const mapping::GridMap map = wallWithGap(8.0, 3.0);
  const BasePlanner planner(kModel, hybridConfig());
  const Pose2 start(5, 15, 0.0);
  const PlanResult r = planner.plan(map, start, {30, 15});
  expectValidPlan(map, kModel, r, start, {30, 15}, planner.config().approach.target_clearance_m);
  EXPECT_FALSE(r.direct_connection);
  EXPECT_GT(r.d_final_m, r.d_lb_m);
  EXPECT_LE(r.d_final_m, r.d_init_m + 1e-9);  // shortcutting never lengthens it
  EXPECT_GT(r.t_init_cpu_s, 0.0);
  // Deterministic: the same plan again.
  const PlanResult again = planner.plan(map, start, {30, 15});
  ASSERT_TRUE(again.success());
  EXPECT_DOUBLE_EQ(again.d_init_m, r.d_init_m);
}

TEST(HybridAStar, AnytimeImprovementKeepsTheFirstSolutionAndNeverLengthens) {
  // Two gaps: the search's first solution and a possibly cheaper one found afterwards.
  std::vector<plantest::Circle> c = {{30, 15, 0.3}};
  for (double y = -0.3; y < 30.3; y += 0.3) {
    if (std::abs(y - 8.0) > 1.8 && std::abs(y - 21.0) > 1.8) c.push_back({20, y, 0.3});
  }
  const mapping::GridMap map = circleMap(40, 30, 0.1, c);
  const Pose2 start(5, 15, 0.0);
  BasePlannerConfig first_only = hybridConfig();
  first_only.lattice_improve_expansions = 0;
  BasePlannerConfig anytime = hybridConfig();
  anytime.lattice_improve_expansions = 4000;
  const BasePlanner p0(kModel, first_only), p1(kModel, anytime);
  const PlanResult r0 = p0.plan(map, start, {30, 15});
  const PlanResult r1 = p1.plan(map, start, {30, 15});
  expectValidPlan(map, kModel, r0, start, {30, 15}, p0.config().approach.target_clearance_m);
  expectValidPlan(map, kModel, r1, start, {30, 15}, p1.config().approach.target_clearance_m);
  EXPECT_DOUBLE_EQ(r1.d_init_m, r0.d_init_m);  // the same first solution (deterministic search)
  EXPECT_LE(r1.d_final_m, r0.d_final_m + 1e-9);
  EXPECT_LE(r1.t_init_cpu_s, r1.t_plan_cpu_s);
  BasePlannerConfig bad = hybridConfig();
  bad.lattice_improve_expansions = -1;
  EXPECT_THROW(bad.validate(), InvalidArgument);
}

TEST(HybridAStar, ProvesThatNoPathExistsByExhaustingItsLattice) {
  // The gap (2.0 m) is narrower than the footprint: no budget helps; the search must end
  // on its own, long before its 10 s, and say why (the disc pre-check is off here).
  const mapping::GridMap map = wallWithGap(8.0, 2.0);
  BasePlannerConfig cfg = hybridConfig();
  cfg.reachability_check = false;
  cfg.lattice_cell_m = 1.0;  // coarse lattice: the test stays fast
  cfg.lattice_headings = 36;
  const PlanResult r = BasePlanner(kModel, cfg).plan(map, Pose2(5, 15, 0.0), {30, 15});
  EXPECT_EQ(r.status, PlanStatus::NoPath);
  EXPECT_NE(r.message.find("exhausted"), std::string::npos) << r.message;
  EXPECT_LT(r.t_plan_cpu_s, cfg.time_budget_s);
}

TEST(HybridAStar, ConfigValidation) {
  BasePlannerConfig cfg = hybridConfig();
  cfg.lattice_cell_m = 0.0;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg = hybridConfig();
  cfg.lattice_headings = 4;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg = hybridConfig();
  cfg.cusp_cost_m = -1.0;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg = hybridConfig();
  cfg.lattice_heuristic_weight = 0.5;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
}

class ProvenUnreachable : public ::testing::TestWithParam<std::string> {};

TEST_P(ProvenUnreachable, AGapNarrowerThanTheMachineEndsPlanningAtOnce) {
  // 1.8 m: even the 2.4 m footprint's inscribed disc cannot pass; every planner returns
  // NoPath without spending its budget.
  const mapping::GridMap map = wallWithGap(8.0, 1.8);
  BasePlannerConfig cfg = hybridConfig();
  cfg.planner = GetParam();
  cfg.time_budget_s = 30.0;
  const PlanResult r = BasePlanner(kModel, cfg).plan(map, Pose2(5, 15, 0.0), {30, 15});
  EXPECT_EQ(r.status, PlanStatus::NoPath);
  EXPECT_TRUE(r.proven_unreachable) << r.message;
  EXPECT_GT(r.approach.poses.size(), 0u);
  EXPECT_LT(r.t_total_s, 5.0);
  // With a passable gap the check lets the planner work.
  const PlanResult ok = BasePlanner(kModel, cfg).plan(wallWithGap(8.0, 3.4), Pose2(5, 15, 0.0), {30, 15});
  EXPECT_FALSE(ok.proven_unreachable);
}

INSTANTIATE_TEST_SUITE_P(Planners, ProvenUnreachable, ::testing::Values("rrtconnect", "hybrid_astar"));

TEST(HybridAStar, ShootsAtTheCheapestHeadingOfACandidatePosition) {
  // The candidates around a tree share positions and differ in heading: here eight headings
  // at one spot 15 m ahead, the one facing along the drive listed last. The analytic shots
  // go to the goals of the lowest cost (Reeds-Shepp length plus cusps), not to the first
  // few of those tied in Euclidean distance, so the plan drives straight there without a
  // cusp instead of ending on a listed-first heading by backing and filling.
  const mapping::GridMap map = circleMap(40, 30, 0.1, {{35, 28, 0.3}});
  const BasePlanner planner(kModel, hybridConfig());
  const FootprintChecker checker(map, planner.config().occupancy);
  const Pose2 start(5, 15, 0.0);
  std::vector<Pose2> goals;
  for (const double yaw : {M_PI - 0.01, M_PI_2, -M_PI_2, 0.75 * M_PI, -0.75 * M_PI, M_PI_4, -M_PI_4, 0.0}) {
    goals.emplace_back(20, 15, yaw);
  }
  const PlanResult r = planner.planToPoses(checker, start, goals);
  ASSERT_TRUE(r.success()) << r.message;
  EXPECT_NEAR(r.approach_pose.yaw_rad, 0.0, 1e-9);
  EXPECT_EQ(r.path.size(), 1u);  // one forward segment: no cusp
  EXPECT_NEAR(r.d_final_m, 15.0, 1e-6);
}
