// The MuJoCo machine behind the HEAP CAN protocol (CanBridgedMachine): commands and joint
// state cross the DBC-encoded bus, and the path follower drives the simulator through it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <memory>

#include "sylva/control/path_follower.hpp"
#include "sylva/core/error.hpp"
#include "sylva/hardware/can_bridged_machine.hpp"
#include "sylva/hardware/candump_log.hpp"
#include "sylva/hardware/heap_protocol.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::hardware;
using machine::MachineCommand;
using machine::MachineMode;

namespace {

std::shared_ptr<sim::SimulatedMachine> flatGroundMachine() { return std::make_shared<sim::SimulatedMachine>(); }

MachineCommand driveCommand(double speed_mps) {
  MachineCommand c;
  c.wheel_speed_mps = speed_mps;
  c.mode_request = MachineMode::Autonomous;
  return c;
}

}  // namespace

TEST(CanBridgedMachine, ComesUpAutonomousAndDrivesThePlantThroughTheBus) {
  auto plant = flatGroundMachine();
  CanBridgedMachine m(plant, loadHeapDbc());
  EXPECT_EQ(m.state().mode, MachineMode::Autonomous);
  const double x0 = plant->truePose().translation.x();
  for (int i = 0; i < 400; ++i) {  // 4 s at 0.8 m/s after the ramp
    EXPECT_NE(m.command(driveCommand(0.8)), machine::CommandStatus::Rejected);
    ASSERT_TRUE(m.advance()) << "cycle " << i << ", stop reasons " << m.canMachine().diagnostics().stop_reasons;
  }
  const auto s = m.state();
  EXPECT_NEAR(s.forward_speed_mps, 0.8, 0.05);                   // decoded from the CAN state messages
  EXPECT_NEAR(s.forward_speed_mps, plant->state().forward_speed_mps, 0.02);
  EXPECT_GT(plant->truePose().translation.x() - x0, 2.0);
  EXPECT_NEAR(s.base_pose.translation.x(), plant->state().base_pose.translation.x(), 1e-9);  // side channel
  EXPECT_NEAR(s.time_s, plant->state().time_s, 0.021);  // one or two cycles of bus latency
  const auto d = m.canMachine().diagnostics();
  EXPECT_GT(d.frames_received, 400u);
  EXPECT_EQ(d.checksum_errors + d.out_of_order + d.late_frames + d.safe_stops, 0u);
}

TEST(CanBridgedMachine, OperatorStopAndLostHeartbeatStopTheSimulator) {
  auto plant = flatGroundMachine();
  CanBridgedMachine m(plant, loadHeapDbc());
  for (int i = 0; i < 300; ++i) {
    m.command(driveCommand(1.0));
    m.advance();
  }
  ASSERT_GT(plant->state().forward_speed_mps, 0.8);
  m.operatorStop(true);
  for (int i = 0; i < 300; ++i) {
    m.command(driveCommand(1.0));
    m.advance();
  }
  EXPECT_LT(std::abs(plant->state().forward_speed_mps), 0.05);
  EXPECT_NE(m.state().mode, MachineMode::Autonomous);
  m.operatorStop(false);

  // The controller stops sending heartbeats: sylva's watchdog puts the machine in a safe stop.
  for (int i = 0; i < 300; ++i) {
    m.command(driveCommand(1.0));
    m.advance();
  }
  ASSERT_GT(plant->state().forward_speed_mps, 0.8) << "drives again after the stop is released";
  m.controller().setSendHeartbeat(false);
  bool advanced = true;
  for (int i = 0; i < 300; ++i) {
    m.command(driveCommand(1.0));
    advanced = m.advance();
  }
  EXPECT_FALSE(advanced);
  EXPECT_TRUE(m.canMachine().diagnostics().safe_stop_active);
  EXPECT_LT(std::abs(plant->state().forward_speed_mps), 0.05);
}

TEST(CanBridgedMachine, PathFollowerDrivesACuspThroughTheBusAndTheBusIsRecorded) {
  const auto log = std::filesystem::temp_directory_path() / "sylva_can_bridge_test.log";
  std::uint64_t recorded = 0;
  {  // the recording is complete once the bridge is gone
    auto plant = flatGroundMachine();
    CanBridgeConfig cfg;
    cfg.record_path = log.string();
    CanBridgedMachine m(plant, loadHeapDbc(), cfg);
    // 8 m forward, then 6 m back along the same line: one cusp.
    std::vector<Pose2> poses;
    std::vector<int> dirs;
    const Pose2 start = m.state().base_pose.toPose2();
    for (int i = 0; i <= 16; ++i) poses.emplace_back(start.x + 0.5 * i, start.y, start.yaw_rad), dirs.push_back(1);
    for (int i = 1; i <= 12; ++i) poses.emplace_back(start.x + 8.0 - 0.5 * i, start.y, start.yaw_rad), dirs.push_back(-1);
    control::PathFollower follower(plant->kinematics());
    const auto r = follower.follow(m, control::TrackingPath::fromPoses(poses, dirs));
    EXPECT_EQ(r.status, control::TrackingStatus::GoalReached) << "fault " << r.machine_fault;
    EXPECT_EQ(r.cusps_done, 1);
    EXPECT_LT(r.final_position_error_m, 0.5);
    EXPECT_LT(r.max_error_m, 0.3);
    recorded = m.framesRecorded();
  }
  EXPECT_GT(recorded, 1000u);
  const auto records = readCandumpLog(log.string());
  EXPECT_EQ(records.size(), recorded);
  std::filesystem::remove(log);
}

TEST(CanBridgedMachine, RejectsBadConfigurations) {
  auto plant = flatGroundMachine();
  EXPECT_THROW(CanBridgedMachine(nullptr, loadHeapDbc()), InvalidArgument);
  CanBridgeConfig cfg;
  cfg.machine.control_period_s = 0.02;  // the simulator runs at 100 Hz
  EXPECT_THROW(CanBridgedMachine(plant, loadHeapDbc(), cfg), InvalidArgument);
  cfg = CanBridgeConfig{};
  cfg.loss_probability = 1.5;
  EXPECT_THROW(CanBridgedMachine(plant, loadHeapDbc(), cfg), InvalidArgument);
  cfg = CanBridgeConfig{};
  cfg.controller.autonomy_enabled = false;
  EXPECT_THROW(CanBridgedMachine(plant, loadHeapDbc(), cfg), Error);
  cfg = CanBridgeConfig{};
  cfg.record_path = "/nonexistent-dir/bus.log";
  EXPECT_THROW(CanBridgedMachine(plant, loadHeapDbc(), cfg), IoError);
}
