#include <gtest/gtest.h>

#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/machine/machine_model.hpp"
#include "sylva/machine/hydraulics.hpp"

using namespace sylva;
using namespace sylva::machine;

TEST(HeapKinematics, DefaultsAreValidAndMatchTheYamlFile) {
  HeapKinematicsConfig c;
  EXPECT_NO_THROW(c.validate());
  EXPECT_NEAR(c.totalMassKg(), 12000.0, 1e-6);
  // One file describes the machine: heap.yaml's `kinematics:` section holds these fields.
  const auto from_file = HeapKinematicsConfig::fromYaml(std::string(SYLVA_SOURCE_DIR) + "/config/machines/heap.yaml");
  EXPECT_EQ(from_file.toYaml(), c.toYaml());
  // A flat file of kinematic keys (the former heap_kinematics.yaml layout) still loads, and
  // the section wins over a flat key; each loader checks the other's part of the file.
  EXPECT_DOUBLE_EQ(HeapKinematicsConfig::fromYamlText("wheel_radius_m: 0.6\n").wheel_radius_m, 0.6);
  // (Tyres that fit the footprint: 0.7 m ones reach past its rear end, requireFootprintsHoldTyres.)
  EXPECT_DOUBLE_EQ(HeapKinematicsConfig::fromYamlText("wheel_radius_m: 0.6\nkinematics:\n  wheel_radius_m: 0.5\n").wheel_radius_m, 0.5);
  EXPECT_DOUBLE_EQ(HeapKinematicsConfig::fromYamlText("turning_radius_m: 7\nkinematics:\n  arm_mass_kg: 900\n").arm_mass_kg, 900.0);
  EXPECT_DOUBLE_EQ(MachineModel::fromYamlText("turning_radius_m: 7\nkinematics:\n  arm_mass_kg: 900\n").turning_radius_m, 7.0);
  EXPECT_THROW(MachineModel::fromYamlText("kinematics:\n  wheel_radius_m: -1\n"), InvalidArgument);
  EXPECT_THROW(HeapKinematicsConfig::fromYamlText("turning_radius_m: -1\n"), InvalidArgument);
  EXPECT_THROW(HeapKinematicsConfig::fromYamlText("kinematics:\n  no_such_key: 1\n"), InvalidArgument);
  // Round trip through YAML keeps every field.
  const auto again = HeapKinematicsConfig::fromYamlText(c.toYaml());
  EXPECT_EQ(again.toYaml(), c.toYaml());
}

TEST(HeapKinematics, InvalidConfigNamesTheField) {
  HeapKinematicsConfig c;
  c.leg_mount_xyz.pop_back();
  try {
    c.validate();
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("leg_mount_xyz"), std::string::npos);
  }
  c = HeapKinematicsConfig{};
  c.boom_cylinder.rod_m = 0.5;
  EXPECT_THROW(c.validate(), InvalidArgument);
  EXPECT_THROW(HeapKinematicsConfig::fromYamlText("wheel_radius_m: -1\n"), InvalidArgument);
  EXPECT_THROW(HeapKinematicsConfig::fromYamlText("no_such_key: 1\n"), InvalidArgument);
  // The jaw zone is the dipper's last part: none, or longer than the dipper, is refused by name.
  EXPECT_DOUBLE_EQ(HeapKinematicsConfig::fromYamlText("kinematics:\n  gripper_jaw_zone_m: 0.8\n").gripper_jaw_zone_m, 0.8);
  for (const double zone : {0.0, -0.5, 2.5, 3.0}) {
    c = HeapKinematicsConfig{};
    c.gripper_jaw_zone_m = zone;
    try {
      c.validate();
      FAIL() << "gripper_jaw_zone_m " << zone << " accepted";
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find("gripper_jaw_zone_m"), std::string::npos) << e.what();
    }
  }
}

