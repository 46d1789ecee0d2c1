// The cabin's swing on the machine's real swept volume (GrabManoeuvreChecker::checkSwing):
// the cabin's body and the arm's links at their joints, the base's 3-D pose, the trunks at
// the heights they pass.
#include <gtest/gtest.h>

#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/planning/arm_planner.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"

using namespace sylva;
using namespace sylva::planning;

namespace {
const machine::MachineModel kModel = machine::MachineModel::heapDefault();
const machine::HeapKinematics kKin;
const Eigen::Vector2d kNone = Eigen::Vector2d::Constant(std::nan(""));

double deg(double d) { return d * M_PI / 180.0; }

/// The planner's retract pose (the arm during every swing of the mission): the dipper runs
/// down from 5.5 m to 3.0 m above the base, 2.0-2.45 m out; the gripper hangs below its tip.
machine::ArmJoints retracted() {
  const ArmPlannerConfig c;
  machine::ArmJoints q;
  q.boom_rad = c.retract_boom_rad;
  q.dipper_rad = c.retract_dipper_rad;
  q.telescope_m = c.retract_telescope_m;
  return q;
}

/// A base at (10, 10) on ground at `z`, heading +x, rolled by `roll` (+: its right side,
/// -y, down).
Pose3 baseAt(double roll_rad, double z = 0.0) { return Pose3::fromRpy({10.0, 10.0, z}, roll_rad, 0.0, 0.0); }
}  // namespace

TEST(SwingCheck, TiltedTowardsATrunkTheArmSweepsFurtherOut) {
  // A trunk to the right (-90 deg), its surface 3.2 m from the slewing axis; the target tree
  // behind. The cabin swings from forward to -170 deg through the trunk's bearing.
  const Trunk side{{10.0, 10.0 - 3.4}, 0.2, 15.0, 0.0};
  // Behind and a little to the right: the turn to it (-170 deg, clockwise) passes the trunk.
  const Eigen::Vector2d tree(10.0 + 5.0 * std::cos(deg(-170.0)), 10.0 + 5.0 * std::sin(deg(-170.0)));
  const GrabManoeuvreChecker grab(kModel, {side, {tree, 0.2, 15.0, 0.0}});
  const machine::ArmJoints arm = retracted();
  // Level: the farthest point (the open jaws, 2.45 + 0.45 m) clears it by 0.3 m: free with
  // the 0.2 m margin, and the planar approach check agrees.
  const SwingCheck level = grab.checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-170.0), tree, 0.2);
  EXPECT_TRUE(level.free) << level.describe();
  EXPECT_TRUE(grab.isFree(Pose2(10.0, 10.0, 0.0), tree));
  // Tilted 6.8 deg towards the trunk: the jaws, 2.2 m above the base, swing 0.26 m further
  // out in the map's horizontal, past the margin. The planar check (the base level, 2.9 m of
  // reach) passes the turn all the same; the 3-D one refuses it where the cabin faces the
  // trunk.
  const SwingCheck tilted = grab.checkSwing(kKin, baseAt(deg(6.8)), arm, 0.0, deg(-170.0), tree, 0.2);
  ASSERT_FALSE(tilted.free);
  EXPECT_EQ(tilted.part, "open jaws");
  EXPECT_NEAR(tilted.blocked_yaw_rad, deg(-90.0), deg(20.0));
  EXPECT_NEAR(tilted.trunk_distance_m, 3.4, 1e-9);
  EXPECT_NE(tilted.describe().find("touches the trunk at (10, 6.6)"), std::string::npos) << tilted.describe();
  // Tilted away from it, the arm leans inwards there: free.
  const SwingCheck away = grab.checkSwing(kKin, baseAt(deg(-6.8)), arm, 0.0, deg(-170.0), tree, 0.2);
  EXPECT_TRUE(away.free) << away.describe();
  EXPECT_GT(away.poses, 36);  // finer than the 5 deg step: half the thinnest link's radius at the farthest point
  // The other way round (counter-clockwise, +190 deg) passes nothing: free, and freeSwing
  // takes it.
  EXPECT_TRUE(grab.checkSwing(kKin, baseAt(deg(6.8)), arm, 0.0, deg(190.0), tree, 0.2).free);
  EXPECT_NEAR(grab.freeSwing(kKin, baseAt(deg(6.8)), arm, 0.0, deg(-170.0), tree, 0.2), deg(190.0), 1e-12);
  EXPECT_NEAR(grab.freeSwing(kKin, baseAt(0.0), arm, 0.0, deg(-170.0), tree, 0.2), deg(-170.0), 1e-12);
}

