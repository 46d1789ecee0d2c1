#include "sylva/hardware/heap_can_machine.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include "heap_bindings.hpp"
#include "sylva/core/error.hpp"
#include "sylva/hardware/candump_log.hpp"

namespace sylva::hardware {

using machine::CommandStatus;
using machine::GripperCommand;
using machine::MachineCommand;
using machine::MachineMode;
using machine::MachineState;
using namespace detail;

void HeapCanLimits::visitFields(FieldVisitor& v) {
  v.field("max_steering_rad", max_steering_rad);
  v.field("max_wheel_speed_mps", max_wheel_speed_mps);
  v.field("max_flexion_force_n", max_flexion_force_n);
  v.field("max_cabin_yaw_rate_radps", max_cabin_yaw_rate_radps);
  v.field("max_boom_rate_radps", max_boom_rate_radps);
  v.field("max_dipper_rate_radps", max_dipper_rate_radps);
  v.field("max_telescope_rate_mps", max_telescope_rate_mps);
  v.field("max_gripper_rate_radps", max_gripper_rate_radps);
}

void HeapCanLimits::validate() const {
  require(max_steering_rad > 0 && max_steering_rad < 2.0, "HeapCanLimits.max_steering_rad must be in (0, 2) (DBC range)");
  require(max_wheel_speed_mps > 0 && max_wheel_speed_mps < 32.0, "HeapCanLimits.max_wheel_speed_mps must be in (0, 32)");
  require(max_flexion_force_n > 0 && max_flexion_force_n < 204700.0, "HeapCanLimits.max_flexion_force_n must be in (0, 204700)");
  require(max_cabin_yaw_rate_radps > 0 && max_cabin_yaw_rate_radps < 3.2, "HeapCanLimits.max_cabin_yaw_rate_radps must be in (0, 3.2)");
  require(max_boom_rate_radps > 0 && max_boom_rate_radps < 3.2, "HeapCanLimits.max_boom_rate_radps must be in (0, 3.2)");
  require(max_dipper_rate_radps > 0 && max_dipper_rate_radps < 3.2, "HeapCanLimits.max_dipper_rate_radps must be in (0, 3.2)");
  require(max_telescope_rate_mps > 0 && max_telescope_rate_mps < 3.2, "HeapCanLimits.max_telescope_rate_mps must be in (0, 3.2)");
  require(max_gripper_rate_radps > 0 && max_gripper_rate_radps < 3.2, "HeapCanLimits.max_gripper_rate_radps must be in (0, 3.2)");
}

void HeapCanMachineConfig::visitFields(FieldVisitor& v) {
  v.field("control_period_s", control_period_s);
  v.field("stale_timeout_s", stale_timeout_s);
  v.field("stale_cycles", stale_cycles);
  v.field("heartbeat_timeout_s", heartbeat_timeout_s);
  v.field("max_frame_age_s", max_frame_age_s);
  v.field("command_timeout_s", command_timeout_s);
  v.field("fault_hold_s", fault_hold_s);
  v.field("recovery_hold_s", recovery_hold_s);
  v.field("bus_off_retry_s", bus_off_retry_s);
  v.field("heartbeat_period_s", heartbeat_period_s);
  v.field("final_spin_s", final_spin_s);
  v.nested("limits", limits);
}

void HeapCanMachineConfig::validate() const {
  require(control_period_s > 0 && control_period_s <= 1.0, "HeapCanMachineConfig.control_period_s must be in (0, 1]");
  require(stale_timeout_s >= control_period_s, "HeapCanMachineConfig.stale_timeout_s must be >= control_period_s");
  require(stale_cycles >= 1.0, "HeapCanMachineConfig.stale_cycles must be >= 1");
  require(heartbeat_timeout_s > 0, "HeapCanMachineConfig.heartbeat_timeout_s must be > 0");
  require(max_frame_age_s > 0, "HeapCanMachineConfig.max_frame_age_s must be > 0");
  require(command_timeout_s >= control_period_s, "HeapCanMachineConfig.command_timeout_s must be >= control_period_s");
  require(fault_hold_s >= 0, "HeapCanMachineConfig.fault_hold_s must be >= 0");
  require(recovery_hold_s >= 0, "HeapCanMachineConfig.recovery_hold_s must be >= 0");
  require(bus_off_retry_s > 0, "HeapCanMachineConfig.bus_off_retry_s must be > 0");
  require(heartbeat_period_s > 0, "HeapCanMachineConfig.heartbeat_period_s must be > 0");
  require(final_spin_s >= 0 && final_spin_s < control_period_s, "HeapCanMachineConfig.final_spin_s must be in [0, control_period_s)");
  limits.validate();
}

namespace {
inline bool clampValue(double& v, double limit) noexcept {
  if (v > limit) { v = limit; return true; }
  if (v < -limit) { v = -limit; return true; }
  return false;
}
}  // namespace

bool clampCommand(const HeapCanLimits& l, MachineCommand& c, bool& finite) noexcept {
  finite = true;
  auto chk = [&](double v) { finite = finite && std::isfinite(v); };
  for (double v : c.steering_rad) chk(v);
  for (double v : c.flexion_force_n) chk(v);
  for (double v : c.arm_velocity) chk(v);
  for (double v : c.gripper_rate_radps) chk(v);
  chk(c.wheel_speed_mps);
  chk(c.cabin_yaw_rate_radps);
  bool clamped = false;
  for (double& v : c.steering_rad) clamped = clampValue(v, l.max_steering_rad) || clamped;
  for (double& v : c.flexion_force_n) clamped = clampValue(v, l.max_flexion_force_n) || clamped;
  clamped = clampValue(c.wheel_speed_mps, l.max_wheel_speed_mps) || clamped;
  clamped = clampValue(c.cabin_yaw_rate_radps, l.max_cabin_yaw_rate_radps) || clamped;
  clamped = clampValue(c.arm_velocity[0], l.max_boom_rate_radps) || clamped;
  clamped = clampValue(c.arm_velocity[1], l.max_dipper_rate_radps) || clamped;
  clamped = clampValue(c.arm_velocity[2], l.max_telescope_rate_mps) || clamped;
  for (double& v : c.gripper_rate_radps) clamped = clampValue(v, l.max_gripper_rate_radps) || clamped;
  return clamped;
}

struct HeapCanMachine::Impl {
  std::shared_ptr<CanBus> bus;
  HeapCanMachineConfig cfg;
  mutable std::mutex mutex;

