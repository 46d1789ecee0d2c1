// The MuJoCo (or any) machine behind the HEAP CAN protocol, in lockstep. See can_bridged_machine.hpp.
#include "sylva/hardware/can_bridged_machine.hpp"

#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/hardware/candump_log.hpp"

namespace sylva::hardware {

using machine::MachineCommand;
using machine::MachineMode;
using machine::MachineState;

MachinePlant::MachinePlant(std::shared_ptr<machine::Machine> machine) : machine_(std::move(machine)) {
  require(machine_ != nullptr, "MachinePlant: machine must not be null");
}

void MachinePlant::step(const MachineCommand& command, double dt_s, MachineState& state) noexcept {
  // The controller node has already gated the command by its mode (zero motion unless
  // autonomous), so the plant machine itself stays in autonomous mode and just executes it.
  MachineCommand applied = command;
  if (applied.mode_request != MachineMode::SafeStop) applied.mode_request = MachineMode::Autonomous;
  // Whole control periods only: the node may be stepped with any dt (e.g. a wall-clock thread).
  // The command is renewed after each of the plant's cycles, as the valves keep the node's last
  // output: the node's command_timeout_s stops a silent sylva, the plant's own timeout
  // (SimulatedMachineConfig::command_timeout_s) must not stop a long wall-clock step.
  const double period = machine_->controlPeriodS();
  pending_s_ += dt_s;
  machine_->command(applied);
  while (pending_s_ >= period * (1.0 - 1e-6)) {
    if (!machine_->advance()) healthy_ = false;
    pending_s_ -= period;
    machine_->command(applied);
  }
  const MachineMode node_mode = state.mode;
  state = machine_->state();
  state.mode = node_mode;  // the node reports its own mode logic, not the plant's
}

void CanBridgeConfig::visitFields(FieldVisitor& v) {
  v.nested("machine", machine);
  v.nested("controller", controller);
  v.field("latency_s", latency_s);
  v.field("loss_probability", loss_probability);
  v.field("seed", seed);
  v.field("record_path", record_path);
}

void CanBridgeConfig::validate() const {
  machine.validate();
  controller.validate();
  require(std::isfinite(latency_s) && latency_s >= 0.0 && latency_s < machine.control_period_s,
          "CanBridgeConfig.latency_s must be in [0, machine.control_period_s)");
  require(loss_probability >= 0.0 && loss_probability <= 1.0, "CanBridgeConfig.loss_probability must be in [0, 1]");
}

CanBridgedMachine::CanBridgedMachine(std::shared_ptr<machine::Machine> plant, const DbcDatabase& dbc,
                                     const CanBridgeConfig& config)
    : config_(config), dbc_(dbc), plant_(std::move(plant)) {
  config_.validate();
  require(plant_ != nullptr, "CanBridgedMachine: plant machine must not be null");
  require(std::abs(plant_->controlPeriodS() - config_.machine.control_period_s) < 1e-9,
          "CanBridgedMachine: the plant's control period (" + std::to_string(plant_->controlPeriodS()) +
              " s) differs from config.machine.control_period_s (" +
              std::to_string(config_.machine.control_period_s) + " s)");
  VirtualCanBusConfig bus_config;
  bus_config.manual_clock = true;
  bus_config.latency_s = config_.latency_s;
  bus_config.loss_probability = config_.loss_probability;
  bus_config.seed = config_.seed;
  bus_ = VirtualCanBus::create(bus_config);
  time_s_ = plant_->state().time_s;
  bus_->setTime(time_s_);
  controller_ = std::make_unique<HeapControllerNode>(bus_->createNode("heap"), dbc_,
                                                     std::make_unique<MachinePlant>(plant_), config_.controller);
  can_machine_ = std::make_unique<HeapCanMachine>(bus_->createNode("sylva"), dbc_, config_.machine);
  if (!config_.record_path.empty()) {
    recorder_ = std::make_unique<CandumpLogWriter>(config_.record_path, "vcan0");
    can_machine_->setRecorder(recorder_.get());
  }
  // Come up as a machine whose operator has switched to autonomy: request Autonomous with zero
  // motion until the state is complete and the controller grants it, so that the first
  // advance() a mission makes already succeeds.
  MachineCommand hold;
  hold.mode_request = MachineMode::Autonomous;
  const int max_cycles = static_cast<int>(std::ceil(1.0 / config_.machine.control_period_s));
  for (int i = 0; i < max_cycles; ++i) {
    can_machine_->command(hold);
    if (advance() && can_machine_->state().mode == MachineMode::Autonomous) return;
  }
  throw Error("CanBridgedMachine: the controller did not grant autonomous mode within 1 s of bus time "
              "(is config.controller.autonomy_enabled false?)");
}

CanBridgedMachine::~CanBridgedMachine() {
  if (can_machine_) can_machine_->setRecorder(nullptr);
  if (recorder_) recorder_->close();
}

MachineState CanBridgedMachine::state() const {
  MachineState s = can_machine_->state();
  const MachineState p = plant_->state();
  s.base_pose = p.base_pose;  // not on the bus: the localization's estimate on the real machine
  return s;
}

machine::CommandStatus CanBridgedMachine::command(const MachineCommand& command) noexcept {
  return can_machine_->command(command);
}

bool CanBridgedMachine::advance() noexcept {
  const double period = config_.machine.control_period_s;
  time_s_ += period;
  bus_->setTime(time_s_);
  controller_->step(time_s_, period);
  return can_machine_->cycle();
}

double CanBridgedMachine::controlPeriodS() const { return config_.machine.control_period_s; }

std::vector<std::string> CanBridgedMachine::lidarIds() const { return plant_->lidarIds(); }

bool CanBridgedMachine::latestScan(const std::string& sensor_id, double after_s, machine::LidarScan& scan) {
  return plant_->latestScan(sensor_id, after_s, scan);
}

void CanBridgedMachine::operatorStop(bool engaged) noexcept {
  can_machine_->operatorStop(engaged);
  controller_->setOperatorStop(engaged);
}

std::uint64_t CanBridgedMachine::framesRecorded() const noexcept { return recorder_ ? recorder_->framesWritten() : 0; }

}  // namespace sylva::hardware