TEST(SwingCheck, TheTrunksAtTheHeightsTheLinksPass) {
  const machine::ArmJoints arm = retracted();
  // A 1.5 m stump 2.6 m out: below the cabin (1.0 m up, 2.0 m radius) it stands outside
  // the cabin's circle, and the gripper's lowest point (2.2 m up less its radius) passes
  // above it. A standing trunk there is hit.
  const Trunk stump{{10.0, 10.0 - 2.6}, 0.2, 1.5, 0.0};
  EXPECT_TRUE(GrabManoeuvreChecker(kModel, {stump}).checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-180.0), kNone).free);
  const Trunk standing{{10.0, 10.0 - 2.6}, 0.2, 15.0, 0.0};
  EXPECT_FALSE(
      GrabManoeuvreChecker(kModel, {standing}).checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-180.0), kNone).free);
  // The base's height counts: the same stump on ground 1 m higher than the base's reaches
  // the gripper.
  const Trunk raised{{10.0, 10.0 - 2.6}, 0.2, 1.5, 1.0};
  EXPECT_FALSE(GrabManoeuvreChecker(kModel, {raised}).checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-180.0), kNone).free);
  EXPECT_TRUE(GrabManoeuvreChecker(kModel, {raised}).checkSwing(kKin, baseAt(0.0, 1.0), arm, 0.0, deg(-180.0), kNone).free);
  // The arm's actual joints count: stretched out (boom 0.2 rad down, dipper in line) it
  // passes 1.3 m above the ground 5 m out and sweeps a stump there; retracted, it does not.
  machine::ArmJoints out;
  out.boom_rad = -0.2;
  out.dipper_rad = 0.0;
  EXPECT_FALSE(GrabManoeuvreChecker(kModel, {{{10.0, 10.0 - 5.0}, 0.2, 1.5, 0.0}})
                   .checkSwing(kKin, baseAt(0.0), out, 0.0, deg(-180.0), kNone)
                   .free);
  EXPECT_TRUE(GrabManoeuvreChecker(kModel, {{{10.0, 10.0 - 5.0}, 0.2, 1.5, 0.0}})
                  .checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-180.0), kNone)
                  .free);
}

TEST(SwingCheck, BlockedBothWaysAndTheTargetLeftOut) {
  const machine::ArmJoints arm = retracted();
  // Trunks 2.6 m out on both sides: to face backwards the cabin has no free way.
  const Trunk right{{10.0, 10.0 - 2.6}, 0.2, 15.0, 0.0};
  const Trunk left{{10.0, 10.0 + 2.6}, 0.2, 15.0, 0.0};
  const GrabManoeuvreChecker boxed(kModel, {right, left});
  SwingCheck blocked;
  EXPECT_TRUE(std::isnan(boxed.freeSwing(kKin, baseAt(0.0), arm, 0.0, deg(180.0) - 0.1, kNone, 0.2, &blocked)));
  EXPECT_FALSE(blocked.free);
  EXPECT_FALSE(blocked.describe().empty());
  EXPECT_EQ(boxed.freeSwing(kKin, baseAt(0.0), arm, 0.3, 0.3, kNone, 0.2), 0.0);  // there already
  // The trunk at the target is the tree the arm goes to: left out.
  EXPECT_TRUE(boxed.checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-120.0), right.position, 0.2).free);
  // A trunk the margin already overlaps where the machine stands: the cabin turns away from
  // a trunk 0.05 m past the open jaws, not towards it.
  const GrabManoeuvreChecker close(kModel, {{{10.0 + 3.15, 10.0}, 0.2, 15.0, 0.0}});
  EXPECT_TRUE(close.checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(90.0), kNone, 0.2).free);
  const SwingCheck touching = GrabManoeuvreChecker(kModel, {{{10.0 + 2.95, 10.0}, 0.2, 15.0, 0.0}})
                                  .checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(90.0), kNone, 0.2);
  EXPECT_FALSE(touching.free);  // the jaws touch it without the margin (the gripper does not): blocked at once
  EXPECT_EQ(touching.part, "open jaws");
  EXPECT_EQ(touching.blocked_yaw_rad, 0.0);
}

