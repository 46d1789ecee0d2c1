// VirtualCanBus, CanFrame, error-frame decoding and the candump log format.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <thread>

#include "sylva/core/error.hpp"
#include "sylva/hardware/can_error.hpp"
#include "sylva/hardware/candump_log.hpp"
#include "sylva/hardware/virtual_can_bus.hpp"

using namespace sylva;
using namespace sylva::hardware;

namespace {
VirtualCanBusConfig manualClock() {
  VirtualCanBusConfig c;
  c.manual_clock = true;
  return c;
}
std::string tempPath(const std::string& name) {
  return (::testing::TempDir().empty() ? std::string("/tmp/") : ::testing::TempDir()) + name;
}
}  // namespace

TEST(CanFrame, LengthsAndValidity) {
  EXPECT_EQ(lengthToDlc(12), 9);
  EXPECT_EQ(lengthToDlc(64), 15);
  EXPECT_EQ(dlcToLength(13, true), 32);
  EXPECT_EQ(dlcToLength(13, false), 8);
  CanFrame f = makeCanFrame(0x7FF, {1, 2});
  EXPECT_TRUE(f.valid());
  f.id = 0x800;
  EXPECT_FALSE(f.valid());
  f.extended = true;
  EXPECT_TRUE(f.valid());
  f.length = 9;
  EXPECT_FALSE(f.valid());
  f.fd = true;
  EXPECT_FALSE(f.valid());  // 9 is no FD length
  f.length = 12;
  EXPECT_TRUE(f.valid());
}

TEST(VirtualCanBus, DeliversToOtherNodesWithFilters) {
  auto bus = VirtualCanBus::create(manualClock());
  auto a = bus->createNode("a"), b = bus->createNode("b"), c = bus->createNode("c");
  c->setFilters({CanFilter::exact(0x200)});
  ASSERT_EQ(a->send(makeCanFrame(0x100, {1, 2, 3})), CanIoStatus::Ok);
  ASSERT_EQ(a->send(makeCanFrame(0x200, {4})), CanIoStatus::Ok);
  CanFrame f;
  ASSERT_EQ(b->receive(f, 0), CanIoStatus::Ok);
  EXPECT_EQ(f.id, 0x100u);
  EXPECT_EQ(f.length, 3);
  ASSERT_EQ(b->receive(f, 0), CanIoStatus::Ok);
  EXPECT_EQ(f.id, 0x200u);
  ASSERT_EQ(c->receive(f, 0), CanIoStatus::Ok);
  EXPECT_EQ(f.id, 0x200u);  // 0x100 filtered out
  EXPECT_EQ(c->receive(f, 0), CanIoStatus::Timeout);
  EXPECT_EQ(a->receive(f, 0), CanIoStatus::Timeout);  // no own frames by default
  EXPECT_EQ(a->send(makeCanFrame(0x900, {})), CanIoStatus::InvalidFrame);
}

TEST(VirtualCanBus, LatencyHoldsFramesUntilDue) {
  auto cfg = manualClock();
  cfg.latency_s = 0.005;
  auto bus = VirtualCanBus::create(cfg);
  auto a = bus->createNode("a"), b = bus->createNode("b");
  bus->setTime(10.0);
  a->send(makeCanFrame(0x10, {0xAA}));
  CanFrame f;
  EXPECT_EQ(b->receive(f, 0), CanIoStatus::Timeout);
  bus->setTime(10.004);
  EXPECT_EQ(b->receive(f, 0), CanIoStatus::Timeout);
  bus->setTime(10.005);
  ASSERT_EQ(b->receive(f, 0), CanIoStatus::Ok);
  EXPECT_DOUBLE_EQ(f.timestamp_s, 10.005);
}

