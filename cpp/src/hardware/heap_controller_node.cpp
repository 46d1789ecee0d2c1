#include "sylva/hardware/heap_controller_node.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "heap_bindings.hpp"
#include "sylva/core/error.hpp"
#include "sylva/hardware/realtime.hpp"

namespace sylva::hardware {

using machine::GripperCommand;
using machine::MachineCommand;
using machine::MachineMode;
using machine::MachineState;
using namespace detail;

void KinematicHeapPlantConfig::visitFields(FieldVisitor& v) {
  v.field("steering_time_constant_s", steering_time_constant_s);
  v.field("drive_time_constant_s", drive_time_constant_s);
  v.field("wheel_radius_m", wheel_radius_m);
  v.field("wheelbase_m", wheelbase_m);
  v.field("machine_mass_kg", machine_mass_kg);
  v.field("gripper_close_time_s", gripper_close_time_s);
}

void KinematicHeapPlantConfig::validate() const {
  require(steering_time_constant_s > 0, "KinematicHeapPlantConfig.steering_time_constant_s must be > 0");
  require(drive_time_constant_s > 0, "KinematicHeapPlantConfig.drive_time_constant_s must be > 0");
  require(wheel_radius_m > 0, "KinematicHeapPlantConfig.wheel_radius_m must be > 0");
  require(wheelbase_m > 0, "KinematicHeapPlantConfig.wheelbase_m must be > 0");
  require(machine_mass_kg > 0, "KinematicHeapPlantConfig.machine_mass_kg must be > 0");
  require(std::isfinite(gripper_close_time_s) && gripper_close_time_s > 0,
          "KinematicHeapPlantConfig.gripper_close_time_s must be > 0 (got " + std::to_string(gripper_close_time_s) + ")");
}

KinematicHeapPlantConfig KinematicHeapPlantConfig::fromKinematics(const machine::HeapKinematicsConfig& kinematics) {
  const machine::HeapKinematics kin(kinematics);  // validates
  KinematicHeapPlantConfig c;
  c.gripper_close_time_s = kinematics.gripper_close_time_s;
  c.wheel_radius_m = kinematics.wheel_radius_m;
  const auto x = [&](machine::Leg leg) { return kin.wheelCenter(leg, kin.neutralFlexion(leg)).x(); };
  c.wheelbase_m = 0.5 * (x(machine::Leg::LeftFront) + x(machine::Leg::RightFront)) -
                  0.5 * (x(machine::Leg::LeftRear) + x(machine::Leg::RightRear));
  c.machine_mass_kg = kinematics.totalMassKg();
  c.validate();
  return c;
}

KinematicHeapPlant::KinematicHeapPlant(const KinematicHeapPlantConfig& config) : config_(config) { config_.validate(); }

void KinematicHeapPlant::step(const MachineCommand& c, double dt, MachineState& s) noexcept {
  const double as = 1.0 - std::exp(-dt / config_.steering_time_constant_s);
  const double ad = 1.0 - std::exp(-dt / config_.drive_time_constant_s);
  s.forward_speed_mps += ad * (c.wheel_speed_mps - s.forward_speed_mps);
  for (std::size_t i = 0; i < 4; ++i) {
    auto& leg = s.legs[i];
    leg.steering_rad += as * (c.steering_rad[i] - leg.steering_rad);
    leg.wheel_speed_radps = s.forward_speed_mps / config_.wheel_radius_m;
    if (!c.hold_legs) leg.flexion_force_n += ad * (c.flexion_force_n[i] - leg.flexion_force_n);
    leg.contact_force_n = config_.machine_mass_kg * 9.81 / 4.0;
  }
  // Bicycle model with front and rear steering: yaw rate = v (tan d_f - tan d_r) / L.
  const double df = 0.5 * (s.legs[0].steering_rad + s.legs[1].steering_rad);
  const double dr = 0.5 * (s.legs[2].steering_rad + s.legs[3].steering_rad);
  s.yaw_rate_radps = s.forward_speed_mps * (std::tan(df) - std::tan(dr)) / config_.wheelbase_m;
  s.imu.angular_velocity_radps = {0.0, 0.0, s.yaw_rate_radps};
  s.cabin_yaw_rate_radps = c.cabin_yaw_rate_radps;
  s.cabin_yaw_rad = std::remainder(s.cabin_yaw_rad + c.cabin_yaw_rate_radps * dt, 2.0 * M_PI);
  s.arm.velocity = c.arm_velocity;
  s.arm.boom_rad += c.arm_velocity[0] * dt;
  s.arm.dipper_rad += c.arm_velocity[1] * dt;
  s.arm.telescope_m = std::clamp(s.arm.telescope_m + c.arm_velocity[2] * dt, 0.0, 6.5);
  s.arm.gripper_roll_rad += c.gripper_rate_radps[0] * dt;
  s.arm.gripper_pitch_rad += c.gripper_rate_radps[1] * dt;
  s.arm.gripper_yaw_rad += c.gripper_rate_radps[2] * dt;
  const double open_rate = 1.0 / config_.gripper_close_time_s;  // fraction of the full stroke per second
  if (c.gripper == GripperCommand::Open) s.arm.gripper_opening = std::min(1.0, s.arm.gripper_opening + open_rate * dt);
  if (c.gripper == GripperCommand::Close) s.arm.gripper_opening = std::max(0.0, s.arm.gripper_opening - open_rate * dt);
  const double yaw = s.base_pose.rpy().z();
  Eigen::Vector3d t = s.base_pose.translation;
  t.x() += s.forward_speed_mps * std::cos(yaw) * dt;
  t.y() += s.forward_speed_mps * std::sin(yaw) * dt;
  s.base_pose = Pose3::fromRpy(t, 0.0, 0.0, wrapAngle(yaw + s.yaw_rate_radps * dt));
  s.time_s += dt;
}

void HeapControllerNodeConfig::visitFields(FieldVisitor& v) {
  v.field("autonomy_enabled", autonomy_enabled);
  v.field("command_timeout_s", command_timeout_s);
  v.field("heartbeat_timeout_s", heartbeat_timeout_s);
  v.field("heartbeat_period_s", heartbeat_period_s);
}

void HeapControllerNodeConfig::validate() const {
  require(command_timeout_s > 0, "HeapControllerNodeConfig.command_timeout_s must be > 0");
  require(heartbeat_timeout_s > 0, "HeapControllerNodeConfig.heartbeat_timeout_s must be > 0");
  require(heartbeat_period_s > 0, "HeapControllerNodeConfig.heartbeat_period_s must be > 0");
}

struct HeapControllerNode::Impl {
  std::shared_ptr<CanBus> bus;
  std::unique_ptr<HeapPlant> plant;
  HeapControllerNodeConfig cfg;
  mutable std::mutex mutex;
  MachineState state;
  // Values the state messages are encoded from.
  double mode = 0, op_stop = 0, autonomy = 1, ctrl_faults = 0, alive = 0, ctrl_state = 1;
  std::vector<MessageBinding> out;
  MessageBinding heartbeat;
  // Commands received.
  struct Rx {
    std::array<double, 4> steering{}, flexion{};
    double wheel_speed = 0, cabin_rate = 0, gripper = 0, hold_legs = 1, mode_request = 0, alive = 0;
    std::array<double, 3> arm{}, grip{};
  } rx;
  std::vector<MessageBinding> in;
  IdTable ids;
  int drive_index = -1, sylva_hb_index = -1;
  double last_command_s = -1e300, last_sylva_hb_s = -1e300;
  bool send_state = true, send_heartbeat = true, operator_stop = false;
  MachineCommand applied = MachineCommand::safeStop();
  std::uint64_t rejected = 0;