TEST(HeapKinematics, NeutralStanceTouchesTheGround) {
  HeapKinematics k;
  for (int i = 0; i < kLegCount; ++i) {
    const Leg leg = static_cast<Leg>(i);
    const Eigen::Vector3d c = k.contactPoint(leg, k.neutralFlexion(leg));
    EXPECT_NEAR(c.z(), 0.0, 0.02) << "leg " << i;
  }
  const auto xy = k.neutralContactsXy();
  EXPECT_GT(xy[0].x(), 2.0);   // front wheels ahead of the hips
  EXPECT_LT(xy[2].x(), -2.0);  // rear wheels behind
  EXPECT_GT(xy[0].y(), 0.0);
  EXPECT_LT(xy[1].y(), 0.0);
}

TEST(HeapKinematics, LegForwardInverseRoundTrip) {
  HeapKinematics k;
  for (int i = 0; i < kLegCount; ++i) {
    const Leg leg = static_cast<Leg>(i);
    for (double f : {-0.9, -0.3, 0.0, 0.4, 1.0}) {
      for (double a : {-0.2, 0.0, 0.15}) {
        const Eigen::Vector3d w = k.wheelCenter(leg, f, a);
        EXPECT_NEAR((w - k.hip(leg)).norm(), k.config().leg_length_m, 1e-12);
        double f2 = 0, a2 = 0;
        EXPECT_TRUE(k.legIk(leg, w, f2, a2));
        EXPECT_NEAR(f2, f, 1e-9);
        EXPECT_NEAR(a2, a, 1e-9);
      }
    }
    double f = 0, a = 0;
    // Pointing straight up is far beyond the flexion stops.
    EXPECT_FALSE(k.legIk(leg, k.hip(leg) + Eigen::Vector3d(-1.0, 0.0, 0.2), f, a));
    EXPECT_LE(f, k.config().flexion_max_rad);
    const double hip_h = 1.5;
    const double fh = k.flexionForHipHeight(leg, hip_h);
    EXPECT_NEAR(k.hip(leg).z() - k.contactPoint(leg, fh).z(), hip_h, 1e-9);
    EXPECT_EQ(fh < 0.0, k.neutralFlexion(leg) < 0.0);
    // Quasi-static force map is the inverse of the torque map.
    const double tau = k.torqueFromVerticalForce(leg, fh, 30000.0);
    EXPECT_NEAR(k.verticalForceFromTorque(leg, fh, tau), 30000.0, 1e-6);
  }
}

TEST(HeapKinematics, ArmReachAndIkRoundTrip) {
  HeapKinematics k;
  ArmJoints straight;
  straight.boom_rad = 0.0;
  straight.dipper_rad = 0.0;
  straight.telescope_m = k.config().telescope_max_m;
  EXPECT_NEAR(k.gripperInCabin(straight).x(), 8.0, 1e-9);  // paper: reach of about 8 m
  for (double r : {3.0, 4.5, 6.0, 7.5}) {
    for (double yaw : {-3.0, -1.2, 0.0, 0.7, 2.9}) {
      const Eigen::Vector3d target(r * std::cos(yaw), r * std::sin(yaw), 1.2);
      const ArmIkSolution s = k.armIk(target, 0.3);
      ASSERT_EQ(s.status, IkStatus::Ok) << "r " << r << " yaw " << yaw;
      EXPECT_TRUE(k.armJointsWithinLimits(s.joints));
      const Pose3 g = k.gripperInBase(s.cabin_yaw_rad, s.joints);
      EXPECT_NEAR((g.translation - target).norm(), 0.0, 1e-6);
      EXPECT_NEAR(wrapAngle(g.rpy().z() - 0.3), 0.0, 1e-9);
    }
  }
  EXPECT_EQ(k.armIk(Eigen::Vector3d(12.0, 0.0, 1.0)).status, IkStatus::OutOfReach);
}