  // Receive side: signals decode straight into `rx` (a MachineState at a fixed address).
  MachineState rx;
  double mode_raw = 0, op_stop_raw = 0, autonomy_raw = 0, ctrl_faults_raw = 0, hb_alive = 0, hb_state = 0;
  std::vector<MessageBinding> in;
  int heartbeat_index = -1;
  IdTable ids;

  // Transmit side.
  struct Tx {
    std::array<double, 4> steering{}, flexion{};
    double wheel_speed = 0, cabin_rate = 0, gripper = 0, hold_legs = 1, mode_request = 0, alive = 0;
    std::array<double, 3> arm{}, grip{};
  } tx;
  std::vector<MessageBinding> out;  // command messages, sent every cycle
  MessageBinding heartbeat;
  double next_heartbeat_s = 0;

  // Commands and safety.
  MachineCommand pending;
  bool have_pending = false;
  double pending_s = 0;
  MachineMode requested_mode = MachineMode::Manual;
  MachineCommand last_sent = MachineCommand::safeStop();
  bool operator_stop = false;
  bool safe_stop = false;
  std::uint32_t stop_reasons = 0;
  double last_stop_condition_s = 0;
  double last_checksum_s = -1e300, last_counter_s = -1e300, last_limit_s = -1e300;
  double last_recover_s = -1e300;
  double start_s = 0;
  double last_state_s = 0;
  bool stale = false, hb_missed = false;
  std::uint32_t faults = 0;
  HeapCanDiagnostics diag;
  CandumpLogWriter* recorder = nullptr;

  // advance() timing (steady clock).
  bool started = false;
  std::chrono::steady_clock::time_point deadline;