TEST(VirtualCanBus, WallClockReceiveWaitsForAFrame) {
  auto bus = VirtualCanBus::create();
  auto a = bus->createNode("a"), b = bus->createNode("b");
  std::thread sender([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    a->send(makeCanFrame(0x42, {7}));
  });
  CanFrame f;
  EXPECT_EQ(b->receive(f, 2.0), CanIoStatus::Ok);
  sender.join();
  EXPECT_EQ(f.id, 0x42u);
  EXPECT_GT(f.timestamp_s, 1.6e9);  // wall clock, like SocketCAN time stamps
  EXPECT_EQ(b->receive(f, 0.01), CanIoStatus::Timeout);
}

TEST(VirtualCanBus, SeededLossAndCorruptionAreReproducible) {
  auto run = [](std::int64_t seed) {
    VirtualCanBusConfig cfg = manualClock();
    cfg.loss_probability = 0.2;
    cfg.corruption_probability = 0.3;
    cfg.seed = seed;
    auto bus = VirtualCanBus::create(cfg);
    auto a = bus->createNode("a"), b = bus->createNode("b");
    for (int i = 0; i < 500; ++i) a->send(makeCanFrame(0x100, {0, 0, 0, 0}));
    int received = 0, corrupted = 0;
    CanFrame f;
    while (b->receive(f, 0) == CanIoStatus::Ok) {
      ++received;
      int bits = 0;
      for (int k = 0; k < 4; ++k) bits += __builtin_popcount(f.data[static_cast<std::size_t>(k)]);
      EXPECT_LE(bits, 1);
      corrupted += bits;
    }
    EXPECT_EQ(static_cast<std::uint64_t>(500 - received), b->statistics().frames_dropped);
    return std::make_pair(received, corrupted);
  };
  const auto r1 = run(7), r2 = run(7), r3 = run(8);
  EXPECT_EQ(r1, r2);
  EXPECT_NE(r1, r3);
  EXPECT_NEAR(r1.first, 400, 40);
  EXPECT_NEAR(r1.second, 0.3 * r1.first, 40);
}

TEST(VirtualCanBus, BusOffBlocksSendingUntilRecovered) {
  auto bus = VirtualCanBus::create(manualClock());
  auto a = bus->createNode("a"), b = bus->createNode("b");
  a->receiveErrorFrames(true);
  a->injectBusState(CanBusState::BusOff);
  EXPECT_EQ(a->busState(), CanBusState::BusOff);
  EXPECT_EQ(a->send(makeCanFrame(0x1, {})), CanIoStatus::BusOff);
  CanFrame f;
  ASSERT_EQ(a->receive(f, 0), CanIoStatus::Ok);
  CanErrorInfo info;
  ASSERT_TRUE(decodeCanError(f, info));
  EXPECT_EQ(info.impliedState(CanBusState::ErrorActive), CanBusState::BusOff);
  a->setRecoverable(false);
  EXPECT_FALSE(a->recover());
  a->setRecoverable(true);
  EXPECT_TRUE(a->recover());
  EXPECT_EQ(a->send(makeCanFrame(0x1, {})), CanIoStatus::Ok);
  EXPECT_EQ(b->receive(f, 0), CanIoStatus::Ok);
}

TEST(VirtualCanBus, FullQueueDropsAndCounts) {
  VirtualCanBusConfig cfg = manualClock();
  cfg.queue_capacity = 4;
  auto bus = VirtualCanBus::create(cfg);
  auto a = bus->createNode("a"), b = bus->createNode("b");
  for (int i = 0; i < 10; ++i) a->send(makeCanFrame(0x1, {static_cast<std::uint8_t>(i)}));
  EXPECT_EQ(b->pending(), 4u);
  EXPECT_EQ(b->statistics().frames_dropped, 6u);
  CanFrame f;
  b->receive(f, 0);
  EXPECT_EQ(f.data[0], 0);  // FIFO: the oldest frames are kept, later ones dropped
}

