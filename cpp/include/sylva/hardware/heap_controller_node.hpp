#pragma once
// A simulated HEAP machine controller on a CanBus: it receives sylva's command messages,
// checks their counters and checksums, grants modes like the real controller (Autonomous
// only with the operator's autonomy switch on and no operator stop), stops the machine when
// sylva's commands or heartbeat stop, integrates a plant model and sends the state messages
// at their DBC cycle times. The plant is an interface so the MuJoCo simulator
// (sylva::sim) can replace the simple kinematic model here.
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/hardware/can_bus.hpp"
#include "sylva/hardware/dbc.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/machine/machine.hpp"

namespace sylva::hardware {

/// The machine physics behind the controller node.
class HeapPlant {
 public:
  virtual ~HeapPlant() = default;
  /// Applies `command` (already mode-gated by the controller) for `dt_s` and updates `state`
  /// (joints, velocities, forces, IMU, base speed). Must not allocate or throw.
  virtual void step(const machine::MachineCommand& command, double dt_s, machine::MachineState& state) noexcept = 0;
};

/// Parameters of the kinematic plant (assumed values for a HEAP-class machine).
struct KinematicHeapPlantConfig {
  double steering_time_constant_s = 0.2;  ///< first-order lag of the steering joints (assumption)
  double drive_time_constant_s = 0.3;     ///< first-order lag of the drive (assumption)
  double wheel_radius_m = 0.6;            ///< assumption: HEAP wheel radius about 0.6 m
  double wheelbase_m = 3.5;               ///< assumption: front-rear axle distance
  double machine_mass_kg = 12000.0;       ///< HEAP is about 12 t
  /// Time (s) the jaws take from fully open to closed (and back): the machine file's
  /// (machine::HeapKinematicsConfig::gripper_close_time_s, 2 s), so a mission judging its grab
  /// by the jaw sensor sees on this bench the timing it sees on the simulator.
  double gripper_close_time_s = machine::HeapKinematicsConfig{}.gripper_close_time_s;
  /// The plant of a machine file's kinematics (a loaded one, not only the compiled defaults):
  /// its jaw time, wheel radius, wheelbase (front to rear wheel centres at neutral flexion)
  /// and operating mass; the steering and drive lags stay the assumed ones (the file has
  /// none). InvalidArgument for invalid kinematics.
  static KinematicHeapPlantConfig fromKinematics(const machine::HeapKinematicsConfig& kinematics);
  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Kinematic model: first-order steering and drive, bicycle-model yaw rate from the mean
/// front/rear steering, integrated arm joints, static wheel loads.
class KinematicHeapPlant final : public HeapPlant {
 public:
  /// A plant at rest; InvalidArgument for a bad config.
  explicit KinematicHeapPlant(const KinematicHeapPlantConfig& config = {});
  void step(const machine::MachineCommand& command, double dt_s, machine::MachineState& state) noexcept override;

 private:
  KinematicHeapPlantConfig config_;
};

/// Behaviour of the simulated HEAP controller on the bus.
struct HeapControllerNodeConfig {
  bool autonomy_enabled = true;        ///< the operator's autonomy switch
  double command_timeout_s = 0.1;      ///< no valid sylva commands for this long -> hold the machine
  double heartbeat_timeout_s = 0.25;   ///< no sylva heartbeat for this long -> hold the machine
  double heartbeat_period_s = 0.05;    ///< controller heartbeat (20 Hz)
  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// The machine's side of the HEAP CAN protocol, for tests and the CAN bridge: receives
/// sylva's commands (checking counters, checksums and its heartbeat), gates them by mode,
/// steps a HeapPlant and sends the state messages at their DBC cycle times.
class HeapControllerNode {
 public:
  /// `dbc` must outlive the node (the loop keeps pointers to its messages and signals).
  HeapControllerNode(std::shared_ptr<CanBus> bus, const DbcDatabase& dbc, std::unique_ptr<HeapPlant> plant = nullptr,
                     const HeapControllerNodeConfig& config = {});
  ~HeapControllerNode();

  /// Processes received commands, steps the plant by `dt_s` and sends the state messages
  /// that are due at bus time `now_s`. Never throws.
  void step(double now_s, double dt_s) noexcept;
  /// Runs step() every `period_s` on a thread (wall clock) until stop(); with
  /// `realtime_priority` > 0 the thread asks for SCHED_FIFO (see realtime.hpp).
  void start(double period_s = 0.01, int realtime_priority = 0);
  /// Stops and joins the thread of start() (no-op without one).
  void stop();

  /// Fault injection for tests: suppress the state messages and/or the heartbeat.
  void setSendState(bool enabled) noexcept;
  /// Fault injection for tests: suppress the controller heartbeat.
  void setSendHeartbeat(bool enabled) noexcept;
  /// The machine's operator stop button: engaged, the machine is held in SafeStop.
  void setOperatorStop(bool engaged) noexcept;
  /// The operator's autonomy switch: off, sylva's commands are not applied (Manual).
  void setAutonomyEnabled(bool enabled) noexcept;

  /// The plant's current state.
  machine::MachineState plantState() const;
  /// The command the plant got in the last step (after mode gating and timeouts).
  machine::MachineCommand appliedCommand() const;
  /// The controller's current mode.
  machine::MachineMode mode() const;
  /// Command frames dropped for a bad checksum, counter or length.
  std::uint64_t commandFramesRejected() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
  std::atomic<bool> running_{false};
};

}  // namespace sylva::hardware
