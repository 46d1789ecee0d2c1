// HeapCanMachine against the simulated HEAP controller on a virtual bus with a manual
// clock: normal operation, limits, modes and every fault with its documented reaction
// (docs/can_protocol.md, "Faults").
#include <gtest/gtest.h>

#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/hardware/candump_log.hpp"
#include "sylva/hardware/heap_can_machine.hpp"
#include "sylva/hardware/heap_controller_node.hpp"
#include "sylva/hardware/heap_protocol.hpp"
#include "sylva/hardware/virtual_can_bus.hpp"

using namespace sylva;
using namespace sylva::hardware;
using machine::CommandStatus;
using machine::MachineCommand;
using machine::MachineMode;

namespace {

class HeapCanMachineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    VirtualCanBusConfig cfg;
    cfg.manual_clock = true;
    bus = VirtualCanBus::create(cfg);
    bus->setTime(t);
    ctrl_node = bus->createNode("ctrl");
    sylva_node = bus->createNode("vcan0");
    spy = bus->createNode("spy");
    db = loadHeapDbc();
    ctrl = std::make_unique<HeapControllerNode>(ctrl_node, db);
    machine = std::make_unique<HeapCanMachine>(sylva_node, db);
  }

  /// One 10 ms control cycle: controller first (its state is on the bus), then sylva.
  bool step() {
    bus->setTime(t);
    ctrl->step(t, 0.01);
    const bool ok = machine->cycle();
    t += 0.01;
    return ok;
  }
  bool steps(int n, const MachineCommand* c = nullptr) {
    bool ok = true;
    for (int i = 0; i < n; ++i) {
      if (c) machine->command(*c);
      ok = step();
    }
    return ok;
  }
  static MachineCommand drive(double speed = 0.5, double steer = 0.1) {
    MachineCommand c;
    c.wheel_speed_mps = speed;
    c.steering_rad = {steer, steer, -steer, -steer};
    c.arm_velocity = {0.1, -0.05, 0.02};
    c.gripper = machine::GripperCommand::Close;
    return c;
  }
  void becomeAutonomous() {
    const MachineCommand c = drive();
    for (int i = 0; i < 10 && machine->state().mode != MachineMode::Autonomous; ++i) {
      machine->command(c);
      step();
    }
    ASSERT_EQ(machine->state().mode, MachineMode::Autonomous);
  }
  /// A frame of `name` as the controller would send it, with the given counter.
  CanFrame forged(const std::string& name, const std::map<std::string, double>& values, std::uint8_t counter) {
    CanFrame f = db.encode(name, values);
    sealHeapFrame(db.requireMessage(name), f, counter);
    return f;
  }
  std::uint8_t lastCounterOf(std::uint32_t id) {
    CanFrame f, last;
    bool found = false;
    while (spy->receive(f, 0) == CanIoStatus::Ok)
      if (f.id == id) last = f, found = true;
    EXPECT_TRUE(found);
    return static_cast<std::uint8_t>(last.data[6] & 0xF);
  }

  double t = 1000.0;
  std::shared_ptr<VirtualCanBus> bus;
  std::shared_ptr<VirtualCanNode> ctrl_node, sylva_node, spy;
  DbcDatabase db;
  std::unique_ptr<HeapControllerNode> ctrl;
  std::unique_ptr<HeapCanMachine> machine;
};

}  // namespace

TEST_F(HeapCanMachineTest, StartsInManualAndRejectsMotionUntilAutonomous) {
  EXPECT_TRUE(step());
  const auto s = machine->state();
  EXPECT_TRUE(s.valid);
  EXPECT_EQ(s.mode, MachineMode::Manual);
  EXPECT_EQ(machine->command(drive()), CommandStatus::Rejected);
  step();  // the mode request goes out
  step();  // the controller grants Autonomous and reports it
  EXPECT_EQ(machine->state().mode, MachineMode::Autonomous);
  EXPECT_EQ(machine->command(drive()), CommandStatus::Accepted);
  EXPECT_EQ(machine->state().faults, 0u);
}

