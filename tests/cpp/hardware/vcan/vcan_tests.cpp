// SocketCanBus and HeapCanMachine on a real Linux CAN stack (vcan0, vcan1). This machine's
// kernel has no AF_CAN, so CTest runs these tests (executable test_hardware_vcan) inside a
// Debian kernel under qemu
// (tests/can/run_in_vcan_vm.sh, CTest test hardware.vcan_qemu) with SYLVA_REQUIRE_VCAN=1,
// where a missing vcan0 is a failure. Run directly on a host without AF_CAN they skip.
#include <gtest/gtest.h>

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "sylva/core/error.hpp"
#include "sylva/hardware/can_error.hpp"
#include "sylva/hardware/candump_log.hpp"
#include "sylva/hardware/heap_can_machine.hpp"
#include "sylva/hardware/heap_controller_node.hpp"
#include "sylva/hardware/heap_protocol.hpp"
#include "sylva/hardware/socket_can_bus.hpp"

using namespace sylva;
using namespace sylva::hardware;
using machine::MachineMode;

namespace {

bool vcanPresent(const char* ifname) { return SocketCanBus::available() && if_nametoindex(ifname) != 0; }

#define REQUIRE_VCAN()                                                                                     \
  do {                                                                                                     \
    if (!vcanPresent("vcan0")) {                                                                           \
      if (std::getenv("SYLVA_REQUIRE_VCAN")) FAIL() << "vcan0 missing although SYLVA_REQUIRE_VCAN is set"; \
      GTEST_SKIP() << "no AF_CAN / vcan0 on this kernel: these tests run under qemu (ctest -R hardware.vcan_qemu)"; \
    }                                                                                                      \
  } while (0)

std::shared_ptr<SocketCanBus> open(const char* ifname = "vcan0", bool own = false) {
  SocketCanBusConfig c;
  c.interface = ifname;
  c.receive_own_messages = own;
  return std::make_shared<SocketCanBus>(c);
}

/// Writes a raw error frame on the interface (vcan delivers it to sockets with an error mask).
void injectErrorFrame(const char* ifname, std::uint32_t classes, std::uint8_t ctrl = 0) {
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  ASSERT_GE(fd, 0);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(if_nametoindex(ifname));
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  can_frame f{};
  f.can_id = CAN_ERR_FLAG | classes;
  f.len = 8;
  f.data[1] = ctrl;
  ASSERT_EQ(::write(fd, &f, sizeof(f)), static_cast<ssize_t>(sizeof(f))) << std::strerror(errno);
  ::close(fd);
}

}  // namespace

TEST(SocketCan, MissingInterfaceIsAnIoError) {
  if (!SocketCanBus::available()) {
    SocketCanBusConfig c;
    c.interface = "vcan0";
    EXPECT_THROW(SocketCanBus bus(c), IoError);  // no AF_CAN: a clear error, not a crash
    return;
  }
  SocketCanBusConfig c;
  c.interface = "nosuchcan7";
  EXPECT_THROW(SocketCanBus bus(c), IoError);
}

TEST(SocketCan, ClassicExtendedRemoteAndFdFramesRoundTrip) {
  REQUIRE_VCAN();
  auto a = open(), b = open();
  std::vector<CanFrame> sent;
  sent.push_back(makeCanFrame(0x123, {0xDE, 0xAD, 0xBE, 0xEF}));
  sent.push_back(makeCanFrame(0x1ABCDEF0, {1, 2, 3, 4, 5, 6, 7, 8}, true));
  CanFrame rtr;
  rtr.id = 0x10;
  rtr.remote = true;
  rtr.length = 2;
  sent.push_back(rtr);
  CanFrame fd;
  fd.id = 0x7A;
  fd.fd = true;
  fd.bitrate_switch = true;
  fd.length = 64;
  for (std::uint8_t i = 0; i < 64; ++i) fd.data[i] = static_cast<std::uint8_t>(i * 3);
  sent.push_back(fd);
  const double before = b->now();
  for (const auto& f : sent) ASSERT_EQ(a->send(f), CanIoStatus::Ok);
  for (const auto& f : sent) {
    CanFrame r;
    ASSERT_EQ(b->receive(r, 1.0), CanIoStatus::Ok);
    EXPECT_TRUE(r.sameContent(f)) << formatCandumpLine(r, "vcan0") << " vs " << formatCandumpLine(f, "vcan0");
    EXPECT_GE(r.timestamp_s, before - 1e-3);  // kernel time stamp (SO_TIMESTAMPNS)
    EXPECT_LE(r.timestamp_s, b->now() + 1e-3);
  }
  CanFrame r;
  EXPECT_EQ(a->receive(r, 0.0), CanIoStatus::Timeout) << "own frames only with receive_own_messages";
  EXPECT_EQ(b->statistics().frames_received, sent.size());
}

