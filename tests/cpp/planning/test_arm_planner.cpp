#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "sylva/core/error.hpp"
#include "sylva/machine/machine_model.hpp"
#include "sylva/planning/arm_planner.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"

using namespace sylva;
using namespace sylva::planning;
using sylva::machine::ArmJoints;
using sylva::machine::HeapKinematics;

namespace {
ArmJoints folded() {  // the simulator's transport pose
  ArmJoints q;
  q.boom_rad = 0.6;
  q.dipper_rad = -2.0;
  q.telescope_m = 0.0;
  return q;
}
}  // namespace

TEST(ArmTrajectory, HermiteInterpolatesKnotsAndVelocities) {
  ArmVector p0 = ArmVector::Zero(), p1 = ArmVector::Constant(1.0), p2 = ArmVector::Constant(3.0);
  ArmVector v1 = ArmVector::Constant(0.8);
  ArmTrajectory t({0.0, 2.0, 4.0}, {p0, p1, p2}, {ArmVector::Zero(), v1, ArmVector::Zero()},
                  {ArmStage::Retract, ArmStage::Extend});
  EXPECT_DOUBLE_EQ(t.duration(), 4.0);
  EXPECT_LT((t.sample(2.0).position - p1).norm(), 1e-12);
  EXPECT_LT((t.sample(2.0).velocity - v1).norm(), 1e-12);
  EXPECT_LT((t.sample(10.0).position - p2).norm(), 1e-12);
  EXPECT_LT(t.sample(10.0).velocity.norm(), 1e-12);
  EXPECT_EQ(t.sample(1.0).stage, ArmStage::Retract);
  EXPECT_EQ(t.sample(3.0).stage, ArmStage::Extend);
  // Velocity is the derivative of position (finite differences).
  const double h = 1e-6;
  const ArmVector fd = (t.sample(1.3 + h).position - t.sample(1.3 - h).position) / (2 * h);
  EXPECT_LT((fd - t.sample(1.3).velocity).norm(), 1e-6);
  EXPECT_DOUBLE_EQ(t.stageStart(ArmStage::Extend), 2.0);
  EXPECT_DOUBLE_EQ(t.stageStart(ArmStage::Turn), -1.0);
}

TEST(ArmTrajectory, RejectsBadKnots) {
  const ArmVector z = ArmVector::Zero();
  EXPECT_THROW(ArmTrajectory({0.0, 0.0}, {z, z}, {z, z}, {ArmStage::Turn}), InvalidArgument);
  EXPECT_THROW(ArmTrajectory({0.0, 1.0}, {z, z}, {z, z}, {}), InvalidArgument);
  ArmVector bad = z;
  bad[2] = std::nan("");
  EXPECT_THROW(ArmTrajectory({0.0, 1.0}, {z, bad}, {z, z}, {ArmStage::Turn}), InvalidArgument);
}

TEST(ArmPlanner, ThreeStagesReachTheGraspPoseWithinLimits) {
  HeapKinematics kin;
  ArmPlanner planner(kin);
  const Eigen::Vector3d trunk(-3.0, 4.0, 0.0);  // 5 m away, behind-left: a 127 deg cabin turn
  const ArmPlanResult r = planner.plan(0.0, folded(), trunk, 0.2);
  ASSERT_TRUE(r.ok()) << r.reason;
  const ArmTrajectory& t = r.trajectory;
  EXPECT_GE(t.stageStart(ArmStage::Retract), 0.0);
  EXPECT_GT(t.stageStart(ArmStage::Turn), t.stageStart(ArmStage::Retract));
  EXPECT_GT(t.stageStart(ArmStage::Extend), t.stageStart(ArmStage::Turn));
  // Grasp pose: gripper on the trunk axis at the grasp height, facing the tree.
  const ArmVector end = t.finalPosition();
  const Pose3 g = kin.gripperInBase(end[kArmCabin], armJointsOf(end));
  EXPECT_LT((g.translation - Eigen::Vector3d(-3.0, 4.0, planner.config().grasp_height_m)).norm(), 1e-6);
  EXPECT_NEAR(wrapAngle(g.rpy().z() - std::atan2(4.0, -3.0)), 0.0, 1e-9);
  EXPECT_NEAR(end[kArmCabin], std::atan2(4.0, -3.0), 1e-9);
  // During the turn the arm is retracted and the cabin alone moves.
  const double tm = t.stageStart(ArmStage::Turn) + 0.5 * t.stageDuration(ArmStage::Turn);
  const ArmTrajectorySample s = t.sample(tm);
  EXPECT_NEAR(s.position[kArmBoom], planner.config().retract_boom_rad, 1e-9);
  EXPECT_NEAR(s.position[kArmDipper], planner.config().retract_dipper_rad, 1e-9);
  EXPECT_GT(std::abs(s.velocity[kArmCabin]), 0.05);
  // Time scaling: every sampled cylinder speed, the flow and the rates stay within the limits.
  EXPECT_LE(planner.limitRatio(t, 0.01), 1.0 + 1e-6);
  // Every sample is within the joint and cylinder limits.
  for (double x = 0.0; x <= t.duration(); x += 0.05) {
    EXPECT_TRUE(kin.armJointsWithinLimits(armJointsOf(t.sample(x).position), 1e-6)) << "t = " << x;
  }
  // Average gripper speed of the extension respects the configured linear speed.
  const double ext = t.stageDuration(ArmStage::Extend);
  double len = 0.0;
  Eigen::Vector3d prev = kin.gripperInCabin(armJointsOf(t.sample(t.stageStart(ArmStage::Extend)).position));
  for (double x = t.stageStart(ArmStage::Extend); x <= t.duration(); x += 0.02) {
    const Eigen::Vector3d p = kin.gripperInCabin(armJointsOf(t.sample(x).position));
    len += (p - prev).norm();
    prev = p;
  }
  EXPECT_LE(len / ext, planner.config().linear_speed_mps + 1e-6);
  EXPECT_EQ(r.waypoints.size(), t.knotTimes().size());
}

