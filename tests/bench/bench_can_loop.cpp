// The 100 Hz control loop of HeapCanMachine over the virtual CAN bus (wall clock), with the
// simulated HEAP controller on its own thread: period jitter of the command transmissions
// (target: p99 <= 1 ms), the cost of one cycle, and DBC codec throughput. Prints JSON.
//   bench_can_loop [--cycles N]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "sylva/hardware/heap_can_machine.hpp"
#include "sylva/hardware/heap_controller_node.hpp"
#include "sylva/hardware/heap_protocol.hpp"
#include "sylva/hardware/realtime.hpp"
#include "sylva/hardware/virtual_can_bus.hpp"

using namespace sylva::hardware;
using clock_type = std::chrono::steady_clock;

namespace {
double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double idx = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(idx));
  const auto hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (idx - static_cast<double>(lo)) * (v[hi] - v[lo]);
}
}  // namespace

int main(int argc, char** argv) {
  int cycles = 1000;
  bool realtime = true;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--cycles") == 0 && i + 1 < argc) cycles = std::max(10, std::atoi(argv[i + 1]));
    if (std::strcmp(argv[i], "--no-realtime") == 0) realtime = false;
  }
  // The loop as it should run on the machine: SCHED_FIFO and locked memory if permitted.
  const bool rt = realtime && setThreadRealtimePriority(80);
  const bool locked = realtime && lockProcessMemory();
  const DbcDatabase db = loadHeapDbc();
  auto bus = VirtualCanBus::create();
  HeapControllerNode ctrl(bus->createNode("ctrl"), db);
  ctrl.start(0.01, rt ? 70 : 0);
  HeapCanMachine machine(bus->createNode("vcan0"), db);
  sylva::machine::MachineCommand c;
  c.wheel_speed_mps = 0.5;
  c.steering_rad = {0.1, 0.1, -0.1, -0.1};
  std::vector<double> periods, cycle_cost;
  periods.reserve(static_cast<std::size_t>(cycles));
  cycle_cost.reserve(static_cast<std::size_t>(cycles));
  auto last = clock_type::now();
  int autonomous = 0;
  std::uint32_t stop_reasons_seen = 0;  // MachineFault bits of every safe stop (why it stopped)
  int first_stop_cycle = -1;
  for (int i = 0; i < cycles + 20; ++i) {
    machine.command(c);
    machine.advance();
    const auto now = clock_type::now();
    // advance() returns right after cycle(): the send instant of this period's commands.
    if (i >= 20) {
      periods.push_back(std::chrono::duration<double>(now - last).count());
      const auto t0 = clock_type::now();
      machine.cycle();  // cost of one extra cycle (drain + watchdog + encode/send)
      cycle_cost.push_back(std::chrono::duration<double>(clock_type::now() - t0).count());
      if (machine.state().mode == sylva::machine::MachineMode::Autonomous) ++autonomous;
      const auto dd = machine.diagnostics();
      if (dd.safe_stop_active) {
        stop_reasons_seen |= dd.stop_reasons;
        if (first_stop_cycle < 0) first_stop_cycle = i - 20;
      }
    }
    last = now;
  }
  ctrl.stop();
  std::vector<double> jitter;
  for (double p : periods) jitter.push_back(std::abs(p - 0.01));

  // Codec throughput: decode + encode every state frame of one controller cycle.
  const DbcMessage& kin = db.requireMessage("LegKinematicsLF");
  CanFrame f = db.encode("LegKinematicsLF", {{"Flexion", 0.3}, {"Steering", -0.2}, {"WheelSpeed", 1.5}});
  sealHeapFrame(kin, f, 1);
  const int n = 200000;
  double sink = 0;
  const auto t0 = clock_type::now();
  for (int i = 0; i < n; ++i) {
    for (const auto& s : kin.signals) sink += s.decode(f);
    sink += checkHeapFrame(kin, f) ? 1 : 0;
  }
  const double decode_s = std::chrono::duration<double>(clock_type::now() - t0).count();
  const auto d = machine.diagnostics();
  double mean = 0;
  for (double p : periods) mean += p;
  mean /= static_cast<double>(periods.size());
  std::printf(
      "{\"benchmark\": \"can_loop\", \"sched_fifo\": %s, \"memory_locked\": %s, \"cycles\": %zu, \"period_target_ms\": 10.0, \"period_mean_ms\": %.4f,\n"
      " \"jitter_p50_ms\": %.4f, \"jitter_p99_ms\": %.4f, \"jitter_max_ms\": %.4f,\n"
      " \"cycle_cost_p50_us\": %.2f, \"cycle_cost_p99_us\": %.2f, \"autonomous_cycles\": %d,\n"
      " \"frames_received\": %llu, \"commands_sent\": %llu, \"checksum_errors\": %llu, \"safe_stops\": %llu,\n"
      " \"stop_reasons_seen\": %u, \"first_stop_cycle\": %d, \"late_frames\": %llu, \"frames_lost\": %llu,\n"
      " \"decode_frames_per_s\": %.0f, \"checksum\": %.1f}\n",
      rt ? "true" : "false", locked ? "true" : "false", periods.size(), 1e3 * mean, 1e3 * percentile(jitter, 0.5), 1e3 * percentile(jitter, 0.99),
      1e3 * percentile(jitter, 1.0), 1e6 * percentile(cycle_cost, 0.5), 1e6 * percentile(cycle_cost, 0.99), autonomous,
      static_cast<unsigned long long>(d.frames_received), static_cast<unsigned long long>(d.commands_sent),
      static_cast<unsigned long long>(d.checksum_errors), static_cast<unsigned long long>(d.safe_stops),
      static_cast<unsigned>(stop_reasons_seen), first_stop_cycle, static_cast<unsigned long long>(d.late_frames),
      static_cast<unsigned long long>(d.frames_lost),
      static_cast<double>(n) / decode_s, sink);
  return 0;
}
