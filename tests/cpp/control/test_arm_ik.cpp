#include <gtest/gtest.h>

#include <cmath>

#include "sylva/control/arm_ik.hpp"
#include "sylva/core/error.hpp"

using namespace sylva;
using namespace sylva::control;
using sylva::machine::ArmJoints;
using sylva::machine::HeapKinematics;

namespace {
ArmJoints midPose() {
  ArmJoints q;
  q.boom_rad = 0.3;
  q.dipper_rad = -1.4;
  q.telescope_m = 0.5;
  return q;
}

// Integrates the IK output for `steps` cycles of dt (perfect velocity tracking).
void integrate(double& cabin, ArmJoints& q, const ArmVelocity& v, double dt) {
  cabin += v[0] * dt;
  q.boom_rad += v[1] * dt;
  q.dipper_rad += v[2] * dt;
  q.telescope_m += v[3] * dt;
  q.gripper_yaw_rad += v[4] * dt;
}
}  // namespace

TEST(ArmIk, JacobianMatchesFiniteDifferences) {
  HeapKinematics kin;
  ArmIk ik(kin);
  const ArmJoints q = midPose();
  const double cabin = 0.7;
  const auto j = ik.positionJacobian(cabin, q);
  const double h = 1e-6;
  for (int i = 0; i < 4; ++i) {
    double cp = cabin, cm = cabin;
    ArmJoints qp = q, qm = q;
    double* vp[4] = {&cp, &qp.boom_rad, &qp.dipper_rad, &qp.telescope_m};
    double* vm[4] = {&cm, &qm.boom_rad, &qm.dipper_rad, &qm.telescope_m};
    *vp[i] += h;
    *vm[i] -= h;
    const Eigen::Vector3d fd = (kin.gripperInBase(cp, qp).translation - kin.gripperInBase(cm, qm).translation) / (2 * h);
    EXPECT_LT((fd - j.col(i)).norm(), 1e-6) << "column " << i;
  }
}

TEST(ArmIk, ConvergesToAPoseAndItsYaw) {
  HeapKinematics kin;
  ArmIk ik(kin);
  double cabin = 0.0;
  ArmJoints q = midPose();
  ArmIkReference ref;
  ref.position = kin.gripperInBase(0.4, ArmJoints{0.2, -1.2, 0.8, 0.0}).translation;
  ref.yaw_rad = 0.6;
  const double dt = 0.01;
  for (int k = 0; k < 400; ++k) {
    const ArmIkOutput out = ik.solve(cabin, q, ref, dt);
    ASSERT_NE(out.status, ArmIkStatus::SolverFailed);
    integrate(cabin, q, out.velocity, dt);
  }
  EXPECT_LT((kin.gripperInBase(cabin, q).translation - ref.position).norm(), 1e-3);
  EXPECT_NEAR(wrapAngle(cabin + q.gripper_yaw_rad - ref.yaw_rad), 0.0, 1e-3);
}

TEST(ArmIk, RespectsCylinderSpeedAndPumpFlowLimits) {
  HeapKinematics kin;
  ArmIk ik(kin);
  const auto& k = kin.config();
  ArmIkReference ref;
  ref.position = kin.gripperInBase(0.0, midPose()).translation + Eigen::Vector3d(2.0, 0.0, 1.5);
  ref.velocity = Eigen::Vector3d(3.0, 0.0, 3.0);  // far beyond what the hydraulics give
  const ArmIkOutput out = ik.solve(0.0, midPose(), ref, 0.01);
  ASSERT_NE(out.status, ArmIkStatus::SolverFailed);
  EXPECT_EQ(out.status, ArmIkStatus::Limited);
  const double f = ik.config().limit_fraction;
  EXPECT_LE(out.flow_m3ps, f * k.pump_flow_max_m3ps * (1 + 1e-4));
  EXPECT_LE(std::abs(out.cylinder_speed_mps[0]), f * k.boom_cylinder.max_speed_mps * (1 + 1e-4));
  EXPECT_LE(std::abs(out.cylinder_speed_mps[1]), f * k.dipper_cylinder.max_speed_mps * (1 + 1e-4));
  EXPECT_LE(std::abs(out.cylinder_speed_mps[2]), f * k.telescope_cylinder.max_speed_mps * (1 + 1e-4));
  // The flow limit binds (the sum of the flows, not just each cylinder alone).
  EXPECT_GT(out.flow_m3ps, 0.9 * f * k.pump_flow_max_m3ps);
  // The limited motion still goes towards the target (priorities keep the direction useful).
  const Eigen::Vector3d pv = ik.positionJacobian(0.0, midPose()) * out.velocity;
  EXPECT_GT(pv.dot(ref.velocity), 0.0);
}

TEST(ArmIk, StopsAtCylinderStrokeAndJointLimits) {
  HeapKinematics kin;
  ArmIk ik(kin);
  ArmJoints q = midPose();
  double cabin = 0.0;
  ArmIkReference ref;
  // A target above the reach pulls the boom to its top limit.
  ref.position = Eigen::Vector3d(2.0, 0.0, 12.0);
  for (int k = 0; k < 600; ++k) {
    const ArmIkOutput out = ik.solve(cabin, q, ref, 0.01);
    ASSERT_NE(out.status, ArmIkStatus::SolverFailed);
    integrate(cabin, q, out.velocity, 0.01);
    ASSERT_TRUE(kin.armJointsWithinLimits(q, 1e-6)) << "cycle " << k;
  }
}