TEST_F(HeapCanMachineTest, CommandsReachTheControllerAndStateComesBack) {
  becomeAutonomous();
  const MachineCommand c = drive(0.8, 0.2);
  steps(150, &c);  // 1.5 s: the first-order drive (0.3 s) settles
  const auto applied = ctrl->appliedCommand();
  EXPECT_NEAR(applied.wheel_speed_mps, 0.8, 1e-3);
  EXPECT_NEAR(applied.steering_rad[0], 0.2, 1e-3);
  EXPECT_NEAR(applied.steering_rad[3], -0.2, 1e-3);
  EXPECT_NEAR(applied.arm_velocity[1], -0.05, 1e-4);
  EXPECT_EQ(applied.gripper, machine::GripperCommand::Close);
  const auto plant = ctrl->plantState();
  const auto s = machine->state();
  EXPECT_TRUE(s.valid);
  EXPECT_NEAR(s.forward_speed_mps, plant.forward_speed_mps, 2e-3);
  EXPECT_NEAR(s.forward_speed_mps, 0.8, 0.01);
  EXPECT_NEAR(s.legs[0].steering_rad, plant.legs[0].steering_rad, 2e-4);
  EXPECT_NEAR(s.yaw_rate_radps, plant.yaw_rate_radps, 2e-4);
  EXPECT_GT(s.yaw_rate_radps, 0.05);  // front left, rear right: turns left
  EXPECT_NEAR(s.arm.boom_rad, plant.arm.boom_rad, 2e-4);
  EXPECT_NEAR(s.imu.linear_acceleration_mps2[2], 9.81, 1e-3);  // Motorola-encoded IMU
  EXPECT_NEAR(s.legs[2].contact_force_n, plant.legs[2].contact_force_n, 25.0);
  const auto d = machine->diagnostics();
  EXPECT_EQ(d.checksum_errors + d.counter_jumps + d.out_of_order + d.late_frames, 0u);
  EXPECT_EQ(ctrl->commandFramesRejected(), 0u);
}

TEST_F(HeapCanMachineTest, CommandsAreClampedToTheLimits) {
  becomeAutonomous();
  MachineCommand c = drive(5.0, 1.0);
  EXPECT_EQ(machine->command(c), CommandStatus::Clamped);
  step();
  step();
  EXPECT_NEAR(ctrl->appliedCommand().wheel_speed_mps, machine->config().limits.max_wheel_speed_mps, 1e-3);
  EXPECT_NEAR(ctrl->appliedCommand().steering_rad[0], machine->config().limits.max_steering_rad, 1e-3);
  EXPECT_TRUE(machine->state().faults & machine::kFaultLimit);
  c.wheel_speed_mps = std::nan("");
  EXPECT_EQ(machine->command(c), CommandStatus::Rejected);
}

TEST_F(HeapCanMachineTest, NoAutonomyWithoutTheOperatorSwitch) {
  ctrl->setAutonomyEnabled(false);
  const MachineCommand c = drive();
  steps(10, &c);
  EXPECT_EQ(machine->state().mode, MachineMode::Manual);
  EXPECT_EQ(machine->command(c), CommandStatus::Rejected);
  EXPECT_EQ(ctrl->appliedCommand().wheel_speed_mps, 0.0);
}

TEST_F(HeapCanMachineTest, LostStateFramesCauseSafeStopAndRecovery) {
  becomeAutonomous();
  const MachineCommand c = drive();
  ctrl->setSendState(false);
  steps(4, &c);
  EXPECT_FALSE(machine->state().faults & machine::kFaultStaleState) << "4 cycles are within the 50 ms timeout";
  EXPECT_FALSE(steps(3, &c));
  auto s = machine->state();
  EXPECT_TRUE(s.faults & machine::kFaultStaleState);
  EXPECT_EQ(s.mode, MachineMode::SafeStop);
  EXPECT_FALSE(s.valid);
  const MachineCommand sent = machine->lastSentCommand();
  EXPECT_EQ(sent.wheel_speed_mps, 0.0);
  EXPECT_TRUE(sent.hold_legs);
  EXPECT_EQ(sent.arm_velocity[0], 0.0);
  EXPECT_EQ(sent.mode_request, MachineMode::SafeStop);
  EXPECT_EQ(machine->command(c), CommandStatus::Rejected);
  ctrl->setSendState(true);
  steps(50, &c);
  EXPECT_EQ(machine->state().mode, MachineMode::SafeStop) << "safe stop holds for recovery_hold_s";
  steps(70, &c);
  EXPECT_FALSE(machine->state().faults & machine::kFaultStaleState);
  steps(5, &c);
  EXPECT_EQ(machine->state().mode, MachineMode::Autonomous);
  EXPECT_EQ(machine->command(c), CommandStatus::Accepted);
  EXPECT_EQ(machine->diagnostics().safe_stops, 1u);
}