TEST(ArmPlanner, TimeScalingSlowsDownForTighterLimits) {
  HeapKinematics kin;
  ArmPlannerConfig fast;
  fast.linear_speed_mps = 2.0;  // much faster than the hydraulics allow: the limits decide
  fast.angular_speed_radps = 0.6;
  ArmPlannerConfig tight = fast;
  tight.limit_fraction = 0.3;
  const ArmPlanResult a = ArmPlanner(kin, fast).plan(0.0, folded(), {6.0, 0.0, 0.0}, 0.2);
  const ArmPlanResult b = ArmPlanner(kin, tight).plan(0.0, folded(), {6.0, 0.0, 0.0}, 0.2);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_GT(b.trajectory.duration(), 1.5 * a.trajectory.duration());
  EXPECT_LE(ArmPlanner(kin, tight).limitRatio(b.trajectory), 1.0 + 1e-6);
}

TEST(ArmPlanner, ShortestTurnAndSkipsStagesAlreadyDone) {
  HeapKinematics kin;
  ArmPlanner planner(kin);
  // From cabin yaw 3.0 a tree at -170 deg is a short turn across +-pi.
  const double bearing = -170.0 * M_PI / 180.0;
  const ArmPlanResult r = planner.plan(3.0, folded(), {5.0 * std::cos(bearing), 5.0 * std::sin(bearing), 0.0}, 0.2);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT(std::abs(r.trajectory.finalPosition()[kArmCabin] - 3.0), 0.5);
  // Already retracted and facing the tree: only the extension is left.
  ArmJoints q;
  q.boom_rad = planner.config().retract_boom_rad;
  q.dipper_rad = planner.config().retract_dipper_rad;
  const ArmPlanResult e = planner.plan(0.0, q, {7.0, 0.0, 0.0}, 0.2);
  ASSERT_TRUE(e.ok()) << e.reason;
  EXPECT_EQ(e.trajectory.stageStart(ArmStage::Retract), -1.0);
  EXPECT_EQ(e.trajectory.stageStart(ArmStage::Turn), -1.0);
  EXPECT_EQ(e.trajectory.stageStart(ArmStage::Extend), 0.0);
}

TEST(ArmPlanner, ReportsUnreachableThickAndBadInput) {
  HeapKinematics kin;
  ArmPlanner planner(kin);
  const ArmPlanResult far = planner.plan(0.0, folded(), {9.0, 0.0, 0.0}, 0.2);
  EXPECT_EQ(far.status, ArmPlanStatus::OutOfReach);
  EXPECT_FALSE(far.reason.empty());
  EXPECT_EQ(planner.plan(0.0, folded(), {5.0, 0.0, 0.0}, 0.9).status, ArmPlanStatus::TrunkTooThick);
  EXPECT_THROW(planner.plan(0.0, folded(), {5.0, 0.0, 0.0}, 0.0), InvalidArgument);
  EXPECT_THROW(planner.plan(std::nan(""), folded(), {5.0, 0.0, 0.0}, 0.2), InvalidArgument);
  EXPECT_THROW(planner.plan(0.0, folded(), {5.0, std::nan(""), 0.0}, 0.2), InvalidArgument);
  ArmPlannerConfig bad;
  bad.linear_speed_mps = -1.0;
  EXPECT_THROW(ArmPlanner(kin, bad), InvalidArgument);
  // Trees at the edge of the reach (8 m) are grabbed higher up and a little short of the axis.
  const ArmPlanResult edge = planner.plan(0.0, folded(), {8.0, 0.0, 0.0}, 0.2);
  ASSERT_TRUE(edge.ok()) << edge.reason;
  EXPECT_GT(edge.grasp_height_m, planner.config().grasp_height_m);
  EXPECT_GT(edge.grasp_offset_m, 0.0);
  EXPECT_LE(edge.grasp_offset_m, planner.config().reach_tolerance_m);
  const ArmPlanResult beyond = planner.plan(0.0, folded(), {8.1, 0.0, 0.0}, 0.2);
  EXPECT_EQ(beyond.status, ArmPlanStatus::OutOfReach);
  EXPECT_NE(beyond.reason.find("beyond the arm's reach"), std::string::npos) << beyond.reason;
}

