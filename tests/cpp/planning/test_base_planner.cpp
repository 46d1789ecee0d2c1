#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/approach_swings.hpp"
#include "sylva/planning/base_planner.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"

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

TEST(BasePlanner, AReferenceHeadingsFailedAttemptIsMergedIntoTheStartsOne) {
  // The tree inside a closed ring of trunks (10 m radius), the start outside: the candidates
  // around the reference heading and those around the start's heading both fit inside the
  // ring and neither set can be reached. The merged result is the start heading's attempt
  // with both counted: two attempts, proven unreachable only because both sets are, and the
  // reference's failure named in the message.
  std::vector<plantest::Circle> ring;
  const Eigen::Vector2d tree(40, 15);
  for (int k = 0; k < 180; ++k) {
    const double a = 2.0 * M_PI * k / 180.0;
    ring.push_back({tree.x() + 10.0 * std::cos(a), tree.y() + 10.0 * std::sin(a), 0.3});
  }
  const mapping::GridMap map = circleMap(60, 30, 0.2, ring);
  BasePlannerConfig cfg = quickConfig("hybrid_astar", true);
  cfg.approach.num_headings = 8;
  ASSERT_TRUE(cfg.reachability_check);
  const BasePlanner planner(kModel, cfg);
  const FootprintChecker checker(map);
  const Pose2 start(8, 15, 0.0);
  const PlanResult own = planner.plan(checker, start, tree);
  ASSERT_EQ(own.status, PlanStatus::NoPath) << own.message;
  ASSERT_TRUE(own.proven_unreachable) << own.message;
  ASSERT_GT(own.approach.poses.size(), 0u);
  const double turned = M_PI / 8.0;
  const PlanResult merged = planner.plan(checker, start, tree, turned);
  EXPECT_EQ(merged.status, PlanStatus::NoPath);
  EXPECT_EQ(merged.attempts, 2);
  EXPECT_TRUE(merged.proven_unreachable) << merged.message;
  EXPECT_DOUBLE_EQ(merged.candidates_yaw_rad, 0.0);  // the start heading's attempt is the result
  EXPECT_NE(merged.message.find("the candidates around the reference heading"), std::string::npos) << merged.message;
  EXPECT_NE(merged.message.find(std::to_string(turned)), std::string::npos) << merged.message;
  EXPECT_NE(merged.message.find("no_path"), std::string::npos) << merged.message;
  // The merged clock covers both attempts' candidate generation.
  EXPECT_GT(merged.t_approach_s, 0.0);
  EXPECT_GE(merged.t_total_s, merged.t_approach_s);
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

namespace {
// A tree in the open at (15, 15) with a neighbour at (20, 18): from a few candidates the
// mission's scan over +-90 deg reaches only part of its stations (ApproachPoseResult::
// part_scan_poses), from most the whole sweep.
struct PartScanScene {
  mapping::GridMap map = circleMap(30, 30, 0.1, {{15, 15, 0.2}, {20, 18, 0.2}});
  Eigen::Vector2d tree{15.0, 15.0};
  std::shared_ptr<const GrabManoeuvreChecker> grab = std::make_shared<const GrabManoeuvreChecker>(
      kModel, std::vector<Trunk>{{{15, 15}, 0.2, 15.0, 0.0}, {{20, 18}, 0.2, 15.0, 0.0}});

  // The mission's planner with the swing check over the wide sweep, the slab and approach
  // footprint on the trunks alone (the walls below are drive-layer obstacles only).
  BasePlanner planner(const BasePlannerConfig& cfg) const {
    BasePlanner p(kModel, cfg);
    ApproachSwingConfig sc;
    sc.station_offsets_rad = scanStationOffsets(7, M_PI / 2.0, 0.0);
    p.approachPoseGenerator().setGrabChecker(grab);
    p.approachPoseGenerator().setSwingCheck(
        std::make_shared<const ApproachSwingCheck>(grab, machine::HeapKinematics(), map, sc));
    p.approachPoseGenerator().setReachabilityChecker(std::make_shared<const FootprintChecker>(map));
    return p;
  }
};

// A closed wall 0.3 m thick around the path footprint at `pose`, 0.3 m clear of it.
void wallAround(mapping::GridMap& map, const Pose2& pose) {
  Eigen::Vector2d lo, hi;
  kModel.pathFootprint().boundingBox(lo, hi);
  mapping::Layer& occ = map.get("occupancy");
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d q = pose.inverse().transform(map.position(mapping::CellIndex(ix, iy)));
      const bool outer = (q.array() >= lo.array() - 0.6).all() && (q.array() <= hi.array() + 0.6).all();
      const bool inner = (q.array() >= lo.array() - 0.3).all() && (q.array() <= hi.array() + 0.3).all();
      if (outer && !inner) occ(iy, ix) = 1.0f;
    }
}

bool samePose(const Pose2& a, const Pose2& b) {
  return std::hypot(a.x - b.x, a.y - b.y) < 1e-9 && std::abs(wrapAngle(a.yaw_rad - b.yaw_rad)) < 1e-9;
}
}  // namespace

