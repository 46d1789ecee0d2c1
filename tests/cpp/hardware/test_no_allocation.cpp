// The bus loop must not allocate: a counting global operator new checks HeapCanMachine,
// the controller node, the virtual bus and the candump recorder over many cycles.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "sylva/hardware/candump_log.hpp"
#include "sylva/hardware/heap_can_machine.hpp"
#include "sylva/hardware/heap_controller_node.hpp"
#include "sylva/hardware/heap_protocol.hpp"
#include "sylva/hardware/virtual_can_bus.hpp"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<std::size_t> g_allocations{0};
}  // namespace

// gcc cannot see that these malloc/free pairs match (the replaced operators are the pair).
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

using namespace sylva;
using namespace sylva::hardware;

TEST(HeapCanMachineRealtime, ControlLoopDoesNotAllocate) {
  VirtualCanBusConfig cfg;
  cfg.manual_clock = true;
  cfg.corruption_probability = 0.02;  // the fault paths run too
  auto bus = VirtualCanBus::create(cfg);
  double t = 50.0;
  bus->setTime(t);
  const DbcDatabase db = loadHeapDbc();
  HeapControllerNode ctrl(bus->createNode("ctrl"), db);
  HeapCanMachine machine(bus->createNode("vcan0"), db);
  CandumpLogWriter writer(::testing::TempDir() + "sylva_noalloc.log", "vcan0");
  machine.setRecorder(&writer);
  machine::MachineCommand c;
  c.wheel_speed_mps = 0.5;
  c.steering_rad = {0.1, 0.1, -0.1, -0.1};
  auto run = [&](int n) {
    for (int i = 0; i < n; ++i) {
      bus->setTime(t);
      ctrl.step(t, 0.01);
      machine.command(c);
      machine.cycle();
      t += 0.01;
    }
  };
  run(20);  // warm-up: stdio buffers, first-time paths
  g_allocations = 0;
  g_counting = true;
  run(300);
  machine.operatorStop(true);  // the safe-stop paths
  run(20);
  machine.operatorStop(false);
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0u);
  EXPECT_GT(machine.diagnostics().checksum_errors, 0u);
  EXPECT_GT(writer.framesWritten(), 5000u);
}