TEST(SocketCan, KernelFiltersAndTimeouts) {
  REQUIRE_VCAN();
  auto a = open(), b = open(), c = open();
  b->setFilters({CanFilter::exact(0x123)});
  CanFilter inv = CanFilter::exact(0x123);
  inv.invert = true;
  c->setFilters({inv});
  a->send(makeCanFrame(0x100, {1}));
  a->send(makeCanFrame(0x123, {2}));
  CanFrame r;
  ASSERT_EQ(b->receive(r, 1.0), CanIoStatus::Ok);
  EXPECT_EQ(r.id, 0x123u);
  ASSERT_EQ(c->receive(r, 1.0), CanIoStatus::Ok);
  EXPECT_EQ(r.id, 0x100u);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(b->receive(r, 0.05), CanIoStatus::Timeout);
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(waited, 0.045);
  EXPECT_EQ(c->receive(r, 0.0), CanIoStatus::Timeout);
  b->setFilters({});
  a->send(makeCanFrame(0x200, {3}));
  ASSERT_EQ(b->receive(r, 1.0), CanIoStatus::Ok);
  EXPECT_EQ(r.id, 0x200u);
}

TEST(SocketCan, ErrorFramesDriveTheBusState) {
  REQUIRE_VCAN();
  auto b = open();
  b->receiveErrorFrames(true);
  injectErrorFrame("vcan0", kCanErrController, kCanErrCtrlRxPassive);
  CanFrame r;
  ASSERT_EQ(b->receive(r, 1.0), CanIoStatus::Ok);
  ASSERT_TRUE(r.error);
  EXPECT_EQ(b->busState(), CanBusState::ErrorPassive);
  injectErrorFrame("vcan0", kCanErrBusOff);
  ASSERT_EQ(b->receive(r, 1.0), CanIoStatus::Ok);
  EXPECT_EQ(b->busState(), CanBusState::BusOff);
  EXPECT_EQ(b->send(makeCanFrame(0x1, {})), CanIoStatus::BusOff);
  EXPECT_FALSE(b->recover()) << "vcan is no CAN controller: the rtnetlink restart is refused";
  injectErrorFrame("vcan0", kCanErrRestarted);  // what a driver with restart-ms sends
  ASSERT_EQ(b->receive(r, 1.0), CanIoStatus::Ok);
  EXPECT_EQ(b->busState(), CanBusState::ErrorActive);
  EXPECT_EQ(b->statistics().error_frames, 3u);
  // Without receiveErrorFrames they update the state but are not returned.
  auto c = open();
  injectErrorFrame("vcan0", kCanErrBusOff);
  EXPECT_EQ(c->receive(r, 0.2), CanIoStatus::Timeout);
  EXPECT_EQ(c->busState(), CanBusState::BusOff);
}

