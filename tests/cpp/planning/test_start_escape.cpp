// A start inside the drive layer's margin around a trunk (the machine stopped a little off
// its approach pose): every plan drives out of the margin first, never nearer to an obstacle
// than the start, on maps whose occupancy comes from the real traversability filter (the
// step halo around each trunk and rock), through plan(), planMission() and checkStartPose().
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mapping/map_corrections.hpp"
#include "sylva/mapping/obstacle_layers.hpp"
#include "sylva/mapping/occupancy.hpp"
#include "sylva/mapping/traversability.hpp"
#include "sylva/planning/harvest_planner.hpp"
#include "sylva/planning/mission_planner.hpp"
#include "sylva/planning/start_pose.hpp"

using namespace sylva;
using namespace sylva::planning;

namespace {
const machine::MachineModel kModel = machine::MachineModel::heapDefault();
constexpr double kCell = 0.1;

/// A 40 x 30 m map at 0.1 m whose obstacles are heights: trunks 2 m tall, rocks 0.5 m, the
/// ground flat; traversability and occupancy computed by the mapping module's own filters
/// (so each obstacle carries the step filter's halo), and the stem layer holding `stems`
/// (the detection's discs, which may be off the true trunks).
mapping::GridMap steppedMap(const std::vector<plantest::Circle>& trunks, const std::vector<plantest::Circle>& rocks,
                            const std::vector<plantest::Circle>& stems,
                            const mapping::MapCorrections* corrections = nullptr) {
  mapping::GridMap map(Eigen::Vector2d(0, 0), kCell, 400, 300);
  mapping::Layer& z = map.add(mapping::layers::kElevation, 0.0f);
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d p = map.position(mapping::CellIndex(ix, iy));
      for (const auto& t : trunks)
        if (std::hypot(p.x() - t.x, p.y() - t.y) <= t.r) z(iy, ix) = 2.0f;
      for (const auto& r : rocks)
        if (std::hypot(p.x() - r.x, p.y() - r.y) <= r.r) z(iy, ix) = 0.5f;
    }
  mapping::Traversability().compute(map, corrections);
  mapping::Occupancy().compute(map, corrections);
  std::vector<mapping::KnownStem> known;
  for (const auto& s : stems) known.push_back({Eigen::Vector2d(s.x, s.y), 2.0 * s.r});
  map.add("stem", 0.0f);
  mapping::markStems(map, known, "stem");
  return map;
}

HarvestPlannerConfig quickConfig() { return plantest::quickHarvestConfig(); }

/// Gap (m) between the footprint placed at `pose` and a circle: negative when they overlap.
double gap(const Polygon2& footprint, const Pose2& pose, const plantest::Circle& c) {
  const Polygon2 placed = footprint.transformed(pose);
  const Eigen::Vector2d centre(c.x, c.y);
  return (placed.contains(centre) ? -1.0 : 1.0) * placed.distanceToBoundary(centre) - c.r;
}

/// The least gap to `c` over the dense poses of a path.
double minGap(const std::vector<Pose2>& poses, const plantest::Circle& c) {
  const Polygon2 footprint = kModel.pathFootprint();
  double least = std::numeric_limits<double>::infinity();
  for (const Pose2& p : poses) least = std::min(least, gap(footprint, p, c));
  return least;
}

// The machine beside a trunk: the footprint's side (y = 15 + 1.2) 0.22 m from its bark.
const Pose2 kStart(10.0, 15.0, 0.0);
const plantest::Circle kBeside{10.5, 15.0 + 1.2 + 0.22 + 0.2, 0.2};
const plantest::Circle kTree{24.0, 15.0, 0.2};
const Eigen::Vector2d kTreeXy(kTree.x, kTree.y);