TEST(ArmPlanner, ReachAgreesWithTheKinematicsAndTheMachineModel) {
  HeapKinematics kin;
  ArmPlanner planner(kin);
  const auto& k = kin.config();
  const double h = k.boom_pivot_z_m - k.gripper_drop_m;  // height of the longest reach (1.4 m)
  // Stretched arm: pivot offset + boom + dipper + telescope.
  EXPECT_NEAR(kin.stretchedReach(h), k.boom_pivot_x_m + k.boom_length_m + k.dipper_length_m + k.telescope_max_m, 1e-9);
  EXPECT_LT(kin.stretchedReach(h + 1.0), kin.stretchedReach(h));
  EXPECT_EQ(kin.stretchedReach(h + 20.0), 0.0);
  // The grasp reach keeps the singularity margins: a little less than the stretched arm.
  const double grasp = planner.graspReach(h);
  EXPECT_LT(grasp, kin.stretchedReach(h) - 0.01);
  EXPECT_GT(grasp, kin.stretchedReach(h) - 0.1);
  // Just inside it the grasp is on the axis, with the dipper bent and the telescope short of its end.
  const ArmPlanResult in = planner.plan(0.0, folded(), {grasp - 0.005, 0.0, 0.0}, 0.2);
  ASSERT_TRUE(in.ok()) << in.reason;
  EXPECT_DOUBLE_EQ(in.grasp_offset_m, 0.0);
  for (const ArmVector& q : in.trajectory.knotPositions()) {
    EXPECT_LE(q[kArmDipper], -planner.config().min_dipper_bend_rad + 1e-9);
    EXPECT_LE(q[kArmTelescope], k.telescope_max_m - planner.config().telescope_margin_m + 1e-9);
  }
  // The farthest trunk: grasp reach + min(tolerance, radius / 2); a thin trunk gets less.
  EXPECT_NEAR(planner.maxTrunkDistance(0.2), grasp + 0.05, 1e-9);
  EXPECT_NEAR(planner.maxTrunkDistance(0.04), grasp + 0.02, 1e-9);
  EXPECT_TRUE(planner.plan(0.0, folded(), {planner.maxTrunkDistance(0.2) - 0.002, 0.0, 0.0}, 0.2).ok());
  EXPECT_EQ(planner.plan(0.0, folded(), {planner.maxTrunkDistance(0.2) + 0.002, 0.0, 0.0}, 0.2).status,
            ArmPlanStatus::OutOfReach);
  // The planning model's reach (approach poses put trunks at most that far) is plannable.
  const machine::MachineModel model = machine::MachineModel::fromYaml(std::string(SYLVA_SOURCE_DIR) + "/config/machines/heap.yaml");
  EXPECT_LE(model.arm_reach_m, planner.maxTrunkDistance(0.2));
  EXPECT_LE(machine::MachineModel{}.arm_reach_m, planner.maxTrunkDistance(0.2));
  EXPECT_TRUE(planner.plan(0.0, folded(), {0.0, -model.arm_reach_m, 0.0}, 0.2).ok());
  EXPECT_THROW(planner.maxTrunkDistance(0.0), InvalidArgument);
}

TEST(ArmPlanner, CollisionCheckWithTheGrabManoeuvreChecker) {
  HeapKinematics kin;
  ArmPlanner planner(kin);
  machine::MachineModel model;
  // Base at (10, 5) heading +y; the target is 5 m ahead-right in the base frame.
  const Pose2 base(10.0, 5.0, M_PI / 2);
  const Eigen::Vector3d trunk_in_base(5.0, -2.0, 0.0);
  const Eigen::Vector2d trunk_map = base.transform(trunk_in_base.head<2>());
  std::vector<Trunk> free_trunks{{trunk_map, 0.2, 15.0, 0.0}};
  GrabManoeuvreChecker free_checker(model, free_trunks);
  ArmPlanObstacles obs;
  obs.checker = &free_checker;
  obs.base_in_map = base;
  EXPECT_TRUE(planner.plan(0.0, folded(), trunk_in_base, 0.2, obs).ok());
  // A second tree in the middle of the arm's slab blocks the extension.
  std::vector<Trunk> blocked = free_trunks;
  blocked.push_back({base.transform(Eigen::Vector2d(3.5, -1.4)), 0.2, 15.0, 0.0});
  GrabManoeuvreChecker blocked_checker(model, blocked);
  ArmPlanObstacles obs2;
  obs2.checker = &blocked_checker;
  obs2.base_in_map = base;
  const ArmPlanResult r = planner.plan(0.0, folded(), trunk_in_base, 0.2, obs2);
  EXPECT_EQ(r.status, ArmPlanStatus::Collision);
}

TEST(ArmPlanner, ConfigYamlRoundTrip) {
  ArmPlannerConfig c;
  c.linear_speed_mps = 0.42;
  const ArmPlannerConfig d = configFromYaml<ArmPlannerConfig>(configToYaml(c));
  EXPECT_DOUBLE_EQ(d.linear_speed_mps, 0.42);
  EXPECT_THROW(configFromYaml<ArmPlannerConfig>("limit_fraction: 1.5\n"), InvalidArgument);
}

