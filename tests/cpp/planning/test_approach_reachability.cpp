// The approach-pose generator with its own obstacle source for the reachability (arm slab)
// test: a log on the ground blocks driving but not the arm that sweeps over it.
#include <gtest/gtest.h>

#include <memory>

#include "planning_test_helpers.hpp"
#include "sylva/planning/approach_pose_generator.hpp"

using namespace sylva;
using namespace sylva::planning;
using sylva::planning::plantest::circleMap;

TEST(ApproachReachability, SlabUsesTheReachabilityCheckerWhenSet) {
  const machine::MachineModel model = machine::MachineModel::heapDefault();
  // Drive map: the target trunk at (15, 15) and a "log" at (12, 15) between base and tree.
  const mapping::GridMap drive = circleMap(30, 30, 0.1, {{15, 15, 0.3}, {12, 15, 0.3}});
  // Arm-height map: only the trunk (the arm passes over the log).
  const mapping::GridMap arm = circleMap(30, 30, 0.1, {{15, 15, 0.3}});
  const FootprintChecker drive_checker(drive);
  ApproachPoseGenerator gen(model);
  const Pose2 west(9, 15, M_PI / 2);
  EXPECT_FALSE(gen.isReachable(drive_checker, west, {15, 15}));
  EXPECT_EQ(gen.reachabilityChecker(), nullptr);
  gen.setReachabilityChecker(std::make_shared<const FootprintChecker>(arm));
  ASSERT_NE(gen.reachabilityChecker(), nullptr);
  EXPECT_TRUE(gen.isReachable(drive_checker, west, {15, 15}));
  // The reach limits still hold; the chassis (path footprint) is tested on the drive map, the
  // room of the cabin turn (approach footprint) on the arm-height map:
  EXPECT_FALSE(gen.isReachable(drive_checker, Pose2(15, 6.5, 0.0), {15, 15}));  // 8.5 m: beyond reach
  const FootprintShape chassis(model.pathFootprint());
  const FootprintChecker arm_checker(arm);
  const ApproachPoseResult r = gen.generate(drive_checker, {15, 15}, Pose2(3, 15, 0));
  ASSERT_FALSE(r.poses.empty());
  bool cabin_over_the_log = false;
  for (const Pose2& p : r.poses) {
    EXPECT_TRUE(drive_checker.isFree(chassis, p));
    EXPECT_TRUE(arm_checker.isFree(gen.approachFootprint(), p));
    cabin_over_the_log = cabin_over_the_log || !drive_checker.isFree(gen.approachFootprint(), p);
  }
  EXPECT_TRUE(cabin_over_the_log);  // a pose whose cabin swings over the low log is kept
  EXPECT_EQ(r.removed_unreachable, 0u);   // no slab is blocked at arm height
  EXPECT_GT(r.removed_in_collision, 0u);  // the log still blocks some chassis footprints
  // The paper's test (the whole approach footprint on the drive map), when asked for:
  ApproachPoseConfig paper;
  paper.approach_footprint_on_reach_layer = false;
  ApproachPoseGenerator whole(model, paper);
  whole.setReachabilityChecker(std::make_shared<const FootprintChecker>(arm));
  for (const Pose2& p : whole.generate(drive_checker, {15, 15}, Pose2(3, 15, 0)).poses) {
    EXPECT_TRUE(drive_checker.isFree(whole.approachFootprint(), p));
  }
  // Back to the single map.
  gen.setReachabilityChecker(nullptr);
  EXPECT_FALSE(gen.isReachable(drive_checker, west, {15, 15}));
}