TEST(HeapKinematics, ArmJointsOfAStateAreItsFourJoints) {
  MachineState s;
  s.arm.boom_rad = 0.61;
  s.arm.dipper_rad = -1.93;
  s.arm.telescope_m = 0.37;
  s.arm.gripper_yaw_rad = -0.42;
  s.arm.gripper_roll_rad = 0.2;  // hangs free: not a joint of the model
  s.cabin_yaw_rad = 1.1;         // the cabin is no arm joint either
  const ArmJoints q = armJoints(s);
  EXPECT_EQ(q.boom_rad, 0.61);
  EXPECT_EQ(q.dipper_rad, -1.93);
  EXPECT_EQ(q.telescope_m, 0.37);
  EXPECT_EQ(q.gripper_yaw_rad, -0.42);
  // The forward kinematics of the state: the gripper's yaw is the cabin's plus the rotator's.
  const HeapKinematics k;
  EXPECT_NEAR(wrapAngle(k.gripperInBase(s.cabin_yaw_rad, q).rpy().z() - (1.1 - 0.42)), 0.0, 1e-12);
}

TEST(HeapKinematics, ArmJacobianMatchesFiniteDifferences) {
  HeapKinematics k;
  ArmJoints q;
  q.boom_rad = 0.3;
  q.dipper_rad = -1.2;
  q.telescope_m = 0.6;
  const auto j = k.armJacobian(q);
  const double h = 1e-6;
  for (int c = 0; c < 3; ++c) {
    ArmJoints qp = q, qm = q;
    double* fields_p[3] = {&qp.boom_rad, &qp.dipper_rad, &qp.telescope_m};
    double* fields_m[3] = {&qm.boom_rad, &qm.dipper_rad, &qm.telescope_m};
    *fields_p[c] += h;
    *fields_m[c] -= h;
    const Eigen::Vector3d d = (k.gripperInCabin(qp) - k.gripperInCabin(qm)) / (2 * h);
    EXPECT_NEAR(j(0, c), d.x(), 1e-6);
    EXPECT_NEAR(j(1, c), d.z(), 1e-6);
  }
}

TEST(Hydraulics, CylinderGeometryAndFlow) {
  HeapKinematicsConfig c;
  const CylinderConfig& boom = c.boom_cylinder;
  const double q = 0.4;
  const double h = 1e-6;
  EXPECT_NEAR(boom.lengthRate(q), (boom.length(q + h) - boom.length(q - h)) / (2 * h), 1e-6);
  EXPECT_GT(boom.flow(q, 0.1), 0.0);
  EXPECT_GT(boom.flow(q, -0.1), 0.0);
  // Extending fills the piston side, retracting the smaller annulus: more flow when extending.
  const double ext = boom.flow(q, boom.lengthRate(q) > 0 ? 0.1 : -0.1);
  const double ret = boom.flow(q, boom.lengthRate(q) > 0 ? -0.1 : 0.1);
  EXPECT_GT(ext, ret);
  EXPECT_GT(boom.maxForce(true), boom.maxForce(false));
  EXPECT_DOUBLE_EQ(c.telescope_cylinder.length(0.5), c.telescope_cylinder.stroke_min_m + 0.5);
}

TEST(Hydraulics, ActuatorDelayLagAndRateLimit) {
  HydraulicActuatorConfig cfg;
  cfg.delay_s = 0.05;
  cfg.time_constant_s = 0.0;
  cfg.max_rate = 0.5;
  HydraulicActuator act(cfg, 0.01, 0.0);
  for (int i = 0; i < 5; ++i) EXPECT_DOUBLE_EQ(act.step(1.0), 0.0);  // transport delay
  act.step(1.0);
  EXPECT_NEAR(act.output(), 0.005, 1e-12);  // rate limited: 0.5/s * 0.01 s
  for (int i = 0; i < 400; ++i) act.step(1.0);
  EXPECT_NEAR(act.output(), 1.0, 1e-9);
  cfg.max_rate = -1.0;
  EXPECT_THROW(HydraulicActuator(cfg, 0.01), InvalidArgument);
}