TEST(SwingCheck, ATrunkInsideTheMarginAtTheStartMustNotComeCloser) {
  const machine::ArmJoints arm = retracted();
  // A trunk 12 deg to the right of the retracted arm, 3.036 m from the slewing axis: the
  // open jaws (0.45 m about the gripper point, 2.45 m out) clear it by 0.17 m, inside the
  // 0.2 m margin.
  const Eigen::Vector2d at(10.0 + 3.036 * std::cos(deg(-12.0)), 10.0 + 3.036 * std::sin(deg(-12.0)));
  const GrabManoeuvreChecker grab(kModel, {{at, 0.2, 15.0, 0.0}});
  // 2 deg towards it the gap is 0.11 m: the bare jaws still clear it, but the swing took a
  // third of what was left of the margin. Refused.
  const SwingCheck towards = grab.checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-2.0), kNone, 0.2);
  ASSERT_FALSE(towards.free);
  EXPECT_EQ(towards.part, "open jaws");
  // Away from it (and back to where it started) the gap only grows: free.
  EXPECT_TRUE(grab.checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(30.0), kNone, 0.2).free);
  EXPECT_TRUE(grab.checkSwing(kKin, baseAt(0.0), arm, deg(-2.0), deg(2.0), kNone, 0.2).free);
  // Without the margin it is not near: the bare swing of 2 deg clears it.
  EXPECT_TRUE(grab.checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-2.0), kNone, 0.0).free);
}

TEST(SwingCheck, TheCabinsTailSweepsBehindTheSlewingAxis) {
  const machine::ArmJoints arm = retracted();
  // A trunk 1.5 m to the right of the slewing axis: clear of the cabin's side (0.9 m) and of
  // the arm ahead, at the swing's start. Turning the cabin left by 90 deg swings its tail
  // (corners 1.84 m from the axis, 0.5 m behind it at the centre) through it.
  const GrabManoeuvreChecker grab(kModel, {{{10.0, 10.0 - 1.5}, 0.15, 15.0, 0.0}});
  const SwingCheck left = grab.checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(90.0), kNone);
  ASSERT_FALSE(left.free);
  EXPECT_EQ(left.part, "cabin");
  EXPECT_NE(left.describe().find("the cabin touches"), std::string::npos) << left.describe();
  // A trunk 2.0 m behind the axis (surface 1.85 m out), the cabin swinging back from facing
  // left to forward, its tail through the trunk's bearing: just beyond the tail's reach
  // without a margin...
  const GrabManoeuvreChecker far(kModel, {{{10.0 - 2.0, 10.0}, 0.15, 15.0, 0.0}});
  EXPECT_TRUE(far.checkSwing(kKin, baseAt(0.0), arm, deg(90.0), deg(-90.0), kNone).free);
  // ... and touched by the tail's 0.2 m margin (the grown box's corner 2.1 m out).
  EXPECT_FALSE(far.checkSwing(kKin, baseAt(0.0), arm, deg(90.0), deg(-90.0), kNone, 0.2).free);
  // The box is the kinematics' cabin body: a shorter tail clears the 1.5 m trunk.
  machine::HeapKinematicsConfig short_tail;
  short_tail.cabin_body_x_m = 0.0;
  short_tail.cabin_body_length_m = 1.6;
  EXPECT_TRUE(grab.checkSwing(machine::HeapKinematics(short_tail), baseAt(0.0), arm, 0.0, deg(90.0), kNone).free);
}