  void receive(double now) noexcept {
    CanFrame f;
    for (int i = 0; i < 512 && bus->receive(f, 0.0) == CanIoStatus::Ok; ++i) {
      const int idx = ids.find(f);
      if (idx < 0 || f.length < 8) continue;
      MessageBinding& b = in[static_cast<std::size_t>(idx)];
      if (f.data[b.checksum_byte] != heapChecksum(f, b.checksum_byte)) { ++rejected; continue; }
      unsigned lost = 0;
      const auto counter = static_cast<std::uint8_t>(b.counter->extractRaw(f.data.data(), f.length));
      if (checkCounter(b, counter, lost, now) == CounterCheck::Stale) { ++rejected; continue; }
      decodeBound(b, f);
      b.seen = true;
      b.last_counter = counter;
      b.last_rx_s = now;
      if (idx == drive_index) last_command_s = now;
      if (idx == sylva_hb_index) last_sylva_hb_s = now;
    }
  }

  void applyModeLogic(double now) noexcept {
    const bool commands_ok = now - last_command_s <= cfg.command_timeout_s;
    const bool hb_ok = now - last_sylva_hb_s <= cfg.heartbeat_timeout_s;
    const auto request = static_cast<MachineMode>(static_cast<int>(std::lround(rx.mode_request)) & 0x3);
    MachineMode m = static_cast<MachineMode>(static_cast<int>(mode));
    if (operator_stop || !commands_ok || !hb_ok) {
      m = commands_ok && hb_ok ? MachineMode::SafeStop : (m == MachineMode::Autonomous ? MachineMode::SafeStop : m);
      if (operator_stop) m = MachineMode::SafeStop;
    } else if (request == MachineMode::Autonomous) {
      m = cfg.autonomy_enabled ? MachineMode::Autonomous : MachineMode::Manual;
    } else if (request == MachineMode::SafeStop) {
      m = MachineMode::SafeStop;
    } else {
      m = MachineMode::Manual;
    }
    mode = static_cast<double>(static_cast<int>(m));
    op_stop = operator_stop ? 1.0 : 0.0;
    autonomy = cfg.autonomy_enabled ? 1.0 : 0.0;
    applied = MachineCommand::safeStop();
    if (m == MachineMode::Autonomous) {
      applied.steering_rad = rx.steering;
      applied.flexion_force_n = rx.flexion;
      applied.wheel_speed_mps = rx.wheel_speed;
      applied.cabin_yaw_rate_radps = rx.cabin_rate;
      applied.gripper = static_cast<GripperCommand>(static_cast<int>(std::lround(rx.gripper)) % 3);
      applied.hold_legs = rx.hold_legs > 0.5;
      applied.arm_velocity = rx.arm;
      applied.gripper_rate_radps = rx.grip;
      applied.mode_request = request;
    } else {
      // Hold: keep the steering where it is, zero speed and rates (the operator drives in Manual).
      for (std::size_t i = 0; i < 4; ++i) applied.steering_rad[i] = state.legs[i].steering_rad;
    }
  }