TEST(ArmIk, LowerPriorityJointTaskResolvesRedundancyOnly) {
  HeapKinematics kin;
  ArmIk ik(kin);
  const ArmJoints q = midPose();
  ArmIkReference ref;
  ref.position = kin.gripperInBase(0.0, q).translation;  // hold the gripper still
  ref.has_joint_reference = true;
  ref.joint_position << 0.0, q.boom_rad, q.dipper_rad, q.telescope_m + 0.3, 0.0;  // but extend the telescope
  const ArmIkOutput out = ik.solve(0.0, q, ref, 0.01);
  ASSERT_EQ(out.status, ArmIkStatus::Ok);
  EXPECT_GT(out.velocity[3], 0.05);  // the redundancy moves the telescope out ...
  EXPECT_LT((ik.positionJacobian(0.0, q) * out.velocity).norm(), 1e-4);  // ... without moving the gripper
}

TEST(ArmIk, ForceLimitFromTheStaticModel) {
  HeapKinematics kin;
  ArmIkConfig heavy;
  heavy.payload_kg = 0.0;
  ArmIk ik(kin, heavy);
  const Eigen::Vector3d f = ik.staticCylinderForces(midPose());
  EXPECT_GT(f[0], 0.0);  // the boom cylinder pushes to hold the arm
  // With a payload at the force limit the IK refuses to extend the load outwards.
  const auto& k = kin.config();
  ArmIkConfig limit = heavy;
  const ArmJoints q = midPose();
  // Payload that puts the boom cylinder at its force limit in this pose.
  ArmIkConfig probe = heavy;
  probe.payload_kg = 1000.0;
  const double df = ArmIk(kin, probe).staticCylinderForces(q)[0] - f[0];
  limit.payload_kg = 1000.0 * (limit.force_limit_fraction * k.boom_cylinder.maxForce(true) - f[0]) / df;
  ArmIk at_limit(kin, limit);
  ArmIkReference ref;
  ref.position = kin.gripperInBase(0.0, q).translation + Eigen::Vector3d(0.5, 0.0, 0.0);  // reach further out
  const ArmIkOutput out = at_limit.solve(0.0, q, ref, 0.01);
  ASSERT_NE(out.status, ArmIkStatus::SolverFailed);
  // Moving out would raise the boom cylinder's force beyond the limit: radial speed ~ 0.
  const Eigen::Vector3d pv = at_limit.positionJacobian(0.0, q) * out.velocity;
  const ArmIkOutput free_out = ik.solve(0.0, q, ref, 0.01);
  const Eigen::Vector3d pv_free = ik.positionJacobian(0.0, q) * free_out.velocity;
  EXPECT_GT(pv_free.x(), 0.3);
  EXPECT_LT(pv.x(), 0.5 * pv_free.x());
  ArmJoints q2 = q;
  double cabin = 0.0;
  integrate(cabin, q2, out.velocity, 0.01);
  EXPECT_LE(at_limit.staticCylinderForces(q2)[0], limit.force_limit_fraction * k.boom_cylinder.maxForce(true) * (1 + 1e-6));
}

TEST(ArmIk, BadInputGivesAFailedStatusNotAThrow) {
  HeapKinematics kin;
  ArmIk ik(kin);
  ArmIkReference ref;
  ref.position = Eigen::Vector3d(std::nan(""), 0.0, 0.0);
  const ArmIkOutput out = ik.solve(0.0, midPose(), ref, 0.01);
  EXPECT_EQ(out.status, ArmIkStatus::SolverFailed);
  EXPECT_EQ(out.velocity.norm(), 0.0);
  ArmIkConfig bad;
  bad.limit_fraction = 1.5;
  EXPECT_THROW(ArmIk(kin, bad), InvalidArgument);
}

TEST(ArmIk, KeepsTheDipperAwayFromTheStretchSingularity) {
  // A target beyond the stretched arm: the IK stretches the arm as far as the singularity
  // margin allows and stays there (no elbow flip across q2 = 0), with a bounded residual.
  HeapKinematics kin;
  ArmIk ik(kin);
  ArmJoints q;
  q.boom_rad = 0.05;
  q.dipper_rad = -0.3;
  q.telescope_m = 1.2;
  double cabin = 0.0;
  ArmIkReference ref;
  ref.position = Eigen::Vector3d(8.3, 0.0, 1.4);
  double max_dipper = -10.0;
  for (int i = 0; i < 1500; ++i) {
    const ArmIkOutput out = ik.solve(cabin, q, ref, 0.01);
    ASSERT_NE(out.status, ArmIkStatus::SolverFailed);
    integrate(cabin, q, out.velocity, 0.01);
    if (i > 500) max_dipper = std::max(max_dipper, q.dipper_rad);
  }
  EXPECT_LE(max_dipper, -ik.config().dipper_singularity_margin_rad + 1e-3);
  EXPECT_GT(max_dipper, -ik.config().dipper_singularity_margin_rad - 0.05);  // stretched up to the margin
  EXPECT_NEAR(q.telescope_m, kin.config().telescope_max_m - ik.config().position_limit_margin, 2e-3);
  const Eigen::Vector3d p = kin.gripperInBase(cabin, q).translation;
  EXPECT_LT((p - ref.position).norm(), 0.35);  // as close as the reach allows (8.0 m)
}
