// The planner's time budget on the CPU clock (paper Algorithm 2: t_cpu < T_max) or wall clock.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "planning_test_helpers.hpp"
#include "sylva/core/cpu_clock.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/base_planner.hpp"

using namespace sylva;
using namespace sylva::planning;
using sylva::planning::plantest::circleMap;

namespace {
const machine::MachineModel kModel = machine::MachineModel::heapDefault();

// A wall across the map: every attempt uses its whole budget.
mapping::GridMap walledOff() {
  std::vector<plantest::Circle> wall = {{30, 15, 0.3}};
  for (double y = 0.2; y < 30; y += 0.4) wall.push_back({20, y, 0.3});
  return circleMap(40, 30, 0.2, wall);
}

void spinFor(double cpu_s) {
  const ThreadCpuStopwatch w;
  volatile double x = 0.0;
  while (w.elapsedSeconds() < cpu_s) x = x + std::sqrt(x + 1.0);
}
}  // namespace

TEST(CpuClock, SleepingCostsNoCpuTimeWorkingDoes) {
  const ThreadCpuStopwatch cpu;
  const Stopwatch wall;
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_GE(wall.elapsedSeconds(), 0.2);
  EXPECT_LT(cpu.elapsedSeconds(), 0.05);
  spinFor(0.1);
  EXPECT_GE(cpu.elapsedSeconds(), 0.1);
  EXPECT_GE(processCpuSeconds(), cpu.elapsedSeconds());
}

TEST(CpuClock, ReadFromAnotherThreadGivesTheOwnersTime) {
  // The stopwatch stays bound to the thread that made it (a checker thread may read it).
  const ThreadCpuStopwatch owner;
  spinFor(0.1);
  double seen = -1.0;
  std::thread other([&]() {
    spinFor(0.2);  // the other thread's own work must not count
    seen = owner.elapsedSeconds();
  });
  other.join();
  EXPECT_GE(seen, 0.1);
  EXPECT_LT(seen, 0.19);
}

class BudgetClocks : public ::testing::TestWithParam<std::string> {};

TEST_P(BudgetClocks, AnUnsolvableProblemUsesTheWholeBudgetOnItsClock) {
  const mapping::GridMap map = walledOff();
  BasePlannerConfig cfg;
  cfg.planner = "rrtconnect";
  cfg.reachability_check = false;  // the wall is provably closed; use the budget anyway
  cfg.time_budget_s = 0.3;
  cfg.time_budget_clock = GetParam();
  cfg.seed = 3;
  const BasePlanner planner(kModel, cfg);
  const FootprintChecker checker(map);
  const ThreadCpuStopwatch cpu;  // plan() runs OMPL on this thread
  const PlanResult r = planner.plan(checker, Pose2(8, 15, 0), {30, 15});
  const double used_cpu = cpu.elapsedSeconds();
  ASSERT_EQ(r.status, PlanStatus::NoPath) << r.message;
  EXPECT_NE(r.message.find(GetParam() + " time"), std::string::npos) << r.message;
  // Both figures are reported; wall time is never less than the thread's CPU time.
  EXPECT_GT(r.t_plan_cpu_s, 0.0);
  EXPECT_GE(r.t_plan_s + 1e-3, r.t_plan_cpu_s);
  EXPECT_LE(r.t_plan_cpu_s, used_cpu + 1e-3);
  if (GetParam() == "cpu") {
    EXPECT_GE(r.t_plan_cpu_s, 0.3);
    EXPECT_GE(used_cpu, 0.3);
  } else {
    EXPECT_GE(r.t_plan_s, 0.3);
  }
  EXPECT_GE(r.t_total_s, r.t_plan_s);
}

INSTANTIATE_TEST_SUITE_P(Both, BudgetClocks, ::testing::Values("cpu", "wall"));

TEST(BudgetClocks, CpuTimeUntilTheFirstSolutionIsReported) {
  std::vector<plantest::Circle> c = {{25, 15, 0.3}, {16, 15, 0.3}, {16, 13.5, 0.3}, {16, 16.5, 0.3}};
  const mapping::GridMap map = circleMap(40, 30, 0.2, c);
  BasePlannerConfig cfg;
  cfg.planner = "rrtstar";
  cfg.direct_connection = false;
  cfg.time_budget_s = 0.5;
  cfg.seed = 5;
  const PlanResult r = BasePlanner(kModel, cfg).plan(map, Pose2(6, 15, 0.0), {25, 15});
  ASSERT_TRUE(r.success()) << r.message;
  EXPECT_GT(r.t_init_cpu_s, 0.0);
  EXPECT_LE(r.t_init_cpu_s, r.t_plan_cpu_s);
  EXPECT_LE(r.t_init_cpu_s, r.t_init_s + 1e-3);
}

TEST(BudgetClocks, WallCapStopsACpuBudget) {
  const mapping::GridMap map = walledOff();
  BasePlannerConfig cfg;
  cfg.planner = "rrtconnect";
  cfg.reachability_check = false;
  cfg.time_budget_s = 30.0;  // CPU time: would take at least 30 s
  cfg.wall_time_limit_s = 0.2;
  const PlanResult r = BasePlanner(kModel, cfg).plan(map, Pose2(8, 15, 0), {30, 15});
  EXPECT_EQ(r.status, PlanStatus::NoPath);
  EXPECT_LT(r.t_plan_s, 5.0);
  EXPECT_GE(r.t_plan_s, 0.2);
}

TEST(BudgetClocks, ConfigNamesTheClock) {
  BasePlannerConfig cfg;
  EXPECT_EQ(cfg.time_budget_clock, "cpu");  // the paper's t_cpu
  cfg.time_budget_clock = "gpu";
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg.time_budget_clock = "wall";
  cfg.wall_time_limit_s = -1.0;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  const auto back = configFromYaml<BasePlannerConfig>("time_budget_clock: wall\nwall_time_limit_s: 2.5\n");
  EXPECT_EQ(back.time_budget_clock, "wall");
  EXPECT_DOUBLE_EQ(back.wall_time_limit_s, 2.5);
}
