#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "sylva/core/error.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/machine/machine_model.hpp"

using sylva::InvalidArgument;
using sylva::machine::HeapKinematics;
using sylva::machine::HeapKinematicsConfig;
using sylva::machine::Leg;
using sylva::machine::MachineModel;

namespace {
double widthOf(const sylva::Polygon2& p) {
  Eigen::Vector2d lo, hi;
  p.boundingBox(lo, hi);
  return hi.y() - lo.y();
}
}  // namespace

TEST(MachineModel, HeapDefaultsMatchThePaper) {
  const MachineModel m = MachineModel::heapDefault();
  EXPECT_NO_THROW(m.validate());
  EXPECT_NEAR(widthOf(m.pathFootprint()), 2.4, 1e-9);      // paper Sec. 9.2
  EXPECT_NEAR(widthOf(m.approachFootprint()), 4.8, 1e-9);  // widest point
  EXPECT_DOUBLE_EQ(m.turning_radius_m, 8.3);
  EXPECT_DOUBLE_EQ(m.arm_reach_m, 8.0);
  // The approach footprint contains the path footprint (room for the cabin to turn).
  // (Keep the polygon alive: iterating pathFootprint().vertices() of a temporary dangles.)
  const sylva::Polygon2 path = m.pathFootprint();
  const sylva::Polygon2 approach = m.approachFootprint();
  for (const auto& v : path.vertices()) EXPECT_TRUE(approach.contains(0.999 * v));
  EXPECT_GT(m.approachFootprint().area(), m.pathFootprint().area());
}

TEST(MachineModel, YamlFileEqualsCompiledDefaults) {
  const MachineModel file = MachineModel::fromYaml(std::string(SYLVA_SOURCE_DIR) + "/config/machines/heap.yaml");
  EXPECT_EQ(file.toYaml(), MachineModel::heapDefault().toYaml());
}

TEST(MachineModel, YamlRoundTripAndOverrides) {
  MachineModel m =
      MachineModel::fromYamlText("turning_radius_m: 6.0\npath_footprint_xy: [3.2, 1.3, -3.2, 1.3, -3.2, -1.3, 3.2, -1.3]\n");
  EXPECT_DOUBLE_EQ(m.turning_radius_m, 6.0);
  EXPECT_NEAR(widthOf(m.pathFootprint()), 2.6, 1e-12);
  const MachineModel back = MachineModel::fromYamlText(m.toYaml());
  EXPECT_EQ(back.toYaml(), m.toYaml());
}