TEST(SwingCheck, OnlyTheTargetsOwnTrunkIsLeftOut) {
  const machine::ArmJoints arm = retracted();
  // The target 3.2 m to the right, a neighbour 0.56 m from it towards the machine (2.64 m
  // out, in the retracted gripper's path). The swing to face the target passes the neighbour.
  const Trunk target{{10.0, 10.0 - 3.2}, 0.2, 15.0, 0.0};
  const Trunk neighbour{{10.0, 10.0 - 2.64}, 0.1, 15.0, 0.0};
  const GrabManoeuvreChecker grab(kModel, {target, neighbour});
  const SwingCheck c = grab.checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-90.0), target.position);
  ASSERT_FALSE(c.free);
  EXPECT_NEAR((c.trunk.position - neighbour.position).norm(), 0.0, 1e-12);
  // The target alone is left out: free.
  EXPECT_TRUE(GrabManoeuvreChecker(kModel, {target})
                  .checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-90.0), target.position)
                  .free);
  // Expected 0.3 m off towards the neighbour (nearer to it, 0.26 m): by position alone the
  // neighbour is taken for the target and left out, and the swing passes through it; with
  // the target's radius known (0.2 m: the neighbour's is 0.1 m) the target's own trunk is
  // left out and the neighbour blocks the swing.
  const Eigen::Vector2d off(10.0, 10.0 - 2.9);
  EXPECT_TRUE(grab.checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-90.0), off).free);
  const SwingCheck by_radius = grab.checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-90.0), TargetStem(off, 0.2));
  ASSERT_FALSE(by_radius.free);
  EXPECT_NEAR((by_radius.trunk.position - neighbour.position).norm(), 0.0, 1e-12);
  // A map's raster radius (a blob of cells, never below half a cell) far from the target's
  // still leaves its own trunk out.
  EXPECT_TRUE(GrabManoeuvreChecker(kModel, {target})
                  .checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(-90.0), TargetStem(target.position, 0.05))
                  .free);
}

TEST(SwingCheck, BadInputIsAnError) {
  const GrabManoeuvreChecker grab(kModel, {});
  const machine::ArmJoints arm = retracted();
  EXPECT_TRUE(grab.checkSwing(kKin, baseAt(0.0), arm, 0.0, 1.0, kNone).free);  // no trunks
  EXPECT_THROW(grab.checkSwing(kKin, baseAt(0.0), arm, std::nan(""), 1.0, kNone), InvalidArgument);
  EXPECT_THROW(grab.checkSwing(kKin, baseAt(0.0), arm, 0.0, 1.0, kNone, -0.1), InvalidArgument);
  Pose3 bad = baseAt(0.0);
  bad.translation.z() = std::nan("");
  EXPECT_THROW(grab.checkSwing(kKin, bad, arm, 0.0, 1.0, kNone), InvalidArgument);
  machine::ArmJoints nan_arm = arm;
  nan_arm.boom_rad = std::nan("");
  EXPECT_THROW(grab.checkSwing(kKin, baseAt(0.0), nan_arm, 0.0, 1.0, kNone), InvalidArgument);
  EXPECT_THROW(grab.freeSwing(kKin, baseAt(0.0), arm, 0.0, std::nan(""), kNone), InvalidArgument);
  GrabCheckConfig c;
  c.dipper_radius_m = 0.0;
  EXPECT_THROW(c.validate(), InvalidArgument);
  machine::HeapKinematicsConfig k;
  k.cabin_body_width_m = 0.0;
  EXPECT_THROW(k.validate(), InvalidArgument);
}