TEST_F(HeapCanMachineTest, MissedHeartbeatsCauseSafeStop) {
  becomeAutonomous();
  const MachineCommand c = drive();
  ctrl->setSendHeartbeat(false);
  steps(20, &c);
  EXPECT_EQ(machine->state().mode, MachineMode::Autonomous) << "0.2 s < heartbeat_timeout_s";
  steps(10, &c);
  const auto s = machine->state();
  EXPECT_TRUE(s.faults & machine::kFaultMissedHeartbeat);
  EXPECT_FALSE(s.faults & machine::kFaultStaleState);
  EXPECT_EQ(s.mode, MachineMode::SafeStop);
  EXPECT_EQ(machine->lastSentCommand().wheel_speed_mps, 0.0);
}

TEST_F(HeapCanMachineTest, CorruptedFramesAreDroppedAndReported) {
  becomeAutonomous();
  const MachineCommand c = drive();
  bus->setFaults(0.0, 0.0, 0.05);  // 5 % of the frames get one bit flipped
  steps(100, &c);
  auto d = machine->diagnostics();
  EXPECT_GT(d.checksum_errors, 20u);
  EXPECT_EQ(d.safe_stops, 0u) << "isolated corrupted frames do not stop the machine";
  EXPECT_TRUE(machine->state().faults & machine::kFaultChecksum);
  EXPECT_GT(ctrl->commandFramesRejected(), 0u) << "the controller checks sylva's checksums too";
  bus->setFaults(0.0, 0.0, 1.0);  // everything corrupted: the state goes stale
  steps(7, &c);
  EXPECT_TRUE(machine->state().faults & machine::kFaultStaleState);
  EXPECT_EQ(machine->state().mode, MachineMode::SafeStop);
  bus->setFaults(0.0, 0.0, 0.0);
  steps(int(0.5 / 0.01) + 2, &c);
  EXPECT_FALSE(machine->state().faults & machine::kFaultChecksum) << "the bit clears fault_hold_s after the last error";
}

TEST_F(HeapCanMachineTest, LateFramesAreDropped) {
  becomeAutonomous();
  // The controller sends, then sylva does not run for 40 ms (> max_frame_age_s = 30 ms).
  bus->setTime(t);
  ctrl->step(t, 0.01);
  t += 0.04;
  bus->setTime(t);
  machine->cycle();
  EXPECT_GT(machine->diagnostics().late_frames, 15u);
  // A bus latency above the stale timeout: frames arrive, but too late -> safe stop.
  bus->setFaults(0.2, 0.0, 0.0);
  const MachineCommand c = drive();
  steps(10, &c);
  EXPECT_TRUE(machine->state().faults & machine::kFaultStaleState);
  EXPECT_EQ(machine->state().mode, MachineMode::SafeStop);
}

TEST_F(HeapCanMachineTest, ReplayedOldFrameIsRejectedByItsCounter) {
  becomeAutonomous();
  const MachineCommand c = drive();
  steps(3, &c);
  bus->setTime(t);
  ctrl->step(t, 0.01);
  machine->cycle();
  const std::uint8_t last = lastCounterOf(0x100);
  const auto before = machine->diagnostics();
  // Older counter: out of order -> dropped, value not taken.
  spy->send(forged("LegKinematicsLF", {{"Flexion", 1.0}}, static_cast<std::uint8_t>((last + 14) & 0xF)));
  // Same counter again: repeated -> dropped.
  spy->send(forged("LegKinematicsLF", {{"Flexion", 1.0}}, last));
  machine->cycle();
  auto d = machine->diagnostics();
  EXPECT_EQ(d.out_of_order, before.out_of_order + 2);
  EXPECT_NE(machine->state().legs[0].flexion_rad, 1.0);
  EXPECT_TRUE(machine->state().faults & machine::kFaultCounter);
  // A counter jump of 3 (two frames lost): accepted, counted, reported.
  spy->send(forged("LegKinematicsLF", {{"Flexion", 0.25}}, static_cast<std::uint8_t>((last + 3) & 0xF)));
  machine->cycle();
  d = machine->diagnostics();
  EXPECT_EQ(d.counter_jumps, before.counter_jumps + 1);
  EXPECT_EQ(d.frames_lost, before.frames_lost + 2);
  EXPECT_NEAR(machine->state().legs[0].flexion_rad, 0.25, 1e-4);
  EXPECT_EQ(d.safe_stops, 0u);
}

