// The "hybrid_astar" planner: deterministic lattice search with Reeds-Shepp primitives and
// analytic shots to the candidate approach poses.
#include <gtest/gtest.h>

#include <ompl/base/ScopedState.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "../../../cpp/src/planning/hybrid_astar.hpp"
#include "../../../cpp/src/planning/rs_motion.hpp"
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
  // Both plans shortcut that first path with OMPL's simplifier, which draws its shortcuts at
  // random within a time limit, so two plans of one lattice path end a few centimetres apart:
  // the anytime plan is never longer than its own first path, and no longer than the
  // first-only plan beyond that spread.
  EXPECT_LE(r1.d_final_m, r1.d_init_m + 1e-9);
  EXPECT_LE(r1.d_final_m, r0.d_final_m + 0.1);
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

TEST(HybridAStar, ShotGoalsComeInIncreasingOrderOfALowerBoundOfTheirCurve) {
  // The analytic shots take goals in increasing max(straight line, rho |heading change|) and
  // stop once that alone exceeds the third-lowest shot cost; they are the cheapest goals only
  // if it never exceeds the Reeds-Shepp length. Candidates as around a tree: a few positions,
  // many headings each, from poses all round and at every heading.
  const double rho = kModel.turning_radius_m;
  const auto space = std::make_shared<detail::RsSpace>(rho);
  std::vector<Pose2> goals;
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 12; ++k) goals.emplace_back(20.0 + 1.5 * i, 15.0 - 0.5 * i, -M_PI + k * M_PI / 6.0);
  }
  detail::GoalsByBound by_bound(goals, rho);
  ompl::base::ScopedState<> from(space), to(space);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> x(0.0, 40.0), y(0.0, 30.0), yaw(-M_PI, M_PI);
  int tighter_than_the_line = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Pose2 p(x(rng), y(rng), yaw(rng));
    double nearest = std::numeric_limits<double>::infinity();
    for (const Pose2& g : goals) nearest = std::min(nearest, std::hypot(g.x - p.x, g.y - p.y));
    EXPECT_DOUBLE_EQ(by_bound.reset(p), nearest);
    by_bound.order();
    detail::setSe2State(p, from.get());
    double previous = 0.0;
    std::size_t produced = 0;
    for (; !by_bound.empty(); by_bound.pop(), ++produced) {
      const auto [bound, g] = by_bound.top();
      EXPECT_GE(bound, previous);
      previous = bound;
      detail::setSe2State(goals[g], to.get());
      const double rs_m = space->reedsShepp(from.get(), to.get()).length() * rho;
      EXPECT_LE(bound, rs_m + 1e-9) << "goal " << g;
      if (bound > std::hypot(goals[g].x - p.x, goals[g].y - p.y) + 1e-9) ++tighter_than_the_line;
    }
    EXPECT_EQ(produced, goals.size());
  }
  // The heading term is what separates the headings of one position.
  EXPECT_GT(tighter_than_the_line, 200);
}
