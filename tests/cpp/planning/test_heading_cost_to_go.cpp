// The heading- and footprint-aware coarse cost-to-go of hybrid A* (heading_cost_to_go.hpp):
// what it knows that the 2-D cost-to-go does not, and what it saves on a pocket of trunks.
#include <gtest/gtest.h>

#include <ompl/base/SpaceInformation.h>

#include <cmath>
#include <memory>
#include <vector>

#include "../../../cpp/src/planning/heading_cost_to_go.hpp"
#include "../../../cpp/src/planning/hybrid_astar.hpp"
#include "../../../cpp/src/planning/rs_motion.hpp"
#include "planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/base_planner.hpp"

using namespace sylva;
using namespace sylva::planning;
using sylva::planning::plantest::circleMap;

namespace {
const machine::MachineModel kModel = machine::MachineModel::heapDefault();

// Trunks of radius 0.3 m every 0.5 m from (x0, y0) to (x1, y1): a wall the footprint cannot cross.
void wall(std::vector<plantest::Circle>& c, double x0, double y0, double x1, double y1) {
  const double n = std::ceil(std::hypot(x1 - x0, y1 - y0) / 0.5);
  for (int i = 0; i <= static_cast<int>(n); ++i) c.push_back({x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n, 0.3});
}

// A pocket of trunks open towards -x around a machine at (12, 20) facing its closed end,
// and the tree's candidates 12 m ahead beyond that end, all facing back at it: the way is to
// back out and drive round the pocket, turning twice, several times what the 2-D cost-to-go says.
mapping::GridMap pocketMap() {
  std::vector<plantest::Circle> c;
  wall(c, 7.5, 22.2, 16.5, 22.2);
  wall(c, 7.5, 17.8, 16.5, 17.8);
  wall(c, 16.5, 17.8, 16.5, 22.2);
  return circleMap(40, 40, 0.1, c);
}
const Pose2 kPocketStart(12, 20, 0.0);
std::vector<Pose2> pocketGoals() { return {{24, 20, M_PI}, {24, 20, M_PI - 0.2}, {24, 20, 0.2 - M_PI}, {24.5, 19.5, M_PI}}; }

// hybridAStar as BasePlanner sets it up (Reeds-Shepp space, motions checked at res / 2).
detail::HybridAStarOutcome search(const FootprintChecker& checker, const FootprintShape& shape,
                                  std::size_t heading_cost_after) {
  const double rho = kModel.turning_radius_m;
  auto space = std::make_shared<detail::RsSpace>(rho);
  ompl::base::RealVectorBounds bounds(2);
  bounds.setLow(0, checker.minCorner().x());
  bounds.setLow(1, checker.minCorner().y());
  bounds.setHigh(0, checker.maxCorner().x());
  bounds.setHigh(1, checker.maxCorner().y());
  space->setBounds(bounds);
  auto si = std::make_shared<ompl::base::SpaceInformation>(space);
  si->setStateValidityChecker([&](const ompl::base::State* s) {
    const auto* se2 = s->as<ompl::base::SE2StateSpace::StateType>();
    return checker.isFree(shape, Pose2(se2->getX(), se2->getY(), se2->getYaw()));
  });
  const double step = 0.5 * checker.resolution();
  si->setStateValidityCheckingResolution(std::min(1.0, step / space->getMaximumExtent()));
  si->setMotionValidator(std::make_shared<detail::RsMotionValidator>(si, space, 0.1, detail::checkSubdivision(0.1, step)));
  si->setup();
  detail::HybridAStarParams p;
  p.step_m = 0.75;
  p.improve_expansions = 4000;
  p.heading_cost_after = heading_cost_after;
  return detail::hybridAStar(si, checker, shape, rho, kPocketStart, pocketGoals(), p, [] { return false; });
}
}  // namespace

TEST(HeadingCostToGo, KnowsTheHeadingTheTwoDimensionalCostToGoIgnores) {
  // Open ground, a goal 15 m ahead facing +x: from the start facing it the cost is about
  // the distance; turned round it is at least rho pi (a half turn takes that much arc),
  // where the 2-D cost-to-go gives both the distance.
  const mapping::GridMap map = circleMap(60, 40, 0.1, {{55, 35, 0.3}});
  const FootprintChecker checker(map);
  const FootprintShape shape(kModel.pathFootprint());
  const double rho = kModel.turning_radius_m;
  const Pose2 facing(15, 20, 0.0), away(15, 20, M_PI);
  const detail::HeadingCostToGo table(checker, shape, rho, away, {Pose2(30, 20, 0.0)});
  ASSERT_TRUE(table.usable());
  EXPECT_NEAR(table.at(facing, 0), 15.0, 2.0 * table.stepLength());
  EXPECT_GE(table.at(away, 0), rho * M_PI - table.stepLength());
  EXPECT_GT(table.at(away, 0), table.at(facing, 0) + 5.0);
  // The last motion's direction: continuing forward is free, turning it round costs a cusp.
  EXPECT_LE(table.at(facing, 1), table.at(facing, -1));
}