TEST(ArmPlanner, TreeStandingHigherThanTheMachineIsReachedThroughJointSpace) {
  // A trunk close to the machine whose base stands higher than the wheels (uphill): the
  // straight line from the retracted gripper to the pre-grasp point runs high and close to
  // the cabin, where no elbow-down arm reaches (the mission eval's "extension waypoint at
  // r = 2.7 m, z = 2.45 m is not reachable"). The first extension leg is then interpolated
  // in joint space: the plan succeeds and stays within every limit.
  HeapKinematics kin;
  ArmPlanner planner(kin);
  int line_failures_recovered = 0;
  for (double d = 3.0; d <= 6.01; d += 0.25) {
    for (double h = 0.0; h <= 2.01; h += 0.25) {
      const ArmPlanResult r = planner.plan(0.0, folded(), Eigen::Vector3d(d, 0.0, h), 0.2);
      // The grasp pose itself out of reach or beyond the joint limits: nothing to extend to.
      if (r.status == ArmPlanStatus::OutOfReach || r.reason.rfind("no arm configuration", 0) == 0) continue;
      // The pre-grasp point itself (outside the trunk at grasp height) may be out of reach:
      // then the straight approach to the trunk is impossible and the plan is refused.
      if (!r.ok() && r.reason.rfind("the pre-grasp point", 0) == 0) continue;
      ASSERT_TRUE(r.ok()) << "d = " << d << " h = " << h << ": " << r.reason;
      const ArmTrajectory& t = r.trajectory;
      EXPECT_LE(planner.limitRatio(t, 0.01), 1.0 + 1e-6);
      for (double x = 0.0; x <= t.duration(); x += 0.05)
        ASSERT_TRUE(kin.armJointsWithinLimits(armJointsOf(t.sample(x).position), 1e-6)) << d << " " << h << " " << x;
      const ArmVector end = t.finalPosition();
      const Pose3 g = kin.gripperInBase(end[kArmCabin], armJointsOf(end));
      // On the axis, at the configured grasp height or higher where the arm behind the
      // gripper would otherwise come closer to the stem than stem_clearance_m.
      EXPECT_LT((g.translation - Eigen::Vector3d(d, 0.0, h + r.grasp_height_m)).norm(), 1e-6);
      EXPECT_GE(r.grasp_height_m, planner.config().grasp_height_m);
      EXPECT_GT(r.stem_clearance_m, 0.0) << d << " " << h;
      // A straight first leg has its waypoints at the configured spacing in the cabin plane; the
      // joint-space leg is recognised by a gripper path that leaves the straight line.
      const Eigen::Vector3d a = kin.gripperInCabin(armJointsOf(t.sample(t.stageStart(ArmStage::Extend)).position));
      const Eigen::Vector3d mid = kin.gripperInCabin(
          armJointsOf(t.sample(t.stageStart(ArmStage::Extend) + 0.3 * t.stageDuration(ArmStage::Extend)).position));
      const Eigen::Vector3d b = g.translation;
      const double off_line = ((mid - a).cross(b - a)).norm() / std::max((b - a).norm(), 1e-9);
      if (off_line > 0.2) ++line_failures_recovered;
    }
  }
  EXPECT_GT(line_failures_recovered, 0);  // the scan covers the case
}

TEST(ArmPlanner, TheRetractPoseIsTheMachinesRetractedArm) {
  // One retracted arm: the kinematics' (the simulator starts in it, the machine file loaders
  // hold it inside the path footprint); a planner config with another is refused naming both.
  const HeapKinematics kin;
  ArmPlannerConfig c;
  EXPECT_DOUBLE_EQ(c.retract_boom_rad, kin.retractPose().boom_rad);
  EXPECT_DOUBLE_EQ(c.retract_dipper_rad, kin.retractPose().dipper_rad);
  EXPECT_DOUBLE_EQ(c.retract_telescope_m, kin.retractPose().telescope_m);
  EXPECT_NO_THROW(ArmPlanner(kin, c));
  c.retract_boom_rad = 0.6;
  try {
    ArmPlanner planner(kin, c);
    FAIL() << "a retract pose other than the machine's was accepted";
  } catch (const InvalidArgument& e) {
    const std::string why = e.what();
    EXPECT_NE(why.find("retract_boom_rad 0.6000"), std::string::npos) << why;
    EXPECT_NE(why.find("kinematics.retract_boom_rad 1.1500"), std::string::npos) << why;
  }
  // The machine's own retract pose moved: the planner follows it when its config says the same.
  sylva::machine::HeapKinematicsConfig k;
  k.retract_boom_rad = 1.1;
  c.retract_boom_rad = 1.1;
  EXPECT_NO_THROW(ArmPlanner(HeapKinematics(k), c));
}

