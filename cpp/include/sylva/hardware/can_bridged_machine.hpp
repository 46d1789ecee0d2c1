#pragma once
// The simulator behind the CAN bus: sylva <-> HeapCanMachine <-> CAN <-> HeapControllerNode <->
// any machine::Machine (the MuJoCo simulator). The whole loop runs in lockstep on a
// manual-clock VirtualCanBus, so a mission driven through it exercises the real protocol
// (encoding, counters, checksums, mode gating, watchdog) deterministically and faster than
// real time. What is not on the HEAP bus comes from the simulated machine over side channels,
// as on the real machine: the LiDAR scans (Ethernet sensors) and the base pose (the
// localization's job; the CAN state has joints, IMU and wheel speeds only).
#include <memory>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/hardware/heap_can_machine.hpp"
#include "sylva/hardware/heap_controller_node.hpp"
#include "sylva/hardware/virtual_can_bus.hpp"
#include "sylva/machine/machine.hpp"

namespace sylva::hardware {

/// HeapPlant backed by a machine::Machine: the controller node's mode-gated command drives the
/// machine, which advances whole control periods, and its state is what the node sends.
class MachinePlant final : public HeapPlant {
 public:
  /// InvalidArgument if `machine` is null.
  explicit MachinePlant(std::shared_ptr<machine::Machine> machine);
  void step(const machine::MachineCommand& command, double dt_s, machine::MachineState& state) noexcept override;
  /// The machine behind the plant.
  machine::Machine& machine() noexcept { return *machine_; }
  /// False once the machine reported a fault (advance() returned false).
  bool healthy() const noexcept { return healthy_; }

 private:
  std::shared_ptr<machine::Machine> machine_;
  double pending_s_ = 0.0;
  bool healthy_ = true;
};

/// The two ends of the bridge and the virtual bus between them.
struct CanBridgeConfig {
  HeapCanMachineConfig machine;         ///< sylva's side of the bus
  HeapControllerNodeConfig controller;  ///< the simulated HEAP controller
  double latency_s = 0.0;               ///< bus latency injected by the virtual bus
  double loss_probability = 0.0;        ///< frame loss injected by the virtual bus
  std::int64_t seed = 1;                ///< seed of the injected faults
  std::string record_path;              ///< candump -l log of every frame sylva sees and sends ("" = none)
  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// A machine::Machine whose commands and joint state cross the HEAP CAN protocol.
class CanBridgedMachine final : public machine::Machine {
 public:
  /// `plant` is the machine behind the controller (e.g. sim::SimulatedMachine); its control
  /// period must equal config.machine.control_period_s. InvalidArgument otherwise; IoError
  /// if the recording cannot be opened. `dbc` is copied (both bus ends point into the copy).
  CanBridgedMachine(std::shared_ptr<machine::Machine> plant, const DbcDatabase& dbc, const CanBridgeConfig& config = {});
  ~CanBridgedMachine() override;
  CanBridgedMachine(const CanBridgedMachine&) = delete;
  CanBridgedMachine& operator=(const CanBridgedMachine&) = delete;

  /// The CAN-decoded state with the plant's base pose (the localization side channel).
  machine::MachineState state() const override;
  machine::CommandStatus command(const machine::MachineCommand& command) noexcept override;
  /// One lockstep cycle: bus time += period, the controller node steps the plant and sends the
  /// state, sylva's side receives it, runs its watchdog and sends the commands.
  bool advance() noexcept override;
  double controlPeriodS() const override;
  std::vector<std::string> lidarIds() const override;
  bool latestScan(const std::string& sensor_id, double after_s, machine::LidarScan& scan) override;
  /// Engages sylva's operator stop and the controller's (the machine's stop button).
  void operatorStop(bool engaged) noexcept override;

  /// sylva's end of the bus.
  HeapCanMachine& canMachine() noexcept { return *can_machine_; }
  /// The simulated HEAP controller.
  HeapControllerNode& controller() noexcept { return *controller_; }
  /// The virtual bus between them.
  VirtualCanBus& bus() noexcept { return *bus_; }
  /// The machine behind the controller.
  machine::Machine& plant() noexcept { return *plant_; }
  /// Frames written to the recording so far (0 without one).
  std::uint64_t framesRecorded() const noexcept;

 private:
  CanBridgeConfig config_;
  DbcDatabase dbc_;  // before the two bus ends, which keep pointers into it
  std::shared_ptr<machine::Machine> plant_;
  std::shared_ptr<VirtualCanBus> bus_;
  std::unique_ptr<CandumpLogWriter> recorder_;
  std::unique_ptr<HeapControllerNode> controller_;
  std::unique_ptr<HeapCanMachine> can_machine_;
  double time_s_ = 0.0;
};

}  // namespace sylva::hardware
