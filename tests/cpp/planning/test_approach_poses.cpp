#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/approach_pose_generator.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"
#include "sylva/planning/map_trunks.hpp"

using namespace sylva;
using namespace sylva::planning;
using sylva::planning::plantest::bruteForceCollides;
using sylva::planning::plantest::circleMap;

namespace {
const machine::MachineModel kModel = machine::MachineModel::heapDefault();
}

TEST(ApproachPoses, GridOfCandidatesAsAlgorithm1) {
  const ApproachPoseGenerator gen(kModel);
  const auto c = gen.candidatesAround(Eigen::Vector2d(10, 10));
  ASSERT_EQ(c.size(), 450u);  // 5 x 18 x 5, the paper's example count
  for (const Pose2& p : c) {
    const double d = std::hypot(p.x - 10, p.y - 10);
    EXPECT_GE(d, 4.0 - 1e-9);
    EXPECT_LE(d, 7.2 + 1e-9);
  }
}

TEST(ApproachPoses, HeadingsFromTheStartYaw) {
  const ApproachPoseConfig cfg;
  EXPECT_TRUE(cfg.headings_from_start);  // the default
  const ApproachPoseGenerator gen(kModel, cfg);
  const double yaw0 = 0.3;
  const auto c = gen.candidatesAround(Eigen::Vector2d(10, 10), yaw0);
  ASSERT_EQ(c.size(), 450u);
  // The K headings of every position are yaw0 + 2 pi k / K: the start heading is one of them.
  for (std::size_t i = 0; i < c.size(); i += 5) {
    for (int k = 0; k < 5; ++k) {
      EXPECT_NEAR(wrapAngle(c[i + static_cast<std::size_t>(k)].yaw_rad - yaw0 - 2.0 * M_PI * k / 5.0), 0.0, 1e-9);
    }
  }
  // The paper's world-fixed set starts at -pi whatever the start yaw.
  ApproachPoseConfig world = cfg;
  world.headings_from_start = false;
  const auto w = ApproachPoseGenerator(kModel, world).candidatesAround(Eigen::Vector2d(10, 10), yaw0);
  EXPECT_NEAR(std::abs(w[0].yaw_rad), M_PI, 1e-9);
  EXPECT_THROW(gen.candidatesAround(Eigen::Vector2d(10, 10), std::nan("")), InvalidArgument);
}

TEST(ApproachPoses, FreeAroundALoneTree) {
  const mapping::GridMap map = circleMap(30, 30, 0.1, {{15, 15, 0.3}});
  const FootprintChecker checker(map);
  const ApproachPoseGenerator gen(kModel);
  const ApproachPoseResult r = gen.generate(checker, {15, 15}, Pose2(3, 15, 0));
  EXPECT_EQ(r.num_candidates, 450u);
  EXPECT_EQ(r.removed_unreachable, 0u);
  EXPECT_EQ(r.removed_in_collision, 0u);
  EXPECT_EQ(r.poses.size(), 450u);
}

TEST(ApproachPoses, CountsAndSurvivorsAreValid) {
  // A cluttered stand: some candidates lose the slab, others the footprint.
  std::vector<plantest::Circle> trees = {{15, 15, 0.3}, {19, 15.5, 0.3}, {12, 18, 0.25}, {15, 10.5, 0.35},
                                        {10, 12, 0.3}, {20, 20, 0.3},   {17, 12, 0.2}};
  const mapping::GridMap map = circleMap(30, 30, 0.1, trees);
  const FootprintChecker checker(map);
  ApproachPoseConfig cfg;
  cfg.use_heading_change_heuristic = true;  // +- 90 deg from the start heading
  ApproachPoseGenerator gen(kModel, cfg);
  int calls = 0;
  gen.addHeuristic("north_half", [&calls](const Pose2& c, const Eigen::Vector2d& t, const Pose2&) {
    ++calls;
    return c.y >= t.y();
  });
  const Pose2 start(3, 15, 0.0);
  const ApproachPoseResult r = gen.generate(checker, {15, 15}, start);
  EXPECT_EQ(r.num_candidates, 450u);
  EXPECT_GT(r.removed_unreachable, 0u);
  EXPECT_GT(r.removed_in_collision, 0u);
  ASSERT_EQ(r.heuristic_names.size(), 2u);
  EXPECT_EQ(r.heuristic_names[0], "heading_change");
  EXPECT_GT(r.removed_per_heuristic[0], 0u);
  EXPECT_EQ(r.removed_by_heuristics, r.removed_per_heuristic[0] + r.removed_per_heuristic[1]);
  EXPECT_EQ(r.num_candidates, r.poses.size() + r.removed_unreachable + r.removed_in_collision +
                                   r.removed_by_heuristics + r.removed_by_grab_check + r.removed_by_swing_check);
  EXPECT_GT(calls, 0);
  for (const Pose2& p : r.poses) {
    EXPECT_TRUE(gen.isReachable(checker, p, {15, 15}));
    EXPECT_FALSE(bruteForceCollides(map, gen.armSlab(p, {15, 15})));
    EXPECT_FALSE(bruteForceCollides(map, kModel.approachFootprint().transformed(p)));
    EXPECT_LE(std::abs(wrapAngle(p.yaw_rad - start.yaw_rad)), M_PI / 2 + 1e-9);
    EXPECT_GE(p.y, 15.0);
  }
  // Deterministic regardless of threads: same call, same survivors.
  const ApproachPoseResult again = gen.generate(checker, {15, 15}, start);
  ASSERT_EQ(again.poses.size(), r.poses.size());
  for (std::size_t i = 0; i < r.poses.size(); ++i) EXPECT_EQ(again.poses[i].x, r.poses[i].x);
  // Algorithm 1's isUseHeuristic switch.
  cfg.use_heuristics = false;
  const ApproachPoseGenerator plain(kModel, cfg);
  const ApproachPoseResult r2 = plain.generate(checker, {15, 15}, start);
  EXPECT_EQ(r2.removed_by_heuristics, 0u);
  EXPECT_GT(r2.poses.size(), r.poses.size());
}