TEST(ArmPlanner, StemClearanceIsTheArmsDistanceBehindTheGripperFromTheStemSurface) {
  // The arm straight out along +x, level (boom 0, dipper 0 so dipper and telescope in line):
  // its axis runs at the boom pivot's height; a vertical stem 0.3 m to the side of it, beside
  // the boom, is 0.3 m minus its radius from it; one beside the gripper zone (the last
  // gripper_zone_m of the arm) is not counted.
  HeapKinematics kin;
  ArmPlanner planner(kin);
  const auto& k = kin.config();
  ArmJoints q;
  q.boom_rad = 0.0;
  q.dipper_rad = 0.0;
  q.telescope_m = 0.5;
  const double tip = k.boom_pivot_x_m + k.boom_length_m + k.dipper_length_m + q.telescope_m;
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(planner.stemClearance(0.0, q, {2.0, 0.3, 0.0}, up, 0.1), 0.2, 1e-9);
  const double zone = planner.config().gripper_zone_m;
  EXPECT_NEAR(planner.stemClearance(0.0, q, {tip - zone - 0.05, -0.4, 0.0}, up, 0.1), 0.3, 1e-9);
  // Beside the gripper zone only: the nearest counted point is the zone's start, 0.5 m back.
  EXPECT_NEAR(planner.stemClearance(0.0, q, {tip - zone + 0.5, 0.0, 0.0}, up, 0.1), 0.4, 1e-9);
  // The cabin turned 90 deg: the same arm along +y.
  EXPECT_NEAR(planner.stemClearance(M_PI / 2, q, {-0.3, 2.0, 0.0}, up, 0.1), 0.2, 1e-9);
  EXPECT_THROW(planner.stemClearance(0.0, q, {2.0, 0.3, 0.0}, Eigen::Vector3d::Zero(), 0.1), InvalidArgument);
}

TEST(ArmPlanner, AFarTreeKeepsTheLowGraspAndThePreferredTelescope) {
  // Where the arm stays clear of the stem anyway the grasp is the configured one.
  HeapKinematics kin;
  ArmPlanner planner(kin);
  const ArmPlanResult r = planner.plan(0.0, folded(), {6.0, 0.0, 0.0}, 0.2);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_DOUBLE_EQ(r.grasp_height_m, planner.config().grasp_height_m);
  EXPECT_NEAR(r.trajectory.finalPosition()[kArmTelescope], planner.config().preferred_telescope_m, 1e-9);
  EXPECT_GE(r.stem_clearance_m, planner.config().stem_clearance_m);
}

TEST(ArmPlanner, KeepsTheArmBehindTheGripperOffCloseAndLeaningStems) {
  // Close trees put the dipper steep, its telescope's end 2 m above the grasp and a few
  // decimetres from the stem's axis; a stem leaning towards the machine comes nearer still.
  // Every plan grasps on the leaning axis; it keeps stem_clearance_m (from the stem and from
  // it tipped towards the machine by tipping_margin_rad) where some grasp does (every
  // vertical stem of up to 0.25 m radius here), never puts the arm's axis into the stem, and
  // its reported clearance is no more than an independent sampling of the trajectory finds.
  HeapKinematics kin;
  ArmPlanner planner(kin);
  const auto& c = planner.config();
  int raised = 0, longer = 0;
  for (double d = 4.0; d <= 6.01; d += 0.5) {
    for (double radius : {0.15, 0.25, 0.35}) {
      for (double lean : {0.0, 0.1, 0.2}) {
        const Eigen::Vector3d axis(-std::sin(lean), 0.0, std::cos(lean));  // towards the machine (-x)
        const ArmPlanResult r = planner.plan(0.0, folded(), {d, 0.0, 0.0}, radius, {}, axis);
        ASSERT_TRUE(r.ok() || r.status == ArmPlanStatus::Collision) << d << " " << radius << " " << lean << ": " << r.reason;
        if (!r.ok()) continue;
        // On the leaning axis at the grasp height.
        const Eigen::Vector3d on_axis = Eigen::Vector3d(d, 0.0, 0.0) + (r.grasp_height_m / axis.z()) * axis;
        EXPECT_LT((r.grasp_pose.translation - on_axis).norm(), 1e-6) << d << " " << radius << " " << lean;
        double sampled = 1e9;
        const ArmTrajectory& t = r.trajectory;
        for (double x = t.stageStart(ArmStage::Extend); x <= t.duration() + 1e-9; x += 0.02) {
          const ArmVector p = t.sample(x).position;
          sampled = std::min(sampled, planner.stemClearance(p[kArmCabin], armJointsOf(p), on_axis, axis, radius));
        }
        EXPECT_GE(sampled, r.stem_clearance_m - 0.01) << d << " " << radius << " " << lean;
        if (lean == 0.0 && radius <= 0.25) EXPECT_GE(r.stem_clearance_m, c.stem_clearance_m) << d << " " << radius;
        // A plan is refused (Collision) rather than put the arm's axis into the stem as it stands.
        EXPECT_GT(sampled, 0.0) << d << " " << radius << " " << lean;
        raised += r.grasp_height_m > c.grasp_height_m + 1e-9;
        longer += t.finalPosition()[kArmTelescope] > c.preferred_telescope_m + 0.1;
      }
    }
  }
  EXPECT_GT(raised, 0);  // the scan covers grasps raised ...
  EXPECT_GT(longer, 0);  // ... and taken with a longer telescope
}

