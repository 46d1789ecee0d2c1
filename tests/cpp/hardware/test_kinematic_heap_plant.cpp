// KinematicHeapPlant, the CAN test controller's machine: its gripper moves at the machine
// file's rate (HeapKinematicsConfig::gripper_close_time_s), as the simulator's does.
#include <gtest/gtest.h>

#include <string>

#include "sylva/core/error.hpp"
#include "sylva/hardware/heap_controller_node.hpp"
#include "sylva/machine/heap_kinematics.hpp"

using sylva::InvalidArgument;
using sylva::hardware::KinematicHeapPlant;
using sylva::hardware::KinematicHeapPlantConfig;
using sylva::machine::GripperCommand;
using sylva::machine::HeapKinematicsConfig;
using sylva::machine::MachineCommand;
using sylva::machine::MachineState;

namespace {

// Machine time (s) the plant's jaws take from fully open to closed.
double closingTime(const KinematicHeapPlantConfig& config) {
  KinematicHeapPlant plant(config);
  MachineState s;
  s.arm.gripper_opening = 1.0;
  MachineCommand c;
  c.gripper = GripperCommand::Close;
  const double dt = 0.01;
  int cycles = 0;
  while (s.arm.gripper_opening > 1e-9 && cycles < 100000) {
    plant.step(c, dt, s);
    ++cycles;
  }
  return cycles * dt;
}

}  // namespace

TEST(KinematicHeapPlant, TheJawsCloseInTheMachineFilesTime) {
  const double machine_file = HeapKinematicsConfig{}.gripper_close_time_s;
  EXPECT_DOUBLE_EQ(KinematicHeapPlantConfig{}.gripper_close_time_s, machine_file);
  EXPECT_NEAR(closingTime(KinematicHeapPlantConfig{}), machine_file, 0.011);  // was 1 s, an assumption of its own
  KinematicHeapPlantConfig slow;
  slow.gripper_close_time_s = 3.5;
  EXPECT_NEAR(closingTime(slow), 3.5, 0.011);
  // Opening takes the same time.
  KinematicHeapPlant plant(slow);
  MachineState s;
  s.arm.gripper_opening = 0.0;
  MachineCommand c;
  c.gripper = GripperCommand::Open;
  for (int i = 0; i < 175; ++i) plant.step(c, 0.01, s);
  EXPECT_NEAR(s.arm.gripper_opening, 0.5, 1e-9);
}

TEST(KinematicHeapPlant, ABadGripperTimeIsRefusedByName) {
  KinematicHeapPlantConfig c;
  c.gripper_close_time_s = 0.0;
  try {
    KinematicHeapPlant plant(c);
    FAIL() << "gripper_close_time_s 0 accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("KinematicHeapPlantConfig.gripper_close_time_s"), std::string::npos)
        << e.what();
  }
}

TEST(KinematicHeapPlant, FromKinematicsTakesALoadedMachineFilesNumbers) {
  // A machine file other than the compiled defaults: its jaws, wheels and mass, not HEAP's.
  HeapKinematicsConfig k;
  k.gripper_close_time_s = 3.0;
  k.wheel_radius_m = 0.5;
  k.arm_mass_kg += 500.0;
  const KinematicHeapPlantConfig c = KinematicHeapPlantConfig::fromKinematics(k);
  EXPECT_DOUBLE_EQ(c.gripper_close_time_s, 3.0);
  EXPECT_DOUBLE_EQ(c.wheel_radius_m, 0.5);
  EXPECT_DOUBLE_EQ(c.machine_mass_kg, k.totalMassKg());
  // The wheelbase between the wheel centres: the hips are 3.4 m apart (1.60 and -1.80 m), the
  // legs at neutral flexion move the wheels from there.
  const sylva::machine::HeapKinematics kin(k);
  const double front = kin.wheelCenter(sylva::machine::Leg::LeftFront,
                                       kin.neutralFlexion(sylva::machine::Leg::LeftFront)).x();
  const double rear = kin.wheelCenter(sylva::machine::Leg::LeftRear,
                                      kin.neutralFlexion(sylva::machine::Leg::LeftRear)).x();
  EXPECT_NEAR(c.wheelbase_m, front - rear, 1e-9);
  EXPECT_GT(c.wheelbase_m, 2.5);
  EXPECT_LT(c.wheelbase_m, 5.0);
  EXPECT_NEAR(closingTime(c), 3.0, 0.011);
  // Invalid kinematics are refused, naming the field.
  k.gripper_close_time_s = -1.0;
  try {
    (void)KinematicHeapPlantConfig::fromKinematics(k);
    FAIL() << "negative gripper_close_time_s accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("gripper_close_time_s"), std::string::npos) << e.what();
  }
}