// No path to a pose with the mission's whole scan: the planner plans to the poses it scans
// from with part of its stations (the fallback), and says how many candidate sets it tried.
TEST(BasePlanner, ThePartScanPosesAreTheFallbackWhenNoWholeSweepPoseIsReached) {
  const PartScanScene scene;
  BasePlannerConfig cfg = HarvestPlannerConfig::defaultPlanner();
  cfg.occupancy = OccupancyConfig{};  // the scene's "occupancy" layer
  BasePlanner open = scene.planner(cfg);
  const Pose2 outside(6.0, 15.0, 0.0);
  const ApproachPoseResult sets = open.approachPoseGenerator().generate(FootprintChecker(scene.map), scene.tree, outside);
  ASSERT_FALSE(sets.poses.empty());
  ASSERT_FALSE(sets.part_scan_poses.empty());
  // In the open the whole-sweep poses are planned to first and reached.
  const PlanResult first = open.plan(scene.map, outside, scene.tree);
  ASSERT_TRUE(first.success()) << first.message;
  EXPECT_EQ(first.attempts, 1);
  // Walled in at a part-scan pose: no whole-sweep pose is reached (not even the
  // footprint's disc gets out), the part-scan pose is.
  const Pose2 part = sets.part_scan_poses.front();
  mapping::GridMap walled = scene.map;
  wallAround(walled, part);
  const PlanResult r = scene.planner(cfg).plan(walled, part, scene.tree);
  ASSERT_TRUE(r.success()) << r.message;
  EXPECT_EQ(r.attempts, 2);
  EXPECT_TRUE(samePose(r.approach_pose, part));
  EXPECT_FALSE(r.approach.poses.empty());
  EXPECT_FALSE(r.proven_unreachable);
  bool offered = false;
  for (const Pose2& p : r.approach.part_scan_poses) offered = offered || samePose(p, part);
  EXPECT_TRUE(offered);
}

// The part-scan fallback's "proven unreachable" holds only when both candidate sets were
// proven so: a whole-sweep set the budget ran out on is not (MissionPlanner retries such a
// leg with its full budget).
TEST(BasePlanner, ProvenUnreachableOnlyWhenBothCandidateSetsAreProven) {
  const PartScanScene scene;
  BasePlannerConfig cfg = HarvestPlannerConfig::defaultPlanner();
  cfg.occupancy = OccupancyConfig{};  // the scene's "occupancy" layer
  const Pose2 outside(6.0, 15.0, 0.0);
  const ApproachPoseResult sets =
      scene.planner(cfg).approachPoseGenerator().generate(FootprintChecker(scene.map), scene.tree, outside);
  // One part-scan pose, walled in: the disc cannot get from the start to it. (A heuristic
  // takes out the other part-scan poses, which the walls of one would cut through.)
  ASSERT_FALSE(sets.part_scan_poses.empty());
  const Pose2 part = sets.part_scan_poses.front();
  const std::vector<Pose2> others(sets.part_scan_poses.begin() + 1, sets.part_scan_poses.end());
  auto planner = [&](const BasePlannerConfig& c) {
    BasePlanner p = scene.planner(c);
    p.approachPoseGenerator().addHeuristic("one_part_scan_pose", [others](const Pose2& q, const Eigen::Vector2d&,
                                                                          const Pose2&) {
      return std::none_of(others.begin(), others.end(), [&](const Pose2& o) { return samePose(o, q); });
    });
    return p;
  };
  mapping::GridMap walled = scene.map;
  wallAround(walled, part);
  const PlanResult reached = planner(cfg).plan(walled, outside, scene.tree);
  ASSERT_TRUE(reached.success()) << reached.message;
  ASSERT_EQ(reached.approach.part_scan_poses.size(), 1u);
  EXPECT_TRUE(samePose(reached.approach.part_scan_poses.front(), part));
  // No time to search: the whole-sweep poses are not reached, and nothing proved them
  // unreachable; the part-scan pose is proven so.
  cfg.direct_connection = false;
  cfg.time_budget_s = 1e-6;
  const PlanResult r = planner(cfg).plan(walled, outside, scene.tree);
  ASSERT_EQ(r.status, PlanStatus::NoPath) << r.message;
  EXPECT_EQ(r.attempts, 2);
  EXPECT_NE(r.message.find("inscribed disc"), std::string::npos) << r.message;  // the part-scan set's proof
  EXPECT_NE(r.message.find("whole scan first"), std::string::npos) << r.message;
  EXPECT_FALSE(r.proven_unreachable) << r.message;
  // Walled in away from the tree: neither set is reached by the disc, both proven.
  const Pose2 boxed(5.0, 5.0, 0.0);
  wallAround(walled, boxed);
  const PlanResult both = planner(cfg).plan(walled, boxed, scene.tree);
  ASSERT_EQ(both.status, PlanStatus::NoPath) << both.message;
  EXPECT_EQ(both.attempts, 2);
  EXPECT_TRUE(both.proven_unreachable) << both.message;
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