TEST(ArmPlanner, RefusesAStemAxisNotPointingUpAndBadClearanceFields) {
  HeapKinematics kin;
  ArmPlanner planner(kin);
  EXPECT_THROW(planner.plan(0.0, folded(), {5.0, 0.0, 0.0}, 0.2, {}, Eigen::Vector3d(1.0, 0.0, 0.2)), InvalidArgument);
  EXPECT_THROW(planner.plan(0.0, folded(), {5.0, 0.0, 0.0}, 0.2, {}, Eigen::Vector3d(0.0, 0.0, -1.0)), InvalidArgument);
  EXPECT_THROW(planner.plan(0.0, folded(), {5.0, 0.0, 0.0}, 0.2, {}, Eigen::Vector3d(0.0, 0.0, std::nan(""))),
               InvalidArgument);
  for (auto set : {+[](ArmPlannerConfig& c) { c.stem_clearance_m = -0.1; },
                   +[](ArmPlannerConfig& c) { c.gripper_zone_m = std::nan(""); },
                   +[](ArmPlannerConfig& c) { c.tipping_margin_rad = 0.6; }}) {
    ArmPlannerConfig c;
    set(c);
    try {
      c.validate();
      ADD_FAILURE() << "accepted";
    } catch (const InvalidArgument& e) {
      const std::string what = e.what();
      EXPECT_TRUE(what.find("stem_clearance_m") != std::string::npos || what.find("gripper_zone_m") != std::string::npos ||
                  what.find("tipping_margin_rad") != std::string::npos)
          << what;
    }
  }
}

namespace {
/// The planner's retract pose (the arm of every swing and of the grab's turn).
ArmJoints retractedArm() {
  const ArmPlannerConfig c;
  ArmJoints q;
  q.boom_rad = c.retract_boom_rad;
  q.dipper_rad = c.retract_dipper_rad;
  q.telescope_m = c.retract_telescope_m;
  return q;
}

/// The scene of the grab's turn after a scan: the base at (10, 5, 0.3), the tree 4.5 m out
/// at bearing -1.0 rad, the cabin left at -1.57 rad by the scan, and a neighbour 3.0 m out
/// at -1.285 rad between the two.
struct ScanTurnScene {
  const Pose2 base{10.0, 5.0, 0.3};
  const double bearing = -1.0, cabin = -1.57;
  const Eigen::Vector3d trunk_in_base{4.5 * std::cos(bearing), 4.5 * std::sin(bearing), 0.0};
  const Eigen::Vector2d target_map = base.transform(trunk_in_base.head<2>());
  const Eigen::Vector2d neighbour = base.transform(Eigen::Vector2d(3.0 * std::cos(-1.285), 3.0 * std::sin(-1.285)));

  ArmPlanObstacles obstacles(const GrabManoeuvreChecker& checker) const {
    ArmPlanObstacles obs;
    obs.checker = &checker;
    obs.base_in_map = base;
    obs.clearance_m = 0.2;
    return obs;
  }
};
}  // namespace

TEST(ArmPlanner, TurnsTheFreeWayFromTheScansCabinYaw) {
  // After the scan the cabin stands at a station on the far side of the tree's bearing
  // (-1.57 rad; the tree at -1.0 rad, 4.5 m). A neighbour 3.0 m out at -1.285 rad stands
  // between the two: the retracted arm's open jaws (0.45 m about the gripper point, 2.45 m
  // out) would meet it the short way. The check from the driving direction (0 -> -1.0, the
  // approach poses' planar estimate) does not pass it. The plan turns the long way round,
  // which is free, and says so; the old check (the planar box turning the short way from the
  // cabin's yaw) refused the grab.
  HeapKinematics kin;
  ArmPlanner planner(kin);
  machine::MachineModel model;
  const ScanTurnScene scene;
  const auto& [base, bearing, cabin, trunk_in_base, target_map, neighbour] = scene;
  GrabManoeuvreChecker checker(model, {{target_map, 0.2, 15.0, 0.0}, {neighbour, 0.2, 15.0, 0.0}});
  const ArmPlanObstacles obs = scene.obstacles(checker);
  // The premises: the planar check from the driving direction is free, from the cabin's yaw
  // the short way it is not; on the links the short way is blocked by the jaws, the long way free.
  ASSERT_TRUE(checker.isFree(base, target_map));
  ASSERT_FALSE(checker.isFree(Pose2(base.x, base.y, base.yaw_rad + cabin), target_map));
  const Pose3 base3 = Pose3::fromPose2(base);
  const SwingCheck short_way = checker.checkSwing(kin, base3, retractedArm(), cabin, bearing - cabin, target_map, 0.2);
  ASSERT_FALSE(short_way.free);
  EXPECT_NEAR(short_way.trunk.position.x(), neighbour.x(), 1e-9);
  ASSERT_TRUE(checker.checkSwing(kin, base3, retractedArm(), cabin, bearing - cabin - 2.0 * M_PI, target_map, 0.2).free);

  const ArmPlanResult r = planner.plan(cabin, retractedArm(), trunk_in_base, 0.2, obs);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_NEAR(r.cabin_turn_rad, bearing - cabin - 2.0 * M_PI, 0.02);  // clockwise, the long way
  const ArmTrajectory& t = r.trajectory;
  const double t0 = t.stageStart(ArmStage::Turn);
  ASSERT_GE(t0, 0.0);
  EXPECT_NEAR(t.sample(t0 + t.stageDuration(ArmStage::Turn)).position[kArmCabin] - t.sample(t0).position[kArmCabin],
              r.cabin_turn_rad, 1e-9);
  // The cabin turns monotonically that way (no short cut back through the neighbour).
  double prev = t.sample(t0).position[kArmCabin];
  for (double x = t0; x <= t0 + t.stageDuration(ArmStage::Turn) + 1e-9; x += 0.05) {
    const double y = t.sample(x).position[kArmCabin];
    EXPECT_LE(y, prev + 1e-9);
    prev = y;
  }
  EXPECT_NEAR(wrapAngle(t.finalPosition()[kArmCabin] - bearing), 0.0, 0.02);
  // Without the checker the short way is taken.
  const ArmPlanResult free_plan = planner.plan(cabin, retractedArm(), trunk_in_base, 0.2);
  ASSERT_TRUE(free_plan.ok());
  EXPECT_NEAR(free_plan.cabin_turn_rad, bearing - cabin, 0.02);
}