TEST(MachineModel, BadInputNamesTheField) {
  auto expectError = [](const std::string& yaml, const std::string& needle) {
    try {
      MachineModel::fromYamlText(yaml);
      ADD_FAILURE() << "no error for: " << yaml;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expectError("path_footprint_xy: [1, 2, 3]\n", "path_footprint_xy");
  expectError("approach_footprint_xy: [1, 1, 2, 2]\n", "approach_footprint_xy");
  expectError("turning_radius_m: -1\n", "turning_radius_m");
  expectError("arm_min_reach_m: 9\n", "arm_min_reach_m");
  expectError("path_footprint_xy: [5, 1, 6, 1, 6, 2]\n", "base origin");
  expectError("no_such_key: 1\n", "no_such_key");
  EXPECT_THROW(MachineModel::fromYaml("/nonexistent/heap.yaml"), sylva::IoError);
}

// ---- the footprints hold the tyres: the planner's machine is the one that drives ----

namespace {
/// The message of the InvalidArgument both machine file loaders throw for `yaml` ("" if
/// either accepts it, which fails the test).
std::string refusal(const std::string& yaml) {
  std::string model_error, kinematics_error;
  try {
    MachineModel::fromYamlText(yaml, "machine.yaml");
  } catch (const InvalidArgument& e) {
    model_error = e.what();
  }
  try {
    HeapKinematicsConfig::fromYamlText(yaml, "machine.yaml");
  } catch (const InvalidArgument& e) {
    kinematics_error = e.what();
  }
  EXPECT_FALSE(model_error.empty()) << "MachineModel::fromYamlText accepted:\n" << yaml;
  EXPECT_EQ(model_error, kinematics_error) << "the two loaders disagree on:\n" << yaml;
  return model_error;
}
bool has(const std::string& text, const std::string& needle) { return text.find(needle) != std::string::npos; }
}  // namespace

TEST(MachineModel, TheHeapTyresFillThePathFootprintsWidthAndLieInsideItsLength) {
  // Track 1.9 m + tyre width 0.5 m = 2.4 m, the paper's path footprint (Sec. 9.2); the tyres,
  // 1.1 m in diameter at neutral flexion, lie inside its 6.2 m length.
  const HeapKinematics kin;
  double x_min = 1e9, x_max = -1e9, y_max = 0.0;
  for (int i = 0; i < 4; ++i) {
    const Leg leg = static_cast<Leg>(i);
    const sylva::Polygon2 tyre = kin.tyreOutline(leg, kin.neutralFlexion(leg));
    EXPECT_NEAR(tyre.area(), 1.1 * 0.5, 1e-9);
    for (const auto& p : tyre.vertices()) {
      x_min = std::min(x_min, p.x());
      x_max = std::max(x_max, p.x());
      y_max = std::max(y_max, std::abs(p.y()));
    }
  }
  EXPECT_NEAR(y_max, 1.2, 1e-9);
  EXPECT_NEAR(0.5 * widthOf(MachineModel::heapDefault().pathFootprint()), y_max, 1e-9);
  EXPECT_GT(x_min, -3.1);
  EXPECT_LT(x_max, 3.1);
  EXPECT_NO_THROW(sylva::machine::requireFootprintsHoldTyres(MachineModel::heapDefault(), kin));
  // Steered, the outline turns about the wheel centre.
  const sylva::Polygon2 steered = kin.tyreOutline(Leg::RightRear, kin.neutralFlexion(Leg::RightRear), 0.3);
  Eigen::Vector2d lo, hi;
  steered.boundingBox(lo, hi);
  EXPECT_NEAR(hi.y() - lo.y(), 0.5 * std::cos(0.3) + 1.1 * std::sin(0.3), 1e-9);
}

TEST(MachineModel, AFootprintNarrowerThanTheTyresIsRefusedNamingBoth) {
  const std::string why = refusal("path_footprint_xy: [3.1, 1.1, -3.1, 1.1, -3.1, -1.1, 3.1, -1.1]\n");
  EXPECT_TRUE(has(why, "machine.yaml: ")) << why;
  EXPECT_TRUE(has(why, "MachineModel.path_footprint_xy")) << why;
  EXPECT_TRUE(has(why, "left front leg")) << why;
  EXPECT_TRUE(has(why, "reaches 0.100 m past")) << why;
  EXPECT_TRUE(has(why, "kinematics.wheel_width_m")) << why;
  EXPECT_TRUE(has(why, "kinematics.leg_mount_xyz")) << why;
  EXPECT_TRUE(has(why, "|y| 1.20 m")) << why;
}

TEST(MachineModel, WheelsWiderThanTheFootprintAreRefused) {
  // The machine's own footprint, its tyres moved 5 cm out (a wider track) or made wider.
  std::string why = refusal("kinematics:\n  leg_mount_xyz: [1.6, 1.0, 1.65, 1.6, -1.0, 1.65, -1.8, 1.0, 1.65, -1.8, -1.0, 1.65]\n");
  EXPECT_TRUE(has(why, "path_footprint_xy")) << why;
  EXPECT_TRUE(has(why, "reaches 0.050 m past")) << why;
  why = refusal("kinematics:\n  wheel_width_m: 0.6\n");
  EXPECT_TRUE(has(why, "path_footprint_xy")) << why;
  EXPECT_TRUE(has(why, "0.60 m wide")) << why;
}

TEST(MachineModel, AFootprintShorterThanTheWheelBaseIsRefused) {
  // The rear tyres reach x = -1.8 - 1.3 sin(0.55) - 0.55 = -3.03 m.
  const std::string why = refusal("path_footprint_xy: [3.1, 1.2, -3.0, 1.2, -3.0, -1.2, 3.1, -1.2]\n");
  EXPECT_TRUE(has(why, "left rear leg")) << why;
  EXPECT_TRUE(has(why, "rear_flexion_neutral_rad 0.55")) << why;
  EXPECT_TRUE(has(why, "x -3.03 to 2.83 m")) << why;
  // Longer rear legs take the tyres out of the shipped footprint.
  EXPECT_TRUE(has(refusal("kinematics:\n  leg_length_m: 1.45\n"), "rear leg")) << "1.45 m legs";
}

TEST(MachineModel, TheApproachFootprintMustHoldTheTyresToo) {
  const std::string why = refusal(
      "approach_footprint_xy: [3.1, 1.0, 1.4, 2.4, -1.4, 2.4, -3.1, 1.0, -3.1, -1.0, -1.4, -2.4, 1.4, -2.4, 3.1, -1.0]\n");
  EXPECT_TRUE(has(why, "MachineModel.approach_footprint_xy")) << why;
}

TEST(MachineModel, AFootprintEdgeCuttingIntoATyreIsRefusedThoughEveryCornerIsInside) {
  // A notch in the side between the front tyre's corners (x 1.73 to 2.83 m): every corner of
  // the tyre is inside, the footprint's edge is not outside the tyre.
  const std::string why = refusal(
      "path_footprint_xy: [3.1, 1.2, 2.5, 1.2, 2.3, 1.0, 2.1, 1.2, -3.1, 1.2, -3.1, -1.2, 3.1, -1.2]\n");
  EXPECT_TRUE(has(why, "left front leg")) << why;
}

// ---- the retracted arm: one pose (the kinematics'), inside the path footprint ----

TEST(MachineModel, TheRetractedArmIsMeasuredOnTheKinematicsAndFitsThePathFootprint) {
  const HeapKinematics kin(HeapKinematicsConfig::heapDefault());
  const sylva::machine::ArmJoints r = kin.retractPose();
  // The gripper hangs 2.45 m ahead; its open jaws (0.9 m) reach 0.45 m beyond, farther than
  // the gripper sphere (0.25 m) and the dipper's end.
  const double gripper = kin.gripperInCabin(r).x();
  EXPECT_NEAR(gripper, 2.446, 0.001);
  const sylva::machine::ArmOutline o = kin.armOutline(r);
  EXPECT_NEAR(o.ahead_m, gripper + 0.45, 1e-9);
  EXPECT_EQ(o.farthest_part, "open jaws");
  EXPECT_NEAR(o.half_width_m, 0.45, 1e-9);
  EXPECT_NEAR(o.behind_m, 0.55 - 0.2, 1e-9);  // the boom pivot's capsule
  EXPECT_NEAR(MachineModel::heapDefault().arm_retracted_reach_m, o.ahead_m, 0.05);
  EXPECT_NO_THROW(sylva::machine::requireRetractedArmInFootprint(MachineModel::heapDefault(), kin));
  // Without the jaws' span the gripper sphere reaches farthest.
  HeapKinematicsConfig narrow;
  narrow.gripper_jaw_span_m = 0.3;
  const sylva::machine::ArmOutline n = HeapKinematics(narrow).armOutline(r);
  EXPECT_EQ(n.farthest_part, "gripper");
  EXPECT_NEAR(n.ahead_m, gripper + 0.25, 1e-9);
  // Stretched, the arm reaches 8 m and the outline with it.
  sylva::machine::ArmJoints out;
  out.boom_rad = 0.0;
  out.dipper_rad = 0.0;
  out.telescope_m = 1.35;
  EXPECT_NEAR(kin.armOutline(out).ahead_m, 8.0 + 0.45, 1e-9);
}

TEST(MachineModel, ARetractedArmOutsideThePathFootprintIsRefusedNamingBoth) {
  // The simulator's former transport pose: the gripper 3.95 m ahead, its jaws 4.40 m.
  std::string why = refusal("kinematics:\n  retract_boom_rad: 0.6\n  retract_dipper_rad: -2.0\n");
  EXPECT_TRUE(has(why, "machine.yaml: ")) << why;
  EXPECT_TRUE(has(why, "MachineModel.path_footprint_xy (x -3.10 to 3.10 m")) << why;
  EXPECT_TRUE(has(why, "does not contain the retracted arm")) << why;
  EXPECT_TRUE(has(why, "kinematics.retract_boom_rad 0.600, retract_dipper_rad -2.000")) << why;
  EXPECT_TRUE(has(why, "its open jaws")) << why;
  // A footprint shorter than the retracted arm (but holding the tyres, which reach 2.83 m).
  why = refusal("path_footprint_xy: [2.85, 1.2, -3.1, 1.2, -3.1, -1.2, 2.85, -1.2]\n");
  EXPECT_TRUE(has(why, "does not contain the retracted arm")) << why;
  EXPECT_TRUE(has(why, "past the footprint")) << why;
  // Jaws wider than the footprint.
  why = refusal("kinematics:\n  gripper_jaw_span_m: 2.6\n");
  EXPECT_TRUE(has(why, "does not contain the retracted arm")) << why;
  EXPECT_TRUE(has(why, "1.300 m to either side")) << why;
}

TEST(MachineModel, AnArmRetractedReachOtherThanTheMeasuredOneIsRefused) {
  std::string why = refusal("arm_retracted_reach_m: 2.4\n");
  EXPECT_TRUE(has(why, "MachineModel.arm_retracted_reach_m (2.400 m) disagrees with the kinematics")) << why;
  EXPECT_TRUE(has(why, "reaches 2.89")) << why;
  EXPECT_TRUE(has(why, "set arm_retracted_reach_m to 2.90")) << why;
  // A retract pose that folds the arm closer leaves the shipped 2.9 m too long.
  why = refusal("kinematics:\n  retract_boom_rad: 1.2\n  retract_dipper_rad: -2.6\n");
  EXPECT_TRUE(has(why, "arm_retracted_reach_m (2.900 m) disagrees")) << why;
  // The retract pose is within the joint and cylinder limits, or the kinematics refuse it.
  HeapKinematicsConfig bad;
  bad.retract_dipper_rad = -3.0;
  EXPECT_THROW(HeapKinematics{bad}, InvalidArgument);
}