/// The plan from kStart: out of the margin first, then on to the tree, never nearer to
/// `obstacle` than the start stood (less a cell: the clearance is the cell centres').
void expectEscapeClearOf(const HarvestPlanner& planner, const PlanResult& r, const plantest::Circle& obstacle) {
  ASSERT_TRUE(r.success()) << r.message;
  EXPECT_GT(r.start_escape_m, 0.0);
  EXPECT_LE(r.start_escape_m, planner.config().planner.start_escape_max_m);
  const std::vector<Pose2> poses = r.densePath();
  ASSERT_GE(poses.size(), 2u);
  EXPECT_NEAR(poses.front().x, kStart.x, 1e-9);
  EXPECT_NEAR(poses.front().y, kStart.y, 1e-9);
  EXPECT_NEAR(poses.back().x, r.approach_pose.x, 1e-9);
  EXPECT_NEAR(poses.back().y, r.approach_pose.y, 1e-9);
  const double start_gap = gap(kModel.pathFootprint(), kStart, obstacle);
  EXPECT_GE(minGap(poses, obstacle), start_gap - kCell) << "start gap " << start_gap;
  // Past the escape every pose is the drive layer's own.
  double driven = 0.0;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (i > 0) driven += std::hypot(poses[i].x - poses[i - 1].x, poses[i].y - poses[i - 1].y);
    if (driven > r.start_escape_m + 1e-9) {
      ASSERT_TRUE(planner.basePlanner().isPoseFree(planner.driveChecker(), poses[i])) << "pose " << i;
    }
  }
  EXPECT_NEAR(driven, r.d_final_m, 0.05);
}
}  // namespace

TEST(StartEscape, AStartInATrunksStepHaloDrivesOutNeverNearerToTheTrunk) {
  const mapping::GridMap map = steppedMap({kBeside, kTree}, {}, {kBeside, kTree});
  const HarvestPlanner planner(kModel, map, quickConfig());
  const Polygon2 at_start = kModel.pathFootprint().transformed(kStart);
  // The drive layer refuses the start (the halo and the stem margin reach under it); the
  // contact layer does not, and measures about the true gap.
  ASSERT_FALSE(planner.basePlanner().isPoseFree(planner.driveChecker(), kStart));
  ASSERT_NE(planner.contactChecker(), nullptr);
  EXPECT_EQ(planner.contactChecker()->countObstacleCells(at_start), 0);
  const double clearance = planner.contactChecker()->footprintClearance(at_start, 3.0);
  EXPECT_GT(clearance, 0.0);
  EXPECT_LE(clearance, gap(kModel.pathFootprint(), kStart, kBeside) + kCell);

  HarvestPlannerConfig off = quickConfig();
  off.planner.start_escape_max_m = 0.0;
  EXPECT_EQ(HarvestPlanner(kModel, map, off).plan(kStart, kTreeXy).status, PlanStatus::InvalidStart);

  expectEscapeClearOf(planner, planner.plan(kStart, kTreeXy), kBeside);
  // The same through the other planner call (the target selection's budget).
  expectEscapeClearOf(planner, planner.plan(kStart, kTreeXy, quickConfig().planner), kBeside);

  // planMission: its cost and leg planners escape as plan() does.
  MissionPlannerConfig mission;
  mission.planner = quickConfig().planner;
  const MissionPlan mp = planner.planMission(kStart, {kTreeXy}, mission);
  ASSERT_EQ(mp.order.size(), 1u) << (mp.skipped.empty() ? "" : mp.skipped.front().reason);
  expectEscapeClearOf(planner, mp.legs.front(), kBeside);

  // The operator's start: valid, and it says the plans drive out of the margin first.
  const StartPoseCheck check = checkStartPose(planner, kStart);
  EXPECT_TRUE(check.ok) << check.detail;
  EXPECT_TRUE(check.in_margin);
  EXPECT_GT(check.escape_m, 0.0);
  EXPECT_NE(check.detail.find("out of the margin"), std::string::npos) << check.detail;
  // Without a drive long enough to leave the margin it is refused, with the reason.
  HarvestPlannerConfig short_escape = quickConfig();
  short_escape.planner.start_escape_max_m = 0.1;  // below one 0.3 m primitive
  const StartPoseCheck refused = checkStartPose(HarvestPlanner(kModel, map, short_escape), kStart);
  EXPECT_FALSE(refused.ok);
  EXPECT_EQ(refused.reason, "in_collision");
  EXPECT_TRUE(refused.in_margin);
  EXPECT_NE(refused.detail.find("no drive of up to 0.10 m"), std::string::npos) << refused.detail;
}