TEST(ArmPlanner, ATurnBlockedBothWaysIsRefusedNamingTheTrunk) {
  // A second neighbour behind the machine closes the long way too: refused as a collision,
  // the reason naming the trunk, the part and the yaw (SwingCheck::describe).
  HeapKinematics kin;
  ArmPlanner planner(kin);
  machine::MachineModel model;
  const ScanTurnScene scene;
  const auto& [base, bearing, cabin, trunk_in_base, target_map, neighbour] = scene;
  const Eigen::Vector2d behind = base.transform(Eigen::Vector2d(-2.7, 0.0));
  GrabManoeuvreChecker checker(model, {{target_map, 0.2, 15.0, 0.0}, {neighbour, 0.2, 15.0, 0.0}, {behind, 0.2, 15.0, 0.0}});
  ArmPlanObstacles obs = scene.obstacles(checker);
  const ArmPlanResult r = planner.plan(cabin, retractedArm(), trunk_in_base, 0.2, obs);
  ASSERT_EQ(r.status, ArmPlanStatus::Collision) << r.reason;
  EXPECT_NE(r.reason.find("blocked both ways"), std::string::npos) << r.reason;
  char at[64];
  std::snprintf(at, sizeof(at), "(%.3g, %.3g)", neighbour.x(), neighbour.y());
  EXPECT_NE(r.reason.find(at), std::string::npos) << r.reason << " / " << at;  // the short way's block
  EXPECT_NE(r.reason.find("open jaws"), std::string::npos) << r.reason;
  EXPECT_NE(r.reason.find("cabin yaw"), std::string::npos) << r.reason;
  // The extension's block names its trunk too.
  const Eigen::Vector2d in_slab = base.transform(Eigen::Vector2d(3.3 * std::cos(bearing), 3.3 * std::sin(bearing)));
  GrabManoeuvreChecker slab(model, {{target_map, 0.2, 15.0, 0.0}, {in_slab, 0.15, 15.0, 0.0}});
  ArmPlanObstacles obs2;
  obs2.checker = &slab;
  obs2.base_in_map = base;
  const ArmPlanResult e = planner.plan(bearing, retractedArm(), trunk_in_base, 0.2, obs2);
  ASSERT_EQ(e.status, ArmPlanStatus::Collision);
  EXPECT_NE(e.reason.find("extension"), std::string::npos) << e.reason;
  std::snprintf(at, sizeof(at), "(%.3g, %.3g)", in_slab.x(), in_slab.y());
  EXPECT_NE(e.reason.find(at), std::string::npos) << e.reason << " / " << at;
  // A negative clearance is bad input.
  obs.clearance_m = -0.1;
  EXPECT_THROW(planner.plan(cabin, retractedArm(), trunk_in_base, 0.2, obs), InvalidArgument);
}

TEST(ArmPlanner, TheTurnIsCheckedAtTheBasesThreeDPose) {
  // The same stand on a base pitched nose-up by 0.25 rad: the retracted gripper (2.2 m high)
  // stands 0.5 m further back in the map than on a level base, so a neighbour its jaws
  // would meet on the level base is cleared. The planner places the links on the 3-D pose
  // it is given (here: the short way free, no long way round).
  HeapKinematics kin;
  ArmPlanner planner(kin);
  machine::MachineModel model;
  const Pose2 base(10.0, 5.0, 0.0);
  const double bearing = 0.0, cabin = 0.6;
  const Eigen::Vector3d trunk_in_base(4.5, 0.0, 0.0);
  const Eigen::Vector2d target_map = base.transform(trunk_in_base.head<2>());
  const Eigen::Vector2d neighbour = base.transform(Eigen::Vector2d(2.95 * std::cos(0.3), 2.95 * std::sin(0.3)));
  GrabManoeuvreChecker checker(model, {{target_map, 0.2, 15.0, 0.0}, {neighbour, 0.2, 15.0, 0.0}});
  ArmPlanObstacles level;
  level.checker = &checker;
  level.base_in_map = base;
  level.clearance_m = 0.1;
  const ArmPlanResult on_level = planner.plan(cabin, retractedArm(), trunk_in_base, 0.2, level);
  ASSERT_TRUE(on_level.ok()) << on_level.reason;
  EXPECT_GT(on_level.cabin_turn_rad, M_PI);  // the long way round on the level base
  ArmPlanObstacles pitched = level;
  pitched.base_pose_in_map = Pose3::fromRpy({base.x, base.y, 0.0}, 0.0, -0.25, base.yaw_rad);
  const ArmPlanResult on_pitch = planner.plan(cabin, retractedArm(), trunk_in_base, 0.2, pitched);
  ASSERT_TRUE(on_pitch.ok()) << on_pitch.reason;
  EXPECT_NEAR(on_pitch.cabin_turn_rad, bearing - cabin, 0.02);
}