TEST(VirtualCanBusConfig, RejectsBadValues) {
  VirtualCanBusConfig c;
  c.loss_probability = 1.5;
  EXPECT_THROW(c.validate(), InvalidArgument);
  c = VirtualCanBusConfig{};
  c.queue_capacity = 0;
  EXPECT_THROW(VirtualCanBus::create(c), InvalidArgument);
}

TEST(CanError, DecodesControllerStates) {
  CanErrorInfo info;
  ASSERT_TRUE(decodeCanError(makeCanErrorFrame(kCanErrController, kCanErrCtrlRxPassive), info));
  EXPECT_EQ(info.impliedState(CanBusState::ErrorActive), CanBusState::ErrorPassive);
  EXPECT_NE(info.describe().find("rx-passive"), std::string::npos);
  ASSERT_TRUE(decodeCanError(makeCanErrorFrame(kCanErrController, kCanErrCtrlTxWarning), info));
  EXPECT_EQ(info.impliedState(CanBusState::ErrorActive), CanBusState::ErrorWarning);
  ASSERT_TRUE(decodeCanError(makeCanErrorFrame(kCanErrRestarted), info));
  EXPECT_EQ(info.impliedState(CanBusState::BusOff), CanBusState::ErrorActive);
  ASSERT_TRUE(decodeCanError(makeCanErrorFrame(kCanErrCounters, 0, 130, 5), info));
  EXPECT_TRUE(info.has_counters);
  EXPECT_EQ(info.impliedState(CanBusState::ErrorActive), CanBusState::ErrorPassive);
  ASSERT_TRUE(decodeCanError(makeCanErrorFrame(kCanErrProtocol | kCanErrBusError), info));
  EXPECT_EQ(info.impliedState(CanBusState::ErrorWarning), CanBusState::ErrorWarning);  // no state change
  EXPECT_FALSE(decodeCanError(makeCanFrame(0x1, {}), info));
}

TEST(CandumpLog, FormatsLikeCandump) {
  CanFrame f = makeCanFrame(0x123, {0xDE, 0xAD, 0xBE, 0xEF});
  f.timestamp_s = 1700000000.123456;
  EXPECT_EQ(formatCandumpLine(f, "vcan0"), "(1700000000.123456) vcan0 123#DEADBEEF");
  f.extended = true;
  f.id = 0x1ABCDEF0;
  f.length = 0;
  f.timestamp_s = 5.0000004;
  EXPECT_EQ(formatCandumpLine(f, "can1"), "(0000000005.000000) can1 1ABCDEF0#");
  CanFrame fd;
  fd.id = 0x7A;
  fd.fd = true;
  fd.bitrate_switch = true;
  fd.length = 12;
  for (std::uint8_t i = 0; i < 12; ++i) fd.data[i] = i;
  fd.timestamp_s = 1.9999999;
  EXPECT_EQ(formatCandumpLine(fd, "vcan0"), "(0000000002.000000) vcan0 07A##1000102030405060708090A0B");
  CanFrame r;
  r.id = 0x10;
  r.remote = true;
  r.length = 4;
  EXPECT_EQ(formatCandumpLine(r, "x"), "(0000000000.000000) x 010#R4");
  CanFrame e = makeCanErrorFrame(kCanErrBusOff);
  EXPECT_EQ(formatCandumpLine(e, "vcan0"), "(0000000000.000000) vcan0 20000040#0000000000000000");
  CanFrame bad = makeCanFrame(0x800, {});
  EXPECT_THROW(formatCandumpLine(bad, "vcan0"), InvalidArgument);
}