TEST(SwingCheck, TheOpenJawsAreTested) {
  // The retracted arm's gripper point hangs 2.45 m out; the open jaws reach half their span
  // (0.45 m) about it, the gripper's capsule 0.25 m. A trunk of radius 0.2 m 3.0 m out
  // leaves 0.35 m between the gripper point and its surface: the gripper clears it, the
  // jaws do not. Facing it, the swing towards it is blocked by the jaws, with no clearance.
  const machine::ArmJoints arm = retracted();
  const GrabManoeuvreChecker grab(kModel, {{{10.0 + 3.0 * std::cos(deg(40.0)), 10.0 + 3.0 * std::sin(deg(40.0))}, 0.2, 15.0, 0.0}});
  const SwingCheck c = grab.checkSwing(kKin, baseAt(0.0), arm, 0.0, deg(60.0), kNone, 0.0);
  ASSERT_FALSE(c.free);
  EXPECT_EQ(c.part, "open jaws");
  EXPECT_NEAR(c.trunk_distance_m, 3.0, 1e-9);
  EXPECT_LT(c.blocked_yaw_rad, deg(40.0));
  EXPECT_NE(c.describe().find("open jaws"), std::string::npos);
  // A jaw span of 0.4 m (0.2 m about the gripper point, inside the gripper's capsule): free.
  machine::HeapKinematicsConfig narrow;
  narrow.gripper_jaw_span_m = 0.4;
  EXPECT_TRUE(grab.checkSwing(machine::HeapKinematics(narrow), baseAt(0.0), arm, 0.0, deg(60.0), kNone, 0.0).free);
}

TEST(GrabCheck, ThePlanarChecksSayWhatBlocksThem) {
  // checkGrab(): isFree() with the part, the trunk and the yaw; checkExtension(): the slab alone.
  const Pose2 base(10.0, 10.0, 0.0);
  const Eigen::Vector2d target(15.0, 10.0);
  const GrabManoeuvreChecker none(kModel, {{target, 0.2, 15.0, 0.0}});
  EXPECT_TRUE(none.checkGrab(base, target).free);
  EXPECT_TRUE(none.isFree(base, target));
  EXPECT_EQ(none.checkGrab(base, target).describe(), "free");
  // In the slab 3.6 m out (1.4 m short of the target): the extension.
  const GrabManoeuvreChecker slab(kModel, {{target, 0.2, 15.0, 0.0}, {{13.6, 10.1}, 0.15, 15.0, 0.0}});
  const SwingCheck e = slab.checkExtension(base, target);
  ASSERT_FALSE(e.free);
  EXPECT_EQ(e.part, "extended arm's slab");
  EXPECT_NEAR(e.trunk.position.x(), 13.6, 1e-12);
  EXPECT_FALSE(slab.isFree(base, target));
  EXPECT_EQ(slab.checkGrab(base, target).part, "extended arm's slab");
  // Beside the turn from the driving direction (the tree 90 deg left, a trunk 2.6 m out at
  // 45 deg): the retracted arm's box, at the yaw it meets it; the extension alone is free.
  const Eigen::Vector2d left(10.0, 15.0);
  const GrabManoeuvreChecker turn(kModel, {{left, 0.2, 15.0, 0.0}, {{10.0 + 1.84, 10.0 + 1.84}, 0.2, 15.0, 0.0}});
  const SwingCheck t = turn.checkGrab(base, left);
  ASSERT_FALSE(t.free);
  EXPECT_EQ(t.part, "retracted arm's box");
  EXPECT_GT(t.blocked_yaw_rad, 0.0);
  EXPECT_LT(t.blocked_yaw_rad, deg(45.0));
  EXPECT_TRUE(turn.checkExtension(base, left).free);
  EXPECT_THROW(turn.checkGrab(Pose2(std::nan(""), 0.0, 0.0), left), InvalidArgument);
  EXPECT_THROW(turn.checkExtension(base, kNone), InvalidArgument);
}