TEST(HeadingCostToGo, SaysNothingWhenTheCoarseLatticeCannotLeaveTheStart) {
  // The start boxed in by a ring of trunks: no coarse state outside it is reached, the
  // table is not usable and at() is 0 (the 2-D cost-to-go alone then).
  std::vector<plantest::Circle> c;
  wall(c, 8, 17.5, 16, 17.5);
  wall(c, 8, 22.5, 16, 22.5);
  wall(c, 8, 17.5, 8, 22.5);
  wall(c, 16, 17.5, 16, 22.5);
  const mapping::GridMap map = circleMap(40, 40, 0.1, c);
  const FootprintChecker checker(map);
  const FootprintShape shape(kModel.pathFootprint());
  const detail::HeadingCostToGo table(checker, shape, kModel.turning_radius_m, Pose2(12, 20, 0.0), {Pose2(30, 20, 0.0)});
  EXPECT_FALSE(table.usable());
  EXPECT_EQ(table.at(Pose2(30, 20, 0.0), 0), 0.0);
}

TEST(HeadingCostToGo, RejectsBadParameters) {
  const mapping::GridMap map = circleMap(20, 20, 0.1, {{18, 18, 0.3}});
  const FootprintChecker checker(map);
  const FootprintShape shape(kModel.pathFootprint());
  detail::HeadingCostToGoParams p;
  p.cell_m = 0.0;
  EXPECT_THROW(detail::HeadingCostToGo(checker, shape, 8.3, Pose2(5, 10, 0), {Pose2(15, 10, 0)}, p), InvalidArgument);
  p = {};
  p.headings = 2;
  EXPECT_THROW(detail::HeadingCostToGo(checker, shape, 8.3, Pose2(5, 10, 0), {Pose2(15, 10, 0)}, p), InvalidArgument);
  BasePlannerConfig cfg;
  cfg.lattice_heading_cost_after = -1;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
}

TEST(HeadingCostToGo, CutsTheExpansionsOfAPocketOfTrunks) {
  const mapping::GridMap map = pocketMap();
  const FootprintChecker checker(map);
  const FootprintShape shape(kModel.pathFootprint());
  const detail::HybridAStarOutcome plain = search(checker, shape, 0);
  const std::size_t after = static_cast<std::size_t>(BasePlannerConfig{}.lattice_heading_cost_after);
  const detail::HybridAStarOutcome guided = search(checker, shape, after);
  ASSERT_TRUE(plain.found);
  ASSERT_TRUE(guided.found);
  EXPECT_EQ(plain.heading_cost_states, 0u);
  EXPECT_GT(guided.heading_cost_states, 0u);
  std::printf("pocket: expansions to the first solution %zu -> %zu, in all %zu -> %zu, cost %.2f -> %.2f, coarse states %zu\n",
              plain.first_expansions, guided.first_expansions, plain.expansions, guided.expansions, plain.cost,
              guided.cost, guided.heading_cost_states);
  // Once built (after `after` expansions, as many as the plain search spent too), the guide
  // finds the way out of the pocket with a fraction of the expansions the plain search
  // needed on from there; the anytime phase after it prunes on the 2-D cost-to-go only, so
  // it may run its budget, but not past the plain search's total here, on a path no dearer.
  ASSERT_GT(plain.first_expansions, after);
  EXPECT_LT(guided.first_expansions - after, (plain.first_expansions - after) / 3);
  EXPECT_LE(guided.expansions, plain.expansions);
  EXPECT_LE(guided.cost, 1.1 * plain.cost);
}

TEST(HeadingCostToGo, CoversTheBoxOfTheStartAndGoalsNotTheWholeMap) {
  // A 300 m map (as large as the airborne real scan's): the grid is the box of the start and
  // the goal grown by the margin, not the map, and the cost it gives is the same as on a
  // map the margin covers whole.
  const double rho = kModel.turning_radius_m;
  const FootprintShape shape(kModel.pathFootprint());
  const Pose2 start(150, 150, M_PI), goal(165, 150, 0.0);
  const mapping::GridMap large = circleMap(300, 300, 0.5, {{290, 290, 0.3}});
  const FootprintChecker large_checker(large);
  const detail::HeadingCostToGo bounded(large_checker, shape, rho, start, {goal});
  ASSERT_TRUE(bounded.usable());
  detail::HeadingCostToGoParams p;
  const std::size_t box_states = static_cast<std::size_t>(std::ceil((15.0 + 2.0 * p.grid_margin_m) / p.cell_m) + 1) *
                                 static_cast<std::size_t>(std::ceil(2.0 * p.grid_margin_m / p.cell_m) + 1) *
                                 static_cast<std::size_t>(p.headings);
  EXPECT_LE(bounded.gridStates(), box_states);
  EXPECT_LT(bounded.gridStates(), 300u * 300u * static_cast<std::size_t>(p.headings) / 5);
  // The same start and goal 100 m nearer a corner of a 115 x 100 m map, which the margin covers whole.
  const mapping::GridMap small = circleMap(115, 100, 0.5, {{112, 97, 0.3}});
  const FootprintChecker small_checker(small);
  const Pose2 s2(start.x - 100, start.y - 100, start.yaw_rad), g2(goal.x - 100, goal.y - 100, goal.yaw_rad);
  const detail::HeadingCostToGo whole(small_checker, shape, rho, s2, {g2});
  ASSERT_TRUE(whole.usable());
  EXPECT_EQ(whole.gridStates(), 115u * 100u * static_cast<std::size_t>(p.headings));
  EXPECT_NEAR(bounded.at(start, 0), whole.at(s2, 0), 1e-3);
  EXPECT_GE(bounded.at(start, 0), rho * M_PI - bounded.stepLength());
  p.grid_margin_m = -1.0;
  EXPECT_THROW(detail::HeadingCostToGo(small_checker, shape, rho, s2, {g2}, p), InvalidArgument);
}