TEST(StartEscape, ARockBesideTheStemStaysAnObstacleAndIsNeverCrossed) {
  // A 0.12 m rock, 0.5 m high, 0.3 m beside the trunk's bark (inside the trunk's step halo),
  // nearer to the machine's path out than the trunk itself.
  const plantest::Circle rock{kBeside.x + kBeside.r + 0.3 + 0.12, kBeside.y - 0.05, 0.12};
  const mapping::GridMap map = steppedMap({kBeside, kTree}, {rock}, {kBeside, kTree});
  const HarvestPlanner planner(kModel, map, quickConfig());
  const FootprintChecker& contact = *planner.contactChecker();
  EXPECT_TRUE(contact.isObstacleAt(Eigen::Vector2d(rock.x, rock.y)));
  // So is a lone rock of the same size in the open, and the halo around both is gone.
  const mapping::GridMap lone_map = steppedMap({kTree}, {{20.0, 8.0, 0.12}}, {kTree});
  const HarvestPlanner lone(kModel, lone_map, quickConfig());
  EXPECT_TRUE(lone.contactChecker()->isObstacleAt(Eigen::Vector2d(20.0, 8.0)));
  EXPECT_FALSE(lone.contactChecker()->isObstacleAt(Eigen::Vector2d(20.0 + 0.12 + 0.25, 8.0)));
  EXPECT_TRUE(lone.driveChecker().isObstacleAt(Eigen::Vector2d(20.0 + 0.12 + 0.25, 8.0)));

  const PlanResult r = planner.plan(kStart, kTreeXy);
  expectEscapeClearOf(planner, r, kBeside);
  ASSERT_TRUE(r.success());
  const double rock_gap = gap(kModel.pathFootprint(), kStart, rock);
  EXPECT_GE(minGap(r.densePath(), rock), std::min(rock_gap, gap(kModel.pathFootprint(), kStart, kBeside)) - kCell);
  EXPECT_GT(minGap(r.densePath(), rock), 0.0);
}

TEST(StartEscape, AnOperatorsNoGoStripBesideTheStartStaysAnObstacleAndIsNeverCrossed) {
  // A 0.2 m strip the operator marked not traversable along the machine's other side
  // (y 13.8), 0.25 m from its cell centres to the footprint: as narrow as that, an erosion
  // by the step filter's patch would take it off the contact layer.
  const double x0 = 4.0, x1 = 12.0, y0 = 13.4, y1 = 13.6;
  mapping::MapCorrections corrections;
  corrections.add(Polygon2(std::vector<Eigen::Vector2d>{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}),
                  mapping::CorrectionMode::NotTraversable, "no-go strip");
  const mapping::GridMap map = steppedMap({kBeside, kTree}, {}, {kBeside, kTree}, &corrections);
  const HarvestPlanner planner(kModel, map, quickConfig());
  const FootprintChecker& contact = *planner.contactChecker();
  std::vector<Eigen::Vector2d> strip;
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d p = map.position(mapping::CellIndex(ix, iy));
      if (p.x() > x0 && p.x() < x1 && p.y() > y0 && p.y() < y1) {
        strip.push_back(p);
        ASSERT_TRUE(contact.isObstacleCell(ix, iy)) << p.transpose();
      }
    }
  ASSERT_FALSE(strip.empty());
  const PlanResult r = planner.plan(kStart, kTreeXy);
  expectEscapeClearOf(planner, r, kBeside);
  ASSERT_TRUE(r.success());
  const Polygon2 footprint = kModel.pathFootprint();
  auto stripGap = [&](const Pose2& pose) {
    double least = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector2d& c : strip) least = std::min(least, gap(footprint, pose, {c.x(), c.y(), 0.0}));
    return least;
  };
  // Along the escape no nearer than the start (less a cell); after it the drive layer's own
  // check, which keeps the footprint off the strip's cells.
  const double start_gap = stripGap(kStart);
  const std::vector<Pose2> poses = r.densePath();
  double driven = 0.0;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (i > 0) driven += std::hypot(poses[i].x - poses[i - 1].x, poses[i].y - poses[i - 1].y);
    if (driven <= r.start_escape_m + 1e-9) {
      ASSERT_GE(stripGap(poses[i]), start_gap - kCell) << "escape pose " << i;
    }
    ASSERT_GT(stripGap(poses[i]), 0.0) << "pose " << i;
  }
}