  void transmit(double now) noexcept {
    CanFrame f;
    if (send_state) {
      for (MessageBinding& b : out) {
        if (now + 1e-9 < b.next_tx_s) continue;
        b.next_tx_s = std::max(b.next_tx_s + b.cycle_s, now);
        encodeBound(b, f);
        bus->send(f);
      }
    }
    if (send_heartbeat && now + 1e-9 >= heartbeat.next_tx_s) {
      heartbeat.next_tx_s = std::max(heartbeat.next_tx_s + cfg.heartbeat_period_s, now);
      alive = std::fmod(alive + 1.0, 256.0);
      encodeBound(heartbeat, f);
      bus->send(f);
    }
  }
};

HeapControllerNode::HeapControllerNode(std::shared_ptr<CanBus> bus, const DbcDatabase& dbc, std::unique_ptr<HeapPlant> plant,
                                       const HeapControllerNodeConfig& config)
    : impl_(std::make_unique<Impl>()) {
  config.validate();
  require(bus != nullptr, "HeapControllerNode: bus must not be null");
  Impl& d = *impl_;
  d.bus = std::move(bus);
  d.cfg = config;
  d.plant = plant ? std::move(plant) : std::make_unique<KinematicHeapPlant>();
  MachineState& s = d.state;
  s.valid = true;
  s.arm.telescope_m = 0.5;
  const double p = 0.01;
  for (int i = 0; i < machine::kLegCount; ++i) {
    auto& leg = s.legs[static_cast<std::size_t>(i)];
    const std::string sfx = kLegSuffix[i];
    d.out.push_back(bindMessage(dbc, ("LegKinematics" + sfx).c_str(),
                                {{"Flexion", &leg.flexion_rad}, {"Steering", &leg.steering_rad}, {"WheelSpeed", &leg.wheel_speed_radps}}, p));
    d.out.push_back(bindMessage(dbc, ("LegHydraulics" + sfx).c_str(),
                                {{"PistonPressure", &leg.cylinder_pressure_pa[0]}, {"RodPressure", &leg.cylinder_pressure_pa[1]},
                                 {"FlexionForce", &leg.flexion_force_n}}, p));
  }
  d.out.push_back(bindMessage(dbc, "LegAbduction", {{"AbductionLF", &s.legs[0].abduction_rad}, {"AbductionRF", &s.legs[1].abduction_rad},
                                                    {"AbductionLR", &s.legs[2].abduction_rad}, {"AbductionRR", &s.legs[3].abduction_rad}}, p));
  d.out.push_back(bindMessage(dbc, "LegContact", {{"ContactForceLF", &s.legs[0].contact_force_n}, {"ContactForceRF", &s.legs[1].contact_force_n},
                                                  {"ContactForceLR", &s.legs[2].contact_force_n}, {"ContactForceRR", &s.legs[3].contact_force_n}}, p));
  d.out.push_back(bindMessage(dbc, "CabinState", {{"CabinYaw", &s.cabin_yaw_rad}, {"CabinYawRate", &s.cabin_yaw_rate_radps}}, p));
  d.out.push_back(bindMessage(dbc, "ChassisState", {{"ForwardSpeed", &s.forward_speed_mps}, {"YawRate", &s.yaw_rate_radps}}, p));
  d.out.push_back(bindMessage(dbc, "ArmPosition", {{"Boom", &s.arm.boom_rad}, {"Dipper", &s.arm.dipper_rad}, {"Telescope", &s.arm.telescope_m}}, p));
  d.out.push_back(bindMessage(dbc, "ArmVelocity", {{"BoomRate", &s.arm.velocity[0]}, {"DipperRate", &s.arm.velocity[1]},
                                                   {"TelescopeRate", &s.arm.velocity[2]}}, p));
  d.out.push_back(bindMessage(dbc, "ArmForce", {{"BoomForce", &s.arm.cylinder_force_n[0]}, {"DipperForce", &s.arm.cylinder_force_n[1]},
                                                {"TelescopeForce", &s.arm.cylinder_force_n[2]}}, p));
  d.out.push_back(bindMessage(dbc, "GripperState", {{"GripperRoll", &s.arm.gripper_roll_rad}, {"GripperPitch", &s.arm.gripper_pitch_rad},
                                                    {"GripperYaw", &s.arm.gripper_yaw_rad}, {"GripperOpening", &s.arm.gripper_opening}}, p));
  d.out.push_back(bindMessage(dbc, "ImuAttitude", {{"ImuRoll", &s.imu.roll_rad}, {"ImuPitch", &s.imu.pitch_rad}}, p));
  d.out.push_back(bindMessage(dbc, "ImuRates", {{"ImuRateX", &s.imu.angular_velocity_radps[0]}, {"ImuRateY", &s.imu.angular_velocity_radps[1]},
                                                {"ImuRateZ", &s.imu.angular_velocity_radps[2]}}, p));
  d.out.push_back(bindMessage(dbc, "ImuAccel", {{"ImuAccX", &s.imu.linear_acceleration_mps2[0]}, {"ImuAccY", &s.imu.linear_acceleration_mps2[1]},
                                                {"ImuAccZ", &s.imu.linear_acceleration_mps2[2]}}, p));
  d.out.push_back(bindMessage(dbc, "MachineStatus", {{"Mode", &d.mode}, {"OperatorStop", &d.op_stop},
                                                     {"AutonomyEnabled", &d.autonomy}, {"ControllerFaults", &d.ctrl_faults}}, p));
  d.heartbeat = bindMessage(dbc, "ControllerHeartbeat", {{"Alive", &d.alive}, {"ControllerState", &d.ctrl_state}}, 0.05);
  Impl::Rx& r = d.rx;
  d.in.push_back(bindMessage(dbc, "SteeringCommand", {{"SteeringLF", &r.steering[0]}, {"SteeringRF", &r.steering[1]},
                                                      {"SteeringLR", &r.steering[2]}, {"SteeringRR", &r.steering[3]}}, p));
  d.drive_index = static_cast<int>(d.in.size());
  d.in.push_back(bindMessage(dbc, "DriveCommand", {{"WheelSpeed", &r.wheel_speed}, {"CabinYawRate", &r.cabin_rate}, {"Gripper", &r.gripper},
                                                   {"HoldLegs", &r.hold_legs}, {"ModeRequest", &r.mode_request}}, p));
  d.in.push_back(bindMessage(dbc, "LegForceCommand", {{"FlexionForceLF", &r.flexion[0]}, {"FlexionForceRF", &r.flexion[1]},
                                                      {"FlexionForceLR", &r.flexion[2]}, {"FlexionForceRR", &r.flexion[3]}}, p));
  d.in.push_back(bindMessage(dbc, "ArmCommand", {{"BoomRate", &r.arm[0]}, {"DipperRate", &r.arm[1]}, {"TelescopeRate", &r.arm[2]}}, p));
  d.in.push_back(bindMessage(dbc, "GripperCommand", {{"RollRate", &r.grip[0]}, {"PitchRate", &r.grip[1]}, {"YawRate", &r.grip[2]}}, p));
  d.sylva_hb_index = static_cast<int>(d.in.size());
  d.in.push_back(bindMessage(dbc, "SylvaHeartbeat", {{"Alive", &r.alive}}, 0.05));
  for (std::size_t i = 0; i < d.in.size(); ++i) {
    d.ids.add(d.in[i].message->id, static_cast<int>(i));
    d.in[i].timeout_s = static_cast<int>(i) == d.sylva_hb_index ? config.heartbeat_timeout_s : config.command_timeout_s;
  }
}

HeapControllerNode::~HeapControllerNode() { stop(); }

void HeapControllerNode::step(double now_s, double dt_s) noexcept {
  Impl& d = *impl_;
  std::lock_guard<std::mutex> lock(d.mutex);
  d.receive(now_s);
  d.applyModeLogic(now_s);
  d.plant->step(d.applied, dt_s, d.state);
  d.state.mode = static_cast<MachineMode>(static_cast<int>(d.mode));
  d.transmit(now_s);
}

void HeapControllerNode::start(double period_s, int realtime_priority) {
  require(period_s > 0, "HeapControllerNode::start: period_s must be > 0");
  stop();
  running_ = true;
  thread_ = std::thread([this, period_s, realtime_priority] {
    if (realtime_priority > 0) setThreadRealtimePriority(realtime_priority);
    using clock = std::chrono::steady_clock;
    const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(period_s * 1e9));
    auto next = clock::now();
    while (running_) {
      step(impl_->bus->now(), period_s);
      next += period;
      std::this_thread::sleep_until(next);
    }
  });
}

void HeapControllerNode::stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
}

void HeapControllerNode::setSendState(bool enabled) noexcept {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->send_state = enabled;
}
void HeapControllerNode::setSendHeartbeat(bool enabled) noexcept {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->send_heartbeat = enabled;
}
void HeapControllerNode::setOperatorStop(bool engaged) noexcept {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->operator_stop = engaged;
}
void HeapControllerNode::setAutonomyEnabled(bool enabled) noexcept {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->cfg.autonomy_enabled = enabled;
}
MachineState HeapControllerNode::plantState() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->state;
}
MachineCommand HeapControllerNode::appliedCommand() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->applied;
}
MachineMode HeapControllerNode::mode() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return static_cast<MachineMode>(static_cast<int>(impl_->mode));
}
std::uint64_t HeapControllerNode::commandFramesRejected() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->rejected;
}

}  // namespace sylva::hardware
