#pragma once
// sylva::machine::Machine over the HEAP CAN bus: decodes the controller's state messages,
// sends the command messages every control cycle, clamps commands to the machine limits,
// checks rolling counters and checksums, and runs the watchdog that puts the machine in a
// safe stop. The reactions to every fault are listed in docs/can_protocol.md ("Faults").
//
// The bus loop (advance(), cycle()) neither throws nor allocates: all message bindings are
// resolved from the DBC when the machine is constructed.
#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/hardware/can_bus.hpp"
#include "sylva/hardware/dbc.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/machine/machine.hpp"

namespace sylva::hardware {

class CandumpLogWriter;

/// Command limits. Defaults are conservative assumptions for a HEAP-class machine; the
/// machine model (sylva::machine) should provide the real values.
struct HeapCanLimits {
  double max_steering_rad = 0.6;            ///< assumption: about +-35 deg steering joints
  double max_wheel_speed_mps = 1.5;         ///< assumption: paper drives at walking pace (< 1 m/s)
  double max_flexion_force_n = 150000.0;    ///< assumption: flexion cylinder force
  double max_cabin_yaw_rate_radps = 0.5;    ///< assumption: cabin slew rate
  double max_boom_rate_radps = 0.3;         ///< assumption
  double max_dipper_rate_radps = 0.3;       ///< assumption
  double max_telescope_rate_mps = 0.3;      ///< assumption
  double max_gripper_rate_radps = 1.0;      ///< assumption: rotator

  /// The limits of a machine description, so that the bus clamps to what that machine can
  /// do: steering, driving speed, flexion force and slewing rate from the kinematics; each
  /// arm joint's rate is the fastest its cylinder allows anywhere in the joint range
  /// (rod speed / |dl/dq|), so a planner that respects the exact, configuration-dependent
  /// limit is never clamped. Every value is capped to what its DBC signal can carry.
  static HeapCanLimits fromKinematics(const machine::HeapKinematicsConfig& kinematics);

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Timing, watchdog and limits of HeapCanMachine.
struct HeapCanMachineConfig {
  double control_period_s = 0.01;   ///< paper: 100 Hz control loop
  double stale_timeout_s = 0.05;    ///< a 100 Hz state message older than this (5 cycles) is stale
  double stale_cycles = 5.0;        ///< ... or older than this many of its own DBC cycle times
  double heartbeat_timeout_s = 0.25;  ///< 5 missed 20 Hz controller heartbeats
  double max_frame_age_s = 0.03;    ///< frames received later than this after their time stamp are dropped
  double command_timeout_s = 0.1;   ///< a command not renewed within this is replaced by zero motion
  double fault_hold_s = 0.5;        ///< checksum/counter/limit fault bits stay set this long after the event
  double recovery_hold_s = 1.0;     ///< safe stop ends after this long without any stopping fault
  double bus_off_retry_s = 0.1;     ///< interval of bus-off recovery attempts
  double heartbeat_period_s = 0.05; ///< sylva heartbeat (20 Hz)
  double final_spin_s = 0.0005;     ///< advance() polls instead of sleeping this long before the deadline (timer wake-up latency)
  HeapCanLimits limits;             ///< commands are clamped to these before they are sent

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Counters of what the machine saw on the bus (for logs and tests).
struct HeapCanDiagnostics {
  std::uint64_t frames_received = 0;   ///< accepted state frames
  std::uint64_t checksum_errors = 0;   ///< dropped: checksum mismatch
  std::uint64_t counter_jumps = 0;     ///< accepted after a gap (frames lost)
  std::uint64_t frames_lost = 0;       ///< estimated from counter gaps
  std::uint64_t out_of_order = 0;      ///< dropped: repeated or older counter
  std::uint64_t late_frames = 0;       ///< dropped: older than max_frame_age_s
  std::uint64_t short_frames = 0;      ///< dropped: shorter than the DBC message
  std::uint64_t unknown_frames = 0;    ///< ignored ids
  std::uint64_t error_frames = 0;      ///< CAN error frames
  std::uint64_t commands_sent = 0;     ///< command frames
  std::uint64_t send_failures = 0;     ///< command frames the bus refused
  std::uint64_t safe_stops = 0;        ///< transitions into safe stop
  std::uint64_t bus_off_recoveries = 0;  ///< successful restarts after bus-off
  std::uint64_t cycles = 0;            ///< control cycles run
  bool safe_stop_active = false;       ///< a safe stop holds the machine now
  std::uint32_t stop_reasons = 0;      ///< MachineFault bits that caused the current safe stop
};

/// machine::Machine over the HEAP CAN bus (config/can/heap.dbc, docs/can_protocol.md):
/// decodes the controller's state messages, checks counters, checksums and heartbeats, and
/// sends the commands every control period; any stopping fault puts it in a safe stop.
class HeapCanMachine final : public machine::Machine {
 public:
  /// `dbc` must define the heap.dbc messages and signals used (InvalidArgument naming the
  /// first missing one otherwise) and must outlive the machine: the bus loop keeps pointers to
  /// its messages and signals so that it never looks them up. The bus is shared with the
  /// caller (e.g. for recording).
  HeapCanMachine(std::shared_ptr<CanBus> bus, const DbcDatabase& dbc, const HeapCanMachineConfig& config = {});
  ~HeapCanMachine() override;

  machine::MachineState state() const override;
  machine::CommandStatus command(const machine::MachineCommand& command) noexcept override;
  /// Waits for the next control period (receiving and decoding state meanwhile), then runs
  /// the watchdog and sends the commands. False while a safe stop is active or the state
  /// is not yet complete.
  bool advance() noexcept override;
  double controlPeriodS() const override { return config_.control_period_s; }
  /// LiDARs are not on the CAN bus (they are Ethernet sensors): none here.
  std::vector<std::string> lidarIds() const override { return {}; }
  bool latestScan(const std::string& sensor_id, double after_s, machine::LidarScan& scan) override;
  void operatorStop(bool engaged) noexcept override;

  /// One non-blocking control cycle at bus time bus->now(): drain received frames, run the
  /// watchdog, send commands. Used by advance() and by deterministic tests.
  bool cycle() noexcept;
  /// Receives and processes frames for up to `timeout_s` (steady clock); advance() uses it.
  void pump(double timeout_s) noexcept;

  /// Counters of what was seen on the bus so far.
  HeapCanDiagnostics diagnostics() const;
  /// The command that was sent in the last cycle (after clamping / safe stop).
  machine::MachineCommand lastSentCommand() const;
  /// Records every frame received and sent to `writer` (nullptr stops). The writer must
  /// outlive the machine or be detached first.
  void setRecorder(CandumpLogWriter* writer) noexcept;
  /// The parameters.
  const HeapCanMachineConfig& config() const noexcept { return config_; }

  struct Impl;

 private:
  HeapCanMachineConfig config_;
  std::unique_ptr<Impl> impl_;
};

/// Clamps a command to the limits; returns true if anything was changed. NaN/inf values
/// make the command invalid (returns false in `finite`).
bool clampCommand(const HeapCanLimits& limits, machine::MachineCommand& command, bool& finite) noexcept;

}  // namespace sylva::hardware