  void process(const CanFrame& f, double now) noexcept;
  void watchdog(double now) noexcept;
  void send(double now) noexcept;
  void publish() noexcept;
  void record(const CanFrame& f) noexcept {
    if (recorder) recorder->write(f, bus->name().c_str());
  }
};

HeapCanMachine::HeapCanMachine(std::shared_ptr<CanBus> bus, const DbcDatabase& dbc, const HeapCanMachineConfig& config)
    : config_(config), impl_(std::make_unique<Impl>()) {
  config_.validate();
  require(bus != nullptr, "HeapCanMachine: bus must not be null");
  Impl& d = *impl_;
  d.bus = std::move(bus);
  d.cfg = config_;
  MachineState& s = d.rx;
  const double p = config_.control_period_s;
  for (int i = 0; i < machine::kLegCount; ++i) {
    auto& leg = s.legs[static_cast<std::size_t>(i)];
    const std::string sfx = kLegSuffix[i];
    d.in.push_back(bindMessage(dbc, ("LegKinematics" + sfx).c_str(),
                               {{"Flexion", &leg.flexion_rad}, {"Steering", &leg.steering_rad}, {"WheelSpeed", &leg.wheel_speed_radps}}, p));
    d.in.push_back(bindMessage(dbc, ("LegHydraulics" + sfx).c_str(),
                               {{"PistonPressure", &leg.cylinder_pressure_pa[0]}, {"RodPressure", &leg.cylinder_pressure_pa[1]},
                                {"FlexionForce", &leg.flexion_force_n}}, p));
  }
  d.in.push_back(bindMessage(dbc, "LegAbduction", {{"AbductionLF", &s.legs[0].abduction_rad}, {"AbductionRF", &s.legs[1].abduction_rad},
                                                   {"AbductionLR", &s.legs[2].abduction_rad}, {"AbductionRR", &s.legs[3].abduction_rad}}, p));
  d.in.push_back(bindMessage(dbc, "LegContact", {{"ContactForceLF", &s.legs[0].contact_force_n}, {"ContactForceRF", &s.legs[1].contact_force_n},
                                                 {"ContactForceLR", &s.legs[2].contact_force_n}, {"ContactForceRR", &s.legs[3].contact_force_n}}, p));
  d.in.push_back(bindMessage(dbc, "CabinState", {{"CabinYaw", &s.cabin_yaw_rad}, {"CabinYawRate", &s.cabin_yaw_rate_radps}}, p));
  d.in.push_back(bindMessage(dbc, "ChassisState", {{"ForwardSpeed", &s.forward_speed_mps}, {"YawRate", &s.yaw_rate_radps}}, p));
  d.in.push_back(bindMessage(dbc, "ArmPosition", {{"Boom", &s.arm.boom_rad}, {"Dipper", &s.arm.dipper_rad}, {"Telescope", &s.arm.telescope_m}}, p));
  d.in.push_back(bindMessage(dbc, "ArmVelocity", {{"BoomRate", &s.arm.velocity[0]}, {"DipperRate", &s.arm.velocity[1]},
                                                  {"TelescopeRate", &s.arm.velocity[2]}}, p));
  d.in.push_back(bindMessage(dbc, "ArmForce", {{"BoomForce", &s.arm.cylinder_force_n[0]}, {"DipperForce", &s.arm.cylinder_force_n[1]},
                                               {"TelescopeForce", &s.arm.cylinder_force_n[2]}}, p));
  d.in.push_back(bindMessage(dbc, "GripperState", {{"GripperRoll", &s.arm.gripper_roll_rad}, {"GripperPitch", &s.arm.gripper_pitch_rad},
                                                   {"GripperYaw", &s.arm.gripper_yaw_rad}, {"GripperOpening", &s.arm.gripper_opening}}, p));
  d.in.push_back(bindMessage(dbc, "ImuAttitude", {{"ImuRoll", &s.imu.roll_rad}, {"ImuPitch", &s.imu.pitch_rad}}, p));
  d.in.push_back(bindMessage(dbc, "ImuRates", {{"ImuRateX", &s.imu.angular_velocity_radps[0]}, {"ImuRateY", &s.imu.angular_velocity_radps[1]},
                                               {"ImuRateZ", &s.imu.angular_velocity_radps[2]}}, p));
  d.in.push_back(bindMessage(dbc, "ImuAccel", {{"ImuAccX", &s.imu.linear_acceleration_mps2[0]}, {"ImuAccY", &s.imu.linear_acceleration_mps2[1]},
                                               {"ImuAccZ", &s.imu.linear_acceleration_mps2[2]}}, p));
  d.in.push_back(bindMessage(dbc, "MachineStatus", {{"Mode", &d.mode_raw}, {"OperatorStop", &d.op_stop_raw},
                                                    {"AutonomyEnabled", &d.autonomy_raw}, {"ControllerFaults", &d.ctrl_faults_raw}}, p));
  d.heartbeat_index = static_cast<int>(d.in.size());
  d.in.push_back(bindMessage(dbc, "ControllerHeartbeat", {{"Alive", &d.hb_alive}, {"ControllerState", &d.hb_state}}, 0.05));
  for (std::size_t i = 0; i < d.in.size(); ++i) {
    require(!d.in[i].message->extended, "HeapCanMachine: HEAP messages use 11-bit identifiers");
    d.ids.add(d.in[i].message->id, static_cast<int>(i));
    d.in[i].timeout_s = static_cast<int>(i) == d.heartbeat_index
                            ? config_.heartbeat_timeout_s
                            : std::max(config_.stale_timeout_s, config_.stale_cycles * d.in[i].cycle_s);
  }
  Impl::Tx& t = d.tx;
  d.out.push_back(bindMessage(dbc, "SteeringCommand", {{"SteeringLF", &t.steering[0]}, {"SteeringRF", &t.steering[1]},
                                                       {"SteeringLR", &t.steering[2]}, {"SteeringRR", &t.steering[3]}}, p));
  d.out.push_back(bindMessage(dbc, "DriveCommand", {{"WheelSpeed", &t.wheel_speed}, {"CabinYawRate", &t.cabin_rate}, {"Gripper", &t.gripper},
                                                    {"HoldLegs", &t.hold_legs}, {"ModeRequest", &t.mode_request}}, p));
  d.out.push_back(bindMessage(dbc, "LegForceCommand", {{"FlexionForceLF", &t.flexion[0]}, {"FlexionForceRF", &t.flexion[1]},
                                                       {"FlexionForceLR", &t.flexion[2]}, {"FlexionForceRR", &t.flexion[3]}}, p));
  d.out.push_back(bindMessage(dbc, "ArmCommand", {{"BoomRate", &t.arm[0]}, {"DipperRate", &t.arm[1]}, {"TelescopeRate", &t.arm[2]}}, p));
  d.out.push_back(bindMessage(dbc, "GripperCommand", {{"RollRate", &t.grip[0]}, {"PitchRate", &t.grip[1]}, {"YawRate", &t.grip[2]}}, p));
  d.heartbeat = bindMessage(dbc, "SylvaHeartbeat", {{"Alive", &t.alive}}, config_.heartbeat_period_s);
  d.start_s = d.bus->now();
  d.last_state_s = d.start_s;
  d.rx.valid = false;
}

HeapCanMachine::~HeapCanMachine() = default;

void HeapCanMachine::Impl::process(const CanFrame& f, double now) noexcept {
  record(f);
  if (f.error) {
    ++diag.error_frames;
    return;
  }
  const int idx = ids.find(f);
  if (idx < 0) {
    ++diag.unknown_frames;
    return;
  }
  MessageBinding& b = in[static_cast<std::size_t>(idx)];
  if (f.length < b.message->length || f.remote) {
    ++diag.short_frames;
    return;
  }
  if (f.data[b.checksum_byte] != heapChecksum(f, b.checksum_byte)) {
    ++diag.checksum_errors;
    last_checksum_s = now;
    return;
  }
  if (f.timestamp_s > 0 && now - f.timestamp_s > cfg.max_frame_age_s) {
    ++diag.late_frames;
    return;
  }
  const auto counter = static_cast<std::uint8_t>(b.counter->extractRaw(f.data.data(), f.length));
  unsigned lost = 0;
  switch (checkCounter(b, counter, lost, now)) {
    case CounterCheck::Stale:
      ++diag.out_of_order;
      last_counter_s = now;
      return;
    case CounterCheck::Jump:
      ++diag.counter_jumps;
      diag.frames_lost += lost;
      last_counter_s = now;
      break;
    case CounterCheck::Ok:
      break;
  }
  decodeBound(b, f);
  b.seen = true;
  b.last_counter = counter;
  b.last_rx_s = now;
  ++diag.frames_received;
  if (idx != heartbeat_index) last_state_s = f.timestamp_s > 0 ? f.timestamp_s : now;
}

void HeapCanMachine::Impl::watchdog(double now) noexcept {
  stale = false;
  bool all_seen = true;
  for (std::size_t i = 0; i < in.size(); ++i) {
    if (static_cast<int>(i) == heartbeat_index) continue;
    const MessageBinding& b = in[i];
    all_seen = all_seen && b.seen;
    const double ref = b.seen ? b.last_rx_s : start_s;
    if (now - ref > b.timeout_s) stale = true;
  }
  const MessageBinding& hb = in[static_cast<std::size_t>(heartbeat_index)];
  hb_missed = now - (hb.seen ? hb.last_rx_s : start_s) > cfg.heartbeat_timeout_s;
  const bool bus_off = bus->busState() == CanBusState::BusOff;
  if (bus_off && now - last_recover_s >= cfg.bus_off_retry_s) {
    last_recover_s = now;
    if (bus->recover()) ++diag.bus_off_recoveries;
  }
  const bool machine_stop = op_stop_raw > 0.5;
  std::uint32_t stop = 0;
  if (stale) stop |= machine::kFaultStaleState;
  if (hb_missed) stop |= machine::kFaultMissedHeartbeat;
  if (bus_off) stop |= machine::kFaultBusOff;
  if (operator_stop || machine_stop) stop |= machine::kFaultOperatorStop;
  if (stop) {
    if (!safe_stop) ++diag.safe_stops;
    safe_stop = true;
    stop_reasons |= stop;
    last_stop_condition_s = now;
  } else if (safe_stop && now - last_stop_condition_s >= cfg.recovery_hold_s) {
    safe_stop = false;
    stop_reasons = 0;
  }
  faults = stop;
  if (now - last_checksum_s <= cfg.fault_hold_s) faults |= machine::kFaultChecksum;
  if (now - last_counter_s <= cfg.fault_hold_s) faults |= machine::kFaultCounter;
  if (now - last_limit_s <= cfg.fault_hold_s) faults |= machine::kFaultLimit;
  if (safe_stop) faults |= stop_reasons;
  rx.valid = all_seen && !stale;
  ++diag.cycles;
  diag.safe_stop_active = safe_stop;
  diag.stop_reasons = stop_reasons;
}

void HeapCanMachine::Impl::send(double now) noexcept {
  MachineCommand c;
  const bool fresh = have_pending && now - pending_s <= cfg.command_timeout_s;
  const auto ctrl_mode = static_cast<MachineMode>(static_cast<int>(std::lround(mode_raw)) & 0x3);
  if (safe_stop || operator_stop) {
    c = MachineCommand::safeStop();
  } else if (!fresh || ctrl_mode != MachineMode::Autonomous) {
    // Zero motion; the mode request still goes out so the controller can grant Autonomous.
    c = MachineCommand::safeStop();
    c.mode_request = requested_mode;
  } else {
    c = pending;
  }
  last_sent = c;
  tx.steering = c.steering_rad;
  tx.flexion = c.flexion_force_n;
  tx.wheel_speed = c.wheel_speed_mps;
  tx.cabin_rate = c.cabin_yaw_rate_radps;
  tx.gripper = static_cast<double>(static_cast<int>(c.gripper));
  tx.hold_legs = c.hold_legs ? 1.0 : 0.0;
  tx.mode_request = static_cast<double>(static_cast<int>(c.mode_request));
  tx.arm = c.arm_velocity;
  tx.grip = c.gripper_rate_radps;
  CanFrame f;
  for (MessageBinding& b : out) {
    encodeBound(b, f);
    f.timestamp_s = now;
    const CanIoStatus st = bus->send(f);
    if (st == CanIoStatus::Ok) {
      ++diag.commands_sent;
      record(f);
    } else {
      ++diag.send_failures;
    }
  }
  if (now >= next_heartbeat_s) {
    next_heartbeat_s = std::max(next_heartbeat_s + cfg.heartbeat_period_s, now);
    tx.alive = std::fmod(tx.alive + 1.0, 256.0);
    encodeBound(heartbeat, f);
    f.timestamp_s = now;
    if (bus->send(f) == CanIoStatus::Ok) record(f); else ++diag.send_failures;
  }
}

void HeapCanMachine::Impl::publish() noexcept {
  rx.time_s = last_state_s;
  rx.faults = faults;
  const auto ctrl_mode = static_cast<MachineMode>(static_cast<int>(std::lround(mode_raw)) & 0x3);
  rx.mode = safe_stop ? MachineMode::SafeStop : ctrl_mode;
}

bool HeapCanMachine::cycle() noexcept {
  Impl& d = *impl_;
  std::lock_guard<std::mutex> lock(d.mutex);
  CanFrame f;
  // Bounded drain: at most one queue's worth of frames per cycle keeps the latency bounded.
  for (int i = 0; i < 512 && d.bus->receive(f, 0.0) == CanIoStatus::Ok; ++i) d.process(f, d.bus->now());
  const double now = d.bus->now();
  d.watchdog(now);
  d.send(now);
  d.publish();
  return !d.safe_stop && d.rx.valid;
}

void HeapCanMachine::pump(double timeout_s) noexcept {
  Impl& d = *impl_;
  using clock = std::chrono::steady_clock;
  const auto end = clock::now() + std::chrono::nanoseconds(static_cast<std::int64_t>(std::max(0.0, timeout_s) * 1e9));
  CanFrame f;
  for (;;) {
    const double left = std::chrono::duration<double>(end - clock::now()).count();
    if (left <= 0) return;
    const CanIoStatus st = d.bus->receive(f, left);
    if (st == CanIoStatus::Ok) {
      std::lock_guard<std::mutex> lock(d.mutex);
      d.process(f, d.bus->now());
    } else if (st == CanIoStatus::Timeout) {
      return;
    } else {
      std::this_thread::sleep_until(end);  // bus down: do not spin
      return;
    }
  }
}

bool HeapCanMachine::advance() noexcept {
  Impl& d = *impl_;
  using clock = std::chrono::steady_clock;
  const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(config_.control_period_s * 1e9));
  if (!d.started) {
    d.started = true;
    d.deadline = clock::now() + period;
  }
  for (;;) {
    const double left = std::chrono::duration<double>(d.deadline - clock::now()).count();
    if (left <= 0) break;
    if (left > config_.final_spin_s) {
      pump(left - config_.final_spin_s);
    } else {
      // Last fraction of the period: poll, so the send instant does not depend on the
      // timer wake-up latency of a loaded kernel.
      CanFrame f;
      if (d.bus->receive(f, 0.0) == CanIoStatus::Ok) {
        std::lock_guard<std::mutex> lock(d.mutex);
        d.process(f, d.bus->now());
      }
    }
  }
  const auto now = clock::now();
  d.deadline += period;
  if (d.deadline < now) d.deadline = now + period;  // overrun: resynchronise instead of bursting
  return cycle();
}