/// The guest is emulated (TCG, one vCPU shared by the controller thread and the loop):
/// generous timeouts keep these tests about the CAN stack, not about the emulator's speed.
HeapCanMachineConfig relaxed() {
  HeapCanMachineConfig c;
  c.stale_timeout_s = 0.3;
  c.heartbeat_timeout_s = 0.6;
  c.max_frame_age_s = 0.3;
  c.command_timeout_s = 0.3;
  c.recovery_hold_s = 0.2;
  return c;
}
HeapControllerNodeConfig relaxedController() {
  HeapControllerNodeConfig c;
  c.command_timeout_s = 0.5;
  c.heartbeat_timeout_s = 0.8;
  return c;
}
template <class Pred>
bool runUntil(HeapCanMachine& m, const machine::MachineCommand& c, int max_cycles, Pred pred) {
  for (int i = 0; i < max_cycles; ++i) {
    m.command(c);
    m.advance();
    if (pred()) return true;
  }
  return false;
}

TEST(HeapCanMachineVcan, ControlsTheSimulatedControllerOverVcan) {
  REQUIRE_VCAN();
  const DbcDatabase db = loadHeapDbc();
  HeapControllerNode ctrl(open(), db, nullptr, relaxedController());
  ctrl.start(0.01);
  HeapCanMachine m(open(), db, relaxed());
  const std::string log = ::testing::TempDir() + "sylva_vcan_session.log";
  CandumpLogWriter writer(log, "vcan0");
  m.setRecorder(&writer);
  machine::MachineCommand c;
  c.wheel_speed_mps = 0.6;
  c.steering_rad = {0.1, 0.1, -0.1, -0.1};
  ASSERT_TRUE(runUntil(m, c, 300, [&] { return m.state().mode == MachineMode::Autonomous; }));
  runUntil(m, c, 100, [] { return false; });
  const auto s = m.state();
  EXPECT_TRUE(s.valid);
  EXPECT_NEAR(ctrl.appliedCommand().wheel_speed_mps, 0.6, 1e-3);
  EXPECT_NEAR(ctrl.appliedCommand().steering_rad[2], -0.1, 1e-3);
  EXPECT_GT(s.forward_speed_mps, 0.3);
  EXPECT_NEAR(s.forward_speed_mps, ctrl.plantState().forward_speed_mps, 0.1);
  EXPECT_EQ(m.diagnostics().checksum_errors, 0u);
  // The controller goes silent: stale state -> safe stop with zero motion.
  ctrl.setSendState(false);
  EXPECT_TRUE(runUntil(m, c, 200, [&] { return m.state().mode == MachineMode::SafeStop; }));
  EXPECT_TRUE(m.state().faults & machine::kFaultStaleState);
  EXPECT_EQ(m.lastSentCommand().wheel_speed_mps, 0.0);
  ctrl.stop();
  m.setRecorder(nullptr);
  writer.close();
  EXPECT_GT(readCandumpLog(log).size(), 1000u);
  // Keep a copy for the interoperability checks of the guest script (can-utils, python-can).
  if (const char* keep = std::getenv("SYLVA_KEEP_LOG")) writeCandumpLog(keep, readCandumpLog(log));
}

TEST(HeapCanMachineVcan, BusOffErrorFrameCausesSafeStop) {
  REQUIRE_VCAN();
  const DbcDatabase db = loadHeapDbc();
  HeapControllerNode ctrl(open(), db, nullptr, relaxedController());
  ctrl.start(0.01);
  HeapCanMachine m(open(), db, relaxed());
  machine::MachineCommand c;
  ASSERT_TRUE(runUntil(m, c, 300, [&] { return m.state().mode == MachineMode::Autonomous; }));
  injectErrorFrame("vcan0", kCanErrBusOff);
  EXPECT_TRUE(runUntil(m, c, 20, [&] { return (m.state().faults & machine::kFaultBusOff) != 0; }));
  EXPECT_EQ(m.state().mode, MachineMode::SafeStop);
  injectErrorFrame("vcan0", kCanErrRestarted);  // the driver restarted the controller
  EXPECT_TRUE(runUntil(m, c, 300, [&] { return m.state().mode == MachineMode::Autonomous; }));
  EXPECT_FALSE(m.state().faults & machine::kFaultBusOff);
  ctrl.stop();
}