TEST(StartEscape, ADetectedStemOffTheTrueTrunkLeavesTheTrunkAnObstacle) {
  // The detection put the stem 0.1 m off the trunk's axis and 3 cm thinner: the trunk's own
  // step (in the occupancy) keeps every cell of the true trunk an obstacle of the contact
  // layer, and the escape keeps its distance to the true trunk.
  const plantest::Circle detected{kBeside.x + 0.08, kBeside.y + 0.06, kBeside.r - 0.03};
  const mapping::GridMap map = steppedMap({kBeside, kTree}, {}, {detected, kTree});
  const HarvestPlanner planner(kModel, map, quickConfig());
  const FootprintChecker& contact = *planner.contactChecker();
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d p = map.position(mapping::CellIndex(ix, iy));
      if (std::hypot(p.x() - kBeside.x, p.y() - kBeside.y) <= kBeside.r) {
        ASSERT_TRUE(contact.isObstacleCell(ix, iy)) << p.transpose();
      }
    }
  expectEscapeClearOf(planner, planner.plan(kStart, kTreeXy), kBeside);
}

TEST(StartEscape, AStartOnTheTrunkItselfIsNoStartEvenWithTheEscape) {
  const plantest::Circle under{10.5, 15.0 + 1.2 - 0.1, 0.2};
  const mapping::GridMap map = steppedMap({under, kTree}, {}, {under, kTree});
  const HarvestPlanner planner(kModel, map, quickConfig());
  const PlanResult r = planner.plan(kStart, kTreeXy);
  EXPECT_EQ(r.status, PlanStatus::InvalidStart);
  EXPECT_NE(r.message.find("touches the obstacles themselves"), std::string::npos) << r.message;
  EXPECT_EQ(r.start_escape_m, 0.0);
  const StartPoseCheck check = checkStartPose(planner, kStart);
  EXPECT_FALSE(check.ok);
  EXPECT_EQ(check.reason, "in_collision");
  EXPECT_FALSE(check.in_margin);
}

TEST(StartEscape, FootprintClearanceIsTheDistanceToTheNearestObstacleCellCentre) {
  // One obstacle cell (centre 10.05, 10.05); a 1 x 1 m square 0.45 m left of it.
  mapping::GridMap map(Eigen::Vector2d(0, 0), kCell, 200, 200);
  mapping::Layer& occ = map.add("occupancy", 0.0f);
  occ(100, 100) = 1.0f;
  const FootprintChecker checker(map);
  const Polygon2 square(std::vector<Eigen::Vector2d>{{8.6, 9.5}, {9.6, 9.5}, {9.6, 10.5}, {8.6, 10.5}});
  EXPECT_NEAR(checker.footprintClearance(square, 2.0), 0.45, 1e-9);
  EXPECT_NEAR(checker.footprintClearance(square, 0.3), 0.3, 1e-12);  // capped
  const Polygon2 over(std::vector<Eigen::Vector2d>{{9.6, 9.5}, {10.6, 9.5}, {10.6, 10.5}, {9.6, 10.5}});
  EXPECT_EQ(checker.footprintClearance(over, 2.0), 0.0);
  EXPECT_THROW(checker.footprintClearance(square, -1.0), InvalidArgument);
}