MachineState HeapCanMachine::state() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->rx;
}

CommandStatus HeapCanMachine::command(const MachineCommand& command) noexcept {
  Impl& d = *impl_;
  std::lock_guard<std::mutex> lock(d.mutex);
  if (d.operator_stop) return CommandStatus::Rejected;
  MachineCommand c = command;
  bool finite = true;
  const bool clamped = clampCommand(config_.limits, c, finite);
  if (!finite) return CommandStatus::Rejected;
  d.requested_mode = c.mode_request;
  const auto ctrl_mode = static_cast<MachineMode>(static_cast<int>(std::lround(d.mode_raw)) & 0x3);
  if (d.safe_stop || ctrl_mode != MachineMode::Autonomous || c.mode_request != MachineMode::Autonomous) {
    d.have_pending = false;
    return CommandStatus::Rejected;
  }
  const double now = d.bus->now();
  d.pending = c;
  d.have_pending = true;
  d.pending_s = now;
  if (clamped) {
    d.last_limit_s = now;
    return CommandStatus::Clamped;
  }
  return CommandStatus::Accepted;
}

bool HeapCanMachine::latestScan(const std::string&, double, machine::LidarScan&) { return false; }

void HeapCanMachine::operatorStop(bool engaged) noexcept {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->operator_stop = engaged;
  if (engaged) impl_->have_pending = false;
}

HeapCanDiagnostics HeapCanMachine::diagnostics() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->diag;
}

MachineCommand HeapCanMachine::lastSentCommand() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->last_sent;
}

void HeapCanMachine::setRecorder(CandumpLogWriter* writer) noexcept {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->recorder = writer;
}

}  // namespace sylva::hardware
