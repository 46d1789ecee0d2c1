// The scanning manoeuvre on a machine::Machine (paper Sec. 6); see machine_sweep.hpp.
#include "sylva/perception/machine_sweep.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <ctime>

#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/core/pose.hpp"

namespace sylva::perception {

namespace {

Eigen::Vector3d vec3(const std::vector<double>& v) { return Eigen::Vector3d(v[0], v[1], v[2]); }

void requireVec3(const std::vector<double>& v, const char* name, bool positive) {
  require(v.size() == 3, std::string("MachineBodyConfig.") + name + " must have 3 values, got " + std::to_string(v.size()));
  for (double x : v) {
    require(std::isfinite(x), std::string("MachineBodyConfig.") + name + " must be finite");
    if (positive) require(x > 0, std::string("MachineBodyConfig.") + name + " must be > 0");
  }
}

Eigen::Matrix3d rotZ(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

}  // namespace

void MachineBodyConfig::validate() const {
  requireVec3(chassis_centre_m, "chassis_centre_m", false);
  requireVec3(chassis_half_extents_m, "chassis_half_extents_m", true);
  requireVec3(cabin_centre_m, "cabin_centre_m", false);
  requireVec3(cabin_half_extents_m, "cabin_half_extents_m", true);
  require(leg_radius_m > 0, "MachineBodyConfig.leg_radius_m must be > 0");
  require(wheel_shape_width_m > 0, "MachineBodyConfig.wheel_shape_width_m must be > 0");
  require(boom_radius_m > 0, "MachineBodyConfig.boom_radius_m must be > 0");
  require(dipper_radius_m > 0, "MachineBodyConfig.dipper_radius_m must be > 0");
  require(gripper_radius_m > 0, "MachineBodyConfig.gripper_radius_m must be > 0");
}

void MachineSweepConfig::validate() const {
  require(!sensors.empty(), "MachineSweepConfig.sensors must name at least one LiDAR");
  require(sweep_half_angle_rad > 0 && sweep_half_angle_rad < 3.14159,
          "MachineSweepConfig.sweep_half_angle_rad must be in (0, pi)");
  require(sweep_rate_radps > 0, "MachineSweepConfig.sweep_rate_radps must be > 0");
  require(slew_rate_radps > 0, "MachineSweepConfig.slew_rate_radps must be > 0");
  require(slew_gain_per_s > 0, "MachineSweepConfig.slew_gain_per_s must be > 0");
  require(yaw_integral_gain_per_s2 >= 0, "MachineSweepConfig.yaw_integral_gain_per_s2 must be >= 0");
  require(max_cabin_rate_radps >= sweep_rate_radps && max_cabin_rate_radps >= slew_rate_radps,
          "MachineSweepConfig.max_cabin_rate_radps must be >= sweep_rate_radps and slew_rate_radps");
  require(slew_tolerance_rad > 0, "MachineSweepConfig.slew_tolerance_rad must be > 0");
  require(slew_accept_rad >= slew_tolerance_rad, "MachineSweepConfig.slew_accept_rad must be >= slew_tolerance_rad");
  require(slew_stall_rate_radps > 0, "MachineSweepConfig.slew_stall_rate_radps must be > 0");
  require(slew_stall_s >= 0, "MachineSweepConfig.slew_stall_s must be >= 0");
  require(max_phase_s > 0, "MachineSweepConfig.max_phase_s must be > 0");
  require((std::isfinite(tuck_boom_rad) && std::isfinite(tuck_dipper_rad)) ||
              (std::isnan(tuck_boom_rad) && std::isnan(tuck_dipper_rad)),
          "MachineSweepConfig.tuck_boom_rad and tuck_dipper_rad must both be finite (a tuck pose) or both NaN (the "
          "kinematics' retracted arm)");
  require(tuck_gain_per_s > 0, "MachineSweepConfig.tuck_gain_per_s must be > 0");
  require(tuck_rate_radps > 0, "MachineSweepConfig.tuck_rate_radps must be > 0");
  require(tuck_tolerance_rad > 0, "MachineSweepConfig.tuck_tolerance_rad must be > 0");
  require(patch_half_size_m > 0, "MachineSweepConfig.patch_half_size_m must be > 0");
  assembler.validate();
  self_filter.validate();
  body.validate();
  detector.validate();
}

std::vector<BodyShape> machineBodyShapes(const machine::HeapKinematics& kin, const machine::MachineState& state,
                                         const MachineBodyConfig& body) {
  body.validate();
  const auto& k = kin.config();
  std::vector<BodyShape> shapes;
  Eigen::Isometry3d chassis = Eigen::Isometry3d::Identity();
  chassis.translation() = vec3(body.chassis_centre_m);
  shapes.push_back(BodyShape::box("chassis", chassis, vec3(body.chassis_half_extents_m)));
  const Eigen::Matrix3d cabin_rot = rotZ(state.cabin_yaw_rad);
  Eigen::Isometry3d cabin = Eigen::Isometry3d::Identity();
  cabin.linear() = cabin_rot;
  cabin.translation() = cabin_rot * vec3(body.cabin_centre_m);
  shapes.push_back(BodyShape::box("cabin", cabin, vec3(body.cabin_half_extents_m)));
  static const char* kLegNames[] = {"lf", "rf", "lr", "rr"};
  for (int i = 0; i < machine::kLegCount; ++i) {
    const auto leg = static_cast<machine::Leg>(i);
    const auto& ls = state.legs[static_cast<std::size_t>(i)];
    const Eigen::Vector3d hip = kin.hip(leg);
    const Eigen::Vector3d wheel = kin.wheelCenter(leg, ls.flexion_rad, ls.abduction_rad);
    shapes.push_back(BodyShape::cylinder(std::string("leg_") + kLegNames[i], hip, wheel, body.leg_radius_m));
    // Axle: the steering frame is counter-rotated by the neutral flexion so that its axis is
    // vertical at neutral; the wheel turns about its y axis.
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(ls.abduction_rad, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(ls.flexion_rad - kin.neutralFlexion(leg), Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(ls.steering_rad, Eigen::Vector3d::UnitZ()))
                                  .toRotationMatrix();
    const Eigen::Vector3d half_axle = r * Eigen::Vector3d::UnitY() * (0.5 * body.wheel_shape_width_m);
    shapes.push_back(BodyShape::cylinder(std::string("wheel_") + kLegNames[i], wheel - half_axle, wheel + half_axle,
                                         k.wheel_radius_m));
  }
  // Arm in the cabin's x-z plane (HeapKinematics header): pivot, boom end, tip, gripper.
  const double q1 = state.arm.boom_rad, q12 = state.arm.boom_rad + state.arm.dipper_rad;
  const Eigen::Vector3d pivot(k.boom_pivot_x_m, 0.0, k.boom_pivot_z_m);
  const Eigen::Vector3d elbow = pivot + k.boom_length_m * Eigen::Vector3d(std::cos(q1), 0.0, std::sin(q1));
  const Eigen::Vector3d tip =
      elbow + (k.dipper_length_m + std::max(0.0, state.arm.telescope_m)) * Eigen::Vector3d(std::cos(q12), 0.0, std::sin(q12));
  const Eigen::Vector3d head = tip - Eigen::Vector3d(0.0, 0.0, k.gripper_drop_m);
  shapes.push_back(BodyShape::cylinder("boom", cabin_rot * pivot, cabin_rot * elbow, body.boom_radius_m));
  shapes.push_back(BodyShape::cylinder("dipper", cabin_rot * elbow, cabin_rot * tip, body.dipper_radius_m));
  shapes.push_back(BodyShape::cylinder("gripper", cabin_rot * tip, cabin_rot * head, body.gripper_radius_m));
  return shapes;
}

SweepCollector::SweepCollector(const machine::HeapKinematics& kinematics, const MachineSweepConfig& config)
    : kin_(kinematics), config_(config), assembler_(config.assembler) {
  config_.validate();
}

void SweepCollector::addState(const machine::MachineState& state) {
  if (!state.valid) return;
  if (!times_.empty() && state.time_s <= times_.back()) return;  // repeated or out of order
  double yaw = state.cabin_yaw_rad;
  if (!yaws_.empty()) yaw = yaws_.back() + wrapAngle(state.cabin_yaw_rad - yaws_.back());  // unwrap
  times_.push_back(state.time_s);
  yaws_.push_back(yaw);
  states_.push_back(state);
}

double SweepCollector::yawAt(double t) const {
  if (t <= times_.front()) return yaws_.front();
  if (t >= times_.back()) return yaws_.back();
  const auto it = std::upper_bound(times_.begin(), times_.end(), t);
  const auto j = static_cast<std::size_t>(it - times_.begin());
  const double s = (t - times_[j - 1]) / (times_[j] - times_[j - 1]);
  return yaws_[j - 1] + s * (yaws_[j] - yaws_[j - 1]);
}

bool SweepCollector::addScan(const machine::LidarScan& scan) {
  if (std::find(config_.sensors.begin(), config_.sensors.end(), scan.sensor_id) == config_.sensors.end()) return false;
  if (scan.points.empty() || times_.empty()) return false;
  const bool stamped = scan.points.hasTimestamp();
  double t0 = scan.stamp_s, t1 = scan.stamp_s;
  if (stamped) {
    const auto mm = std::minmax_element(scan.points.timestamp.begin(), scan.points.timestamp.end());
    t0 = *mm.first;
    t1 = *mm.second;
  }
  if (t0 < times_.front() - 1e-6) return false;
  assembler_.setSensorExtrinsic(scan.sensor_id, scan.sensor_in_base.isometry());
  SweepScan s;
  s.sensor = scan.sensor_id;
  // Roll and pitch of the state nearest the middle of the revolution (the chassis is still).
  const double tm = 0.5 * (t0 + t1);
  const auto it = std::lower_bound(times_.begin(), times_.end(), tm);
  const auto j = std::min(static_cast<std::size_t>(it - times_.begin()), times_.size() - 1);
  // The cabin and the arm turn with the cabin LiDARs: filter them per scan in the cabin frame
  // (the extrinsic is base_T_sensor at cabin yaw 0), with the arm joints of this scan. Filtered
  // after stitching with the last state only, the arm seen during the sweep stays in the map
  // as an arc of points at the arm's radius (a tucked, near-vertical dipper looks like a stem).
  {
    machine::MachineState cab = states_[j];
    cab.cabin_yaw_rad = 0.0;
    std::vector<BodyShape> turning;
    for (auto& shape : machineBodyShapes(kin_, cab, config_.body))
      if (shape.name == "cabin" || shape.name == "boom" || shape.name == "dipper" || shape.name == "gripper")
        turning.push_back(std::move(shape));
    SelfFilter filter(config_.self_filter);
    filter.setShapes(turning);
    SelfFilterResult r = filter.filter(scan.points, scan.sensor_in_base.isometry());
    scan_filtered_ += r.removed;
    s.points = std::move(r.cloud);
  }
  if (s.points.empty()) return false;
  s.chassis_roll_rad = states_[j].imu.roll_rad;
  s.chassis_pitch_rad = states_[j].imu.pitch_rad;
  s.cabin_yaw_rad = yawAt(t0);
  s.cabin_yaw_stamp_s = t0;
  if (stamped && t1 > t0) s.cabin_yaw_rate_radps = (yawAt(t1) - yawAt(t0)) / (t1 - t0);
  scans_.push_back(std::move(s));
  return true;
}

void SweepCollector::clearScans() {
  scans_.clear();
  scan_filtered_ = 0;
}

const machine::MachineState& SweepCollector::lastState() const {
  require(!states_.empty(), "SweepCollector: no machine state recorded yet (call addState)");
  return states_.back();
}

Eigen::Isometry3d SweepCollector::mapFromLocal() const {
  const auto& base = lastState().base_pose;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = base.translation;
  t.linear() = rotZ(base.rpy().z());
  return t;
}

PointCloud SweepCollector::localMap(LocalMapReport* report, std::size_t* self_filtered) const {
  PointCloud map = assembler_.assemble(scans_, report);
  if (self_filtered) *self_filtered = 0;
  if (states_.empty() || map.empty()) return map;
  const auto& st = lastState();
  SelfFilter filter(config_.self_filter);
  filter.setShapes(machineBodyShapes(kin_, st, config_.body));
  // The map is gravity-aligned; the shapes are in `base`.
  const Eigen::Isometry3d base_T_local = assembler_.localFromBase(st.imu.roll_rad, st.imu.pitch_rad).inverse();
  SelfFilterResult r = filter.filter(map, base_T_local);
  if (self_filtered) *self_filtered = r.removed + scan_filtered_;
  return std::move(r.cloud);
}

const char* sweepStatusName(SweepStatus s) {
  switch (s) {
    case SweepStatus::Ok: return "ok";
    case SweepStatus::InvalidState: return "invalid_state";
    case SweepStatus::MachineRejected: return "machine_rejected";
    case SweepStatus::Timeout: return "timeout";
    case SweepStatus::NoScans: return "no_scans";
  }
  return "unknown";
}

namespace {
double processCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

SweepDetectionResult detectFromSweep(const SweepCollector& collector, const Eigen::Vector2d& expected_map_xy) {
  Stopwatch watch;
  const double cpu0 = processCpuSeconds();
  SweepDetectionResult res;
  const auto& cfg = collector.config();
  if (collector.scans().empty() || collector.stateCount() == 0) {
    res.sweep_status = SweepStatus::NoScans;
    res.message = "no scans of the configured sensors were collected";
    res.detection.status = DetectionStatus::EmptyInput;
    return res;
  }
  res.map_T_local = collector.mapFromLocal();
  res.expected_in_local = (res.map_T_local.inverse() * Eigen::Vector3d(expected_map_xy.x(), expected_map_xy.y(), 0.0)).head<2>();
  res.local_map = collector.localMap(&res.assembly, &res.self_filtered_points);
  TreeDetectorConfig dcfg = cfg.detector;
  const double h = cfg.patch_half_size_m;
  const Eigen::Vector2d& e = res.expected_in_local;
  dcfg.crop_box_xy_m = {e.x() - h, e.y() - h, e.x() + h, e.y() + h};
  TreeDetector detector(dcfg);
  res.detection = detector.detect(res.local_map, e);
  for (const auto& t : res.detection.trees) {
    TreeDetection m = t;
    m.position = res.map_T_local * t.position;
    m.breast_height_xy = (res.map_T_local * Eigen::Vector3d(t.breast_height_xy.x(), t.breast_height_xy.y(), 0.0)).head<2>();
    m.ellipse_angle_rad = wrapAngle(t.ellipse_angle_rad + std::atan2(res.map_T_local.linear()(1, 0), res.map_T_local.linear()(0, 0)));
    res.trees_in_map.push_back(m);
  }
  res.detect_time_s = watch.elapsedSeconds();
  res.detect_cpu_s = processCpuSeconds() - cpu0;
  return res;
}

SweepDetectionResult scanAndDetect(machine::Machine& machine, const machine::HeapKinematics& kinematics,
                                   const Eigen::Vector2d& expected_map_xy, const MachineSweepConfig& config) {
  config.validate();
  SweepDetectionResult fail;
  fail.detection.status = DetectionStatus::EmptyInput;
  machine::MachineState st = machine.state();
  if (!st.valid) {
    fail.sweep_status = SweepStatus::InvalidState;
    fail.message = "the machine has not reported a valid state";
    return fail;
  }
  SweepCollector collector(kinematics, config);
  collector.addState(st);
  // Direction of the tree in `base` (cabin yaw that faces it).
  const double base_yaw = st.base_pose.rpy().z();
  const Eigen::Vector2d rel = Eigen::Rotation2Dd(-base_yaw) * (expected_map_xy - st.base_pose.translation.head<2>());
  const double centre = std::atan2(rel.y(), rel.x());
  // Unwrapped targets near the current yaw.
  const double yaw0 = st.cabin_yaw_rad;
  const double start = yaw0 + wrapAngle(centre - config.sweep_half_angle_rad - yaw0);
  const double end = start + 2.0 * config.sweep_half_angle_rad;
  const double dt = machine.controlPeriodS();
  const int max_cycles = static_cast<int>(std::ceil(config.max_phase_s / std::max(1e-3, dt)));
  double unwrapped = yaw0;
  auto step = [&](double rate, const std::array<double, 3>& arm_velocity = {0.0, 0.0, 0.0}) -> bool {
    machine::MachineCommand cmd;  // chassis held, zero speed, arm held unless tucking
    cmd.cabin_yaw_rate_radps = rate;
    cmd.arm_velocity = arm_velocity;
    if (machine.command(cmd) == machine::CommandStatus::Rejected) return false;
    if (!machine.advance()) return false;
    st = machine.state();
    unwrapped += wrapAngle(st.cabin_yaw_rad - unwrapped);
    collector.addState(st);
    return true;
  };
  auto stopCabin = [&]() {
    for (int c = 0; c < 50 && std::abs(st.cabin_yaw_rate_radps) > 1e-3; ++c)
      if (!step(0.0)) break;
  };
  // 0. Tuck the arm (docs/perception.md): in the transport pose the dipper sweeps a circle of
  // ~3.9 m around the slew axis and hits the trunks next to the tree it is to scan.
  if (config.tuck_arm) {
    int arm_cycles = 0;
    const machine::ArmJoints retracted = kinematics.retractPose();
    const bool own_pose = std::isfinite(config.tuck_boom_rad);
    const double tuck[3] = {own_pose ? config.tuck_boom_rad : retracted.boom_rad,
                            own_pose ? config.tuck_dipper_rad : retracted.dipper_rad,
                            own_pose ? 0.0 : retracted.telescope_m};
    for (;;) {
      const double q[3] = {st.arm.boom_rad, st.arm.dipper_rad, st.arm.telescope_m};
      std::array<double, 3> v{0.0, 0.0, 0.0};
      bool done = true;
      for (int j = 0; j < 3; ++j) {
        const double e = tuck[j] - q[j];
        if (std::abs(e) > config.tuck_tolerance_rad) done = false;
        v[static_cast<std::size_t>(j)] = std::clamp(config.tuck_gain_per_s * e, -config.tuck_rate_radps, config.tuck_rate_radps);
      }
      if (done) break;
      if (!step(0.0, v)) {
        fail.sweep_status = SweepStatus::MachineRejected;
        fail.message = "the machine rejected the arm command or faulted while tucking the arm";
        return fail;
      }
      if (++arm_cycles > max_cycles) {
        step(0.0);
        fail.sweep_status = SweepStatus::Timeout;
        fail.message = "the arm did not reach the tuck pose within max_phase_s (boom " + std::to_string(st.arm.boom_rad) +
                       " rad, dipper " + std::to_string(st.arm.dipper_rad) + " rad, telescope " +
                       std::to_string(st.arm.telescope_m) + " m)";
        return fail;
      }
    }
  }
  // 1. Slew to the sweep start. A P slew on a velocity-servoed cabin stalls where the servo's
  // velocity error balances the gravity torque (a rolled chassis tilts the slew axis), so it
  // may never get within slew_tolerance_rad: a stall within slew_accept_rad is accepted.
  int cycles = 0;
  int stalled = 0;
  double integral = 0.0;
  // The integral term alone never asks for more than the slew rate.
  const double integral_cap =
      config.yaw_integral_gain_per_s2 > 0 ? config.slew_rate_radps / config.yaw_integral_gain_per_s2 : 0.0;
  const int stall_cycles = static_cast<int>(std::ceil(config.slew_stall_s / std::max(1e-3, dt)));
  while (std::abs(start - unwrapped) > config.slew_tolerance_rad || std::abs(st.cabin_yaw_rate_radps) > 0.05) {
    if (std::abs(start - unwrapped) <= config.slew_accept_rad &&
        std::abs(st.cabin_yaw_rate_radps) < config.slew_stall_rate_radps) {
      if (++stalled > stall_cycles) break;
    } else {
      stalled = 0;
    }
    const double err = start - unwrapped;
    // Integrate near the target only (no wind-up during the rate-limited part of the slew).
    if (std::abs(err) < 0.2) integral = std::clamp(integral + err * dt, -integral_cap, integral_cap);
    const double rate = std::clamp(config.slew_gain_per_s * err + config.yaw_integral_gain_per_s2 * integral,
                                   -config.slew_rate_radps, config.slew_rate_radps);
    if (!step(rate)) {
      fail.sweep_status = SweepStatus::MachineRejected;
      fail.message = "the machine rejected the cabin command or faulted while slewing";
      return fail;
    }
    if (++cycles > max_cycles) {
      const double off = unwrapped - start, rate_now = st.cabin_yaw_rate_radps;
      stopCabin();
      fail.sweep_status = SweepStatus::Timeout;
      fail.slew_error_rad = off;
      fail.message = "the cabin did not reach the sweep start within max_phase_s (yaw error " + std::to_string(off) +
                     " rad, yaw rate " + std::to_string(rate_now) + " rad/s)";
      return fail;
    }
  }
  const double slew_error = unwrapped - start;
  // 2. Sweep, collecting every revolution that starts after the sweep start.
  const double t_start = st.time_s;
  std::vector<double> last_stamp(config.sensors.size(), t_start);
  machine::LidarScan scan;
  auto poll = [&]() {
    for (std::size_t k = 0; k < config.sensors.size(); ++k) {
      if (machine.latestScan(config.sensors[k], last_stamp[k], scan)) {
        last_stamp[k] = scan.stamp_s;
        collector.addScan(scan);
      }
    }
  };
  // The sweep tracks psi_ref(t) = psi_0 + rate (t - t_0) (from where the slew ended), so the
  // cabin turns at the sweep rate on average even when its drive lags the rate command.
  cycles = 0;
  bool timed_out = false;
  const double psi0 = unwrapped;
  const double sweep_cap = config.yaw_integral_gain_per_s2 > 0
                               ? config.max_cabin_rate_radps / config.yaw_integral_gain_per_s2
                               : 0.0;
  integral = 0.0;
  while (unwrapped < end) {
    const double ref = std::min(end, psi0 + config.sweep_rate_radps * (st.time_s - t_start));
    const double err = ref - unwrapped;
    integral = std::clamp(integral + err * dt, -sweep_cap, sweep_cap);
    // Never turn backwards during the sweep (a reversal would re-scan with a different lag).
    const double rate = std::clamp(config.sweep_rate_radps + config.slew_gain_per_s * err +
                                       config.yaw_integral_gain_per_s2 * integral,
                                   0.0, config.max_cabin_rate_radps);
    if (!step(rate)) {
      fail.sweep_status = SweepStatus::MachineRejected;
      fail.message = "the machine rejected the cabin command or faulted during the sweep";
      return fail;
    }
    poll();
    if (++cycles > max_cycles) {
      timed_out = true;
      break;
    }
  }
  // 3. Stop the cabin; the revolutions finishing meanwhile still count.
  stopCabin();
  poll();
  // A sweep cut short still has scans of the part swept: detect on them, report the timeout.
  SweepDetectionResult res = detectFromSweep(collector, expected_map_xy);
  res.sweep_duration_s = st.time_s - t_start;
  res.slew_error_rad = slew_error;
  if (timed_out && res.sweep_status == SweepStatus::Ok) {
    res.sweep_status = SweepStatus::Timeout;
    res.message = "the sweep did not complete within max_phase_s (reached " +
                  std::to_string(unwrapped - start) + " of " + std::to_string(end - start) +
                  " rad); detected on the part swept";
  }
  return res;
}

}  // namespace sylva::perception