namespace {
/// Independently of the planner: the smallest distance of the arm's links' surfaces behind
/// the gripper zone (boom, dipper tube, telescope out of it; HeapKinematicsConfig's radii)
/// from a stem (point, unit axis, radius), sampling each link at 2 cm.
double linkSurfaceClearance(const HeapKinematics& kin, double gripper_zone_m, double cabin, const ArmJoints& q,
                            const Eigen::Vector3d& p, const Eigen::Vector3d& u, double stem_radius) {
  const auto& k = kin.config();
  const Eigen::Vector3d yaw(std::cos(cabin), std::sin(cabin), 0.0);
  auto at = [&](double r, double z) { return Eigen::Vector3d(r * yaw.x(), r * yaw.y(), z); };
  const Eigen::Vector2d pivot(k.boom_pivot_x_m, k.boom_pivot_z_m);
  const Eigen::Vector2d joint = pivot + k.boom_length_m * Eigen::Vector2d(std::cos(q.boom_rad), std::sin(q.boom_rad));
  const Eigen::Vector2d dir(std::cos(q.boom_rad + q.dipper_rad), std::sin(q.boom_rad + q.dipper_rad));
  const double behind = k.dipper_length_m + q.telescope_m - gripper_zone_m;
  double best = 1e9;
  auto link = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b, double radius) {
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / 0.02)));
    for (int i = 0; i <= n; ++i) {
      const Eigen::Vector2d x = a + (b - a) * (static_cast<double>(i) / n);
      const Eigen::Vector3d w = at(x.x(), x.y()) - p;
      best = std::min(best, (w - w.dot(u) * u).norm() - stem_radius - radius);
    }
  };
  link(pivot, joint, k.boom_radius_m);
  if (behind > 0.0) link(joint, joint + std::min(behind, k.dipper_length_m) * dir, k.dipper_radius_m);
  if (behind > k.dipper_length_m) link(joint + k.dipper_length_m * dir, joint + behind * dir, k.telescope_radius_m);
  return best;
}
}  // namespace

TEST(ArmPlanner, AFallbackGraspIsRefusedWhenALinksSurfaceWouldMeetTheStem) {
  // Close stems leaning towards the machine: no grasp keeps stem_clearance_m and the plan
  // falls back to the grasp whose arm stays farthest. That one is refused where a link's
  // surface (its axis nearer the stem than the link's radius: boom 0.2, dipper 0.15,
  // telescope 0.11 m) would enter the stem as it stands, not only where the axis would; the
  // reason names the link. Every plan that is made keeps every link's surface off the stem.
  HeapKinematics kin;
  ArmPlanner planner(kin);
  const auto& c = planner.config();
  int surface_refusals = 0, fallbacks_made = 0;
  for (double d = 3.0; d <= 5.01; d += 0.25) {
    for (double radius : {0.2, 0.3, 0.4}) {
      for (double lean : {0.15, 0.25, 0.35}) {
        const Eigen::Vector3d axis(-std::sin(lean), 0.0, std::cos(lean));  // towards the machine (-x)
        const ArmPlanResult r = planner.plan(0.0, folded(), {d, 0.0, 0.0}, radius, {}, axis);
        if (r.status == ArmPlanStatus::Collision && r.reason.find("surface") != std::string::npos) {
          ++surface_refusals;
          EXPECT_TRUE(r.reason.find("boom") != std::string::npos || r.reason.find("dipper") != std::string::npos ||
                      r.reason.find("telescope") != std::string::npos)
              << r.reason;
        }
        if (!r.ok()) continue;
        fallbacks_made += r.stem_clearance_m < c.stem_clearance_m;
        const Eigen::Vector3d on_axis = Eigen::Vector3d(d, 0.0, 0.0) + (r.grasp_height_m / axis.z()) * axis;
        const ArmTrajectory& t = r.trajectory;
        for (double x = t.stageStart(ArmStage::Extend); x <= t.duration() + 1e-9; x += 0.02) {
          const ArmVector p = t.sample(x).position;
          ASSERT_GT(linkSurfaceClearance(kin, c.gripper_zone_m, p[kArmCabin], armJointsOf(p), on_axis, axis, radius), -0.01)
              << d << " " << radius << " " << lean << " at " << x << " s";
        }
      }
    }
  }
  EXPECT_GT(surface_refusals, 0);  // the grid has stems only the surface test refuses
  EXPECT_GT(fallbacks_made, 0);    // ... and fallback grasps whose links stay off them
}