TEST_F(HeapCanMachineTest, BusOffCausesSafeStopUntilRecovered) {
  becomeAutonomous();
  const MachineCommand c = drive();
  sylva_node->setRecoverable(false);
  sylva_node->injectBusState(CanBusState::BusOff);
  EXPECT_FALSE(steps(1, &c));
  auto s = machine->state();
  EXPECT_TRUE(s.faults & machine::kFaultBusOff);
  EXPECT_EQ(s.mode, MachineMode::SafeStop);
  steps(30, &c);
  EXPECT_GT(machine->diagnostics().send_failures, 0u);
  EXPECT_EQ(ctrl->mode(), MachineMode::SafeStop) << "the controller stops when sylva's commands stop";
  sylva_node->setRecoverable(true);
  steps(15, &c);  // the next recovery attempt (every bus_off_retry_s) succeeds
  EXPECT_EQ(sylva_node->busState(), CanBusState::ErrorActive);
  EXPECT_GE(machine->diagnostics().bus_off_recoveries, 1u);
  steps(110, &c);
  EXPECT_EQ(machine->state().mode, MachineMode::Autonomous) << "faults " << machine->state().faults << " ctrl mode "
      << int(ctrl->mode()) << " sent mode " << int(machine->lastSentCommand().mode_request);
}

TEST_F(HeapCanMachineTest, OperatorStopWinsOverEverything) {
  becomeAutonomous();
  const MachineCommand c = drive();
  steps(5, &c);
  machine->operatorStop(true);
  EXPECT_EQ(machine->command(c), CommandStatus::Rejected);
  step();
  EXPECT_TRUE(machine->state().faults & machine::kFaultOperatorStop);
  EXPECT_EQ(machine->state().mode, MachineMode::SafeStop);
  EXPECT_EQ(machine->lastSentCommand().mode_request, MachineMode::SafeStop);
  steps(3, &c);
  EXPECT_EQ(ctrl->appliedCommand().wheel_speed_mps, 0.0);
  machine->operatorStop(false);
  steps(120, &c);
  EXPECT_EQ(machine->state().mode, MachineMode::Autonomous);
  // The stop button on the machine reports through MachineStatus and stops sylva too.
  ctrl->setOperatorStop(true);
  steps(3, &c);
  EXPECT_TRUE(machine->state().faults & machine::kFaultOperatorStop);
  EXPECT_EQ(machine->state().mode, MachineMode::SafeStop);
}

TEST_F(HeapCanMachineTest, StaleCommandsBecomeZeroMotion) {
  becomeAutonomous();
  const MachineCommand c = drive();
  steps(5, &c);
  EXPECT_GT(machine->lastSentCommand().wheel_speed_mps, 0.4);
  steps(11);  // nobody calls command() for > command_timeout_s
  EXPECT_EQ(machine->lastSentCommand().wheel_speed_mps, 0.0);
  EXPECT_EQ(machine->lastSentCommand().mode_request, MachineMode::Autonomous);
}

TEST_F(HeapCanMachineTest, RecordsTheBusToACandumpLog) {
  const std::string path = ::testing::TempDir() + "sylva_heap_session.log";
  {
    CandumpLogWriter writer(path, "vcan0");
    machine->setRecorder(&writer);
    becomeAutonomous();
    const MachineCommand c = drive();
    steps(20, &c);
    machine->setRecorder(nullptr);
  }
  const auto records = readCandumpLog(path);
  ASSERT_GT(records.size(), 400u);
  std::size_t commands = 0, states = 0;
  for (const auto& r : records) {
    const DbcMessage* m = db.message(r.frame.id);
    ASSERT_NE(m, nullptr);
    EXPECT_TRUE(checkHeapFrame(*m, r.frame)) << m->name;
    if (m->name == "DriveCommand") ++commands;
    if (m->name == "LegKinematicsLF") ++states;
  }
  EXPECT_GE(commands, 20u);
  EXPECT_GE(states, 20u);
}

TEST(HeapCanMachineConfig, ValidatesAndRequiresTheDbcMessages) {
  HeapCanMachineConfig cfg;
  cfg.limits.max_wheel_speed_mps = -1;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  cfg = HeapCanMachineConfig{};
  cfg.stale_timeout_s = 0.001;
  EXPECT_THROW(cfg.validate(), InvalidArgument);
  auto bus = VirtualCanBus::create();
  const DbcDatabase tiny = DbcDatabase::parse("BO_ 1 Other: 8 X\n", "tiny.dbc");
  try {
    HeapCanMachine m(bus->createNode("n"), tiny);
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("LegKinematicsLF"), std::string::npos) << e.what();
  }
}