TEST(ApproachPoses, BlockedSlabIsUnreachable) {
  // A trunk between base and target blocks the arm; the footprint itself stays free.
  const mapping::GridMap map = circleMap(30, 30, 0.1, {{15, 15, 0.3}, {12, 15, 0.3}});
  const FootprintChecker checker(map);
  const ApproachPoseGenerator gen(kModel);
  EXPECT_FALSE(gen.isReachable(checker, Pose2(9, 15, M_PI / 2), {15, 15}));
  EXPECT_TRUE(gen.isReachable(checker, Pose2(15, 9, 0.0), {15, 15}));
  EXPECT_FALSE(gen.isReachable(checker, Pose2(15, 6.5, 0.0), {15, 15}));  // 8.5 m: beyond reach
}

TEST(ApproachPoses, GrabManoeuvreCheckWithFcl) {
  const mapping::GridMap map = circleMap(30, 30, 0.1, {{15, 15, 0.3}});
  const FootprintChecker checker(map);
  // A trunk the cabin's retracted arm sweeps through while turning from yaw 0 to face the
  // target north: at 45 deg, 2 m from the slewing axis of the base at (15, 9).
  std::vector<Trunk> trunks = {{{15, 15}, 0.3, 15, 0}, {{15 + 1.6, 9 + 1.6}, 0.2, 15, 0}};
  auto grab = std::make_shared<GrabManoeuvreChecker>(kModel, trunks);
  EXPECT_FALSE(grab->isFree(Pose2(15, 9, 0.0), {15, 15}));
  // Facing the tree already: no turn, the trunk stays beside the arm slab.
  EXPECT_TRUE(grab->isFree(Pose2(15, 9, M_PI / 2), {15, 15}));
  // Alone with the target: free.
  GrabManoeuvreChecker lone(kModel, {trunks[0]});
  EXPECT_TRUE(lone.isFree(Pose2(15, 9, 0.0), {15, 15}));
  // A terrain bump under the extended arm blocks it.
  mapping::GridMap terrain = map;
  mapping::Layer& z = terrain.add("elevation", 0.0f);
  for (int iy = 115; iy < 125; ++iy)
    for (int ix = 145; ix < 155; ++ix) z(iy, ix) = 2.0f;  // around (15, 12)
  GrabManoeuvreChecker bumpy(kModel, {trunks[0]}, &terrain);
  EXPECT_FALSE(bumpy.isFree(Pose2(15, 9, M_PI / 2), {15, 15}));
  // As a candidate test of the generator.
  ApproachPoseGenerator gen(kModel);
  gen.setGrabChecker(grab);
  const ApproachPoseResult r = gen.generate(checker, {15, 15}, Pose2(3, 3, 0));
  EXPECT_GT(r.removed_by_grab_check, 0u);
  for (const Pose2& p : r.poses) EXPECT_TRUE(grab->isFree(p, {15, 15}));
  EXPECT_THROW(GrabManoeuvreChecker(kModel, {{{0, 0}, -1.0, 10, 0}}), InvalidArgument);
}

TEST(ApproachPoses, MapTrunksStandOnTheGroundBesideThem) {
  // A mapped stem: its cells' elevation is raised by the trunk's own returns (3.5 m over
  // ground at -0.2 m, as the mission's maps have it). The trunk stands on the ground beside
  // it, so the cabin turn (1.0-3.2 m above the ground) meets it.
  mapping::GridMap map = circleMap(10, 10, 0.1, {{5, 5, 0.25}});
  map.add("stem", map.get("occupancy"));
  mapping::Layer& z = map.add("elevation", -0.2f);
  const mapping::Layer& stem = map.get("stem");
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix)
      if (stem(iy, ix) >= 0.5f) z(iy, ix) = 3.5f;
  const std::vector<Trunk> trunks = trunksFromStemLayer(map, "stem");
  ASSERT_EQ(trunks.size(), 1u);
  EXPECT_NEAR(trunks[0].base_z_m, -0.2, 1e-6);
  EXPECT_LT((trunks[0].position - Eigen::Vector2d(5, 5)).norm(), 0.05);
  // The machine 2.6 m north of it, facing east; the tree behind it (-170 deg): the turn
  // the short way (clockwise) sweeps the retracted arm through the trunk.
  const Pose2 base(5, 7.6, 0.0);
  const Eigen::Vector2d tree(5 + 5 * std::cos(-170 * M_PI / 180), 7.6 + 5 * std::sin(-170 * M_PI / 180));
  const GrabManoeuvreChecker grab(kModel, trunks);
  EXPECT_FALSE(grab.isFree(base, tree));
}

TEST(ApproachPoses, ConfigValidation) {
  ApproachPoseConfig cfg;
  cfg.num_headings = 0;
  EXPECT_THROW(ApproachPoseGenerator(kModel, cfg), InvalidArgument);
  cfg = ApproachPoseConfig{};
  cfg.distances_m = {};
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  const auto text = configToYaml(ApproachPoseConfig{});
  EXPECT_NE(text.find("num_polar_angles"), std::string::npos);
}