TEST(CandumpLog, ParsesEveryFrameKindAndRoundTrips) {
  const char* lines[] = {"(1700000000.123456) vcan0 123#DEADBEEF", "(1700000000.200000) can0 1ABCDEF0#01.02",
                         "(0000000001.000001) vcan1 07A##3AABBCCDDEEFF001122334455", "(0000000002.000000) vcan0 010#R",
                         "(0000000003.000000) vcan0 20000004#0010000000000000", "(0000000004.000000) vcan0 100# R"};
  for (const char* l : lines) {
    CandumpRecord r;
    std::string err;
    ASSERT_TRUE(parseCandumpLine(l, r, &err)) << l << ": " << err;
  }
  CandumpRecord r;
  ASSERT_TRUE(parseCandumpLine(lines[2], r));
  EXPECT_TRUE(r.frame.fd);
  EXPECT_TRUE(r.frame.bitrate_switch);
  EXPECT_TRUE(r.frame.error_state);
  EXPECT_EQ(r.frame.length, 12);
  EXPECT_EQ(r.interface, "vcan1");
  ASSERT_TRUE(parseCandumpLine(lines[4], r));
  EXPECT_TRUE(r.frame.error);
  EXPECT_EQ(r.frame.id, kCanErrController);
  ASSERT_TRUE(parseCandumpLine(lines[1], r));
  EXPECT_TRUE(r.frame.extended);
  EXPECT_EQ(r.frame.length, 2);
  EXPECT_EQ(formatCandumpLine(r.frame, r.interface), "(1700000000.200000) can0 1ABCDEF0#0102");
  for (const char* bad : {"1700000000.1 vcan0 123#00", "(17.5) vcan0 1234#00", "(17.5) vcan0 123#0",
                          "(17.5) vcan0 123#GG", "(17.5) vcan0 123#000000000000000000", "(17.5) vcan0 123##1000000000",
                          "(17.5) vcan0 800#00", "(17.5)vcan0 123#00", "(x.5) vcan0 123#00"}) {
    EXPECT_FALSE(parseCandumpLine(bad, r)) << bad;
  }
}

TEST(CandumpLog, WriterAndReaderRoundTripAFile) {
  const std::string path = tempPath("sylva_roundtrip.log");
  std::vector<CandumpRecord> recs;
  for (int i = 0; i < 50; ++i) {
    CandumpRecord r;
    r.frame = makeCanFrame(static_cast<std::uint32_t>(0x100 + i), {static_cast<std::uint8_t>(i), 0xFF});
    r.frame.timestamp_s = 1700000000.0 + i * 0.01;
    r.interface = i % 2 ? "vcan0" : "vcan1";
    recs.push_back(r);
  }
  writeCandumpLog(path, recs);
  const auto back = readCandumpLog(path);
  ASSERT_EQ(back.size(), recs.size());
  for (std::size_t i = 0; i < recs.size(); ++i) {
    EXPECT_TRUE(back[i].frame.sameContent(recs[i].frame)) << i;
    EXPECT_NEAR(back[i].frame.timestamp_s, recs[i].frame.timestamp_s, 1e-6);
    EXPECT_EQ(back[i].interface, recs[i].interface);
  }
  // Replay onto a virtual bus: every frame of vcan0 arrives in order.
  auto bus = VirtualCanBus::create(manualClock());
  auto tx = bus->createNode("tx"), rx = bus->createNode("rx");
  const ReplayResult res = replayCandumpLog(back, *tx, false, 1.0, "vcan0");
  EXPECT_EQ(res.frames_sent, 25u);
  CanFrame f;
  for (std::size_t i = 1; i < recs.size(); i += 2) {
    ASSERT_EQ(rx->receive(f, 0), CanIoStatus::Ok);
    EXPECT_TRUE(f.sameContent(recs[i].frame));
  }
  std::remove(path.c_str());
}

TEST(CandumpLog, MalformedLineNamesFileOffsetAndLine) {
  const std::string path = tempPath("sylva_bad.log");
  {
    std::ofstream o(path);
    o << "(1.000000) vcan0 123#00\n(2.000000) vcan0 12#00\n";
  }
  try {
    readCandumpLog(path);
    FAIL() << "expected IoError";
  } catch (const IoError& e) {
    EXPECT_EQ(e.byteOffset(), 24);
    EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(readCandumpLog(tempPath("does_not_exist.log")), IoError);
  std::remove(path.c_str());
}
