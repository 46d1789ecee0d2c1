#include "sylva/control/chassis_balancer.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

#include "qp_solver.hpp"
#include "sylva/core/error.hpp"

namespace sylva::control {

void ChassisBalancerConfig::visitFields(FieldVisitor& v) {
  v.field("roll_ref_rad", roll_ref_rad);
  v.field("pitch_ref_rad", pitch_ref_rad);
  v.field("height_ref_m", height_ref_m);
  v.field("roll_stiffness_nm_per_rad", roll_stiffness_nm_per_rad);
  v.field("roll_damping_nms_per_rad", roll_damping_nms_per_rad);
  v.field("pitch_stiffness_nm_per_rad", pitch_stiffness_nm_per_rad);
  v.field("pitch_damping_nms_per_rad", pitch_damping_nms_per_rad);
  v.field("attitude_integral_gain", attitude_integral_gain);
  v.field("height_stiffness_n_per_m", height_stiffness_n_per_m);
  v.field("height_damping_ns_per_m", height_damping_ns_per_m);
  v.field("friction_coefficient", friction_coefficient);
  v.field("min_contact_force_n", min_contact_force_n);
  v.field("regularization", regularization);
  v.field("com_x_m", com_x_m);
  v.field("com_z_m", com_z_m);
  v.field("load_feedback_gain", load_feedback_gain);
  v.field("load_filter_time_s", load_filter_time_s);
  v.field("contact_threshold_n", contact_threshold_n);
  v.field("swing_stiffness_nm_per_rad", swing_stiffness_nm_per_rad);
  v.field("swing_damping_nms_per_rad", swing_damping_nms_per_rad);
  v.field("branch_margin_rad", branch_margin_rad);
  v.field("branch_stiffness_nm_per_rad", branch_stiffness_nm_per_rad);
}

void ChassisBalancerConfig::validate() const {
  const std::string n = "ChassisBalancerConfig.";
  auto nonneg = [&](double x, const char* f) {
    require(std::isfinite(x) && x >= 0.0, n + f + " must be finite and >= 0");
  };
  require(std::isfinite(roll_ref_rad) && std::abs(roll_ref_rad) < 0.5, n + "roll_ref_rad must be in (-0.5, 0.5)");
  require(std::isfinite(pitch_ref_rad) && std::abs(pitch_ref_rad) < 0.5, n + "pitch_ref_rad must be in (-0.5, 0.5)");
  require(std::isfinite(height_ref_m) && height_ref_m > 0.0, n + "height_ref_m must be > 0");
  nonneg(roll_stiffness_nm_per_rad, "roll_stiffness_nm_per_rad");
  nonneg(roll_damping_nms_per_rad, "roll_damping_nms_per_rad");
  nonneg(pitch_stiffness_nm_per_rad, "pitch_stiffness_nm_per_rad");
  nonneg(pitch_damping_nms_per_rad, "pitch_damping_nms_per_rad");
  nonneg(attitude_integral_gain, "attitude_integral_gain");
  nonneg(height_stiffness_n_per_m, "height_stiffness_n_per_m");
  nonneg(height_damping_ns_per_m, "height_damping_ns_per_m");
  require(std::isfinite(friction_coefficient) && friction_coefficient > 0.0, n + "friction_coefficient must be > 0");
  nonneg(min_contact_force_n, "min_contact_force_n");
  require(std::isfinite(regularization) && regularization > 0.0, n + "regularization must be > 0");
  require(std::isfinite(com_x_m) && std::isfinite(com_z_m), n + "com_x_m / com_z_m must be finite");
  nonneg(load_feedback_gain, "load_feedback_gain");
  nonneg(load_filter_time_s, "load_filter_time_s");
  nonneg(contact_threshold_n, "contact_threshold_n");
  nonneg(swing_stiffness_nm_per_rad, "swing_stiffness_nm_per_rad");
  nonneg(swing_damping_nms_per_rad, "swing_damping_nms_per_rad");
  require(std::isfinite(branch_margin_rad) && branch_margin_rad >= 0.0 && branch_margin_rad < 1.0,
          n + "branch_margin_rad must be in [0, 1)");
  nonneg(branch_stiffness_nm_per_rad, "branch_stiffness_nm_per_rad");
}

ChassisBalancer::ChassisBalancer(const machine::HeapKinematics& kinematics, const ChassisBalancerConfig& config)
    : kin_(kinematics), config_(config) {
  config_.validate();
}

BalanceOutput ChassisBalancer::distribute(const Eigen::Matrix<double, 6, 1>& w,
                                          const std::array<Eigen::Vector3d, machine::kLegCount>& contacts) const noexcept {
  return distributeStance(w, contacts, {true, true, true, true});
}

BalanceOutput ChassisBalancer::distributeStance(const Eigen::Matrix<double, 6, 1>& w,
                                                const std::array<Eigen::Vector3d, machine::kLegCount>& contacts,
                                                const std::array<bool, machine::kLegCount>& stance) const noexcept {
  BalanceOutput out;
  out.stance = stance;
  out.wrench_desired = w;
  const Eigen::Vector3d com(config_.com_x_m, 0.0, config_.com_z_m);
  // A maps the 12 contact forces to the wrench about the CoM.
  Eigen::Matrix<double, 6, 12> A = Eigen::Matrix<double, 6, 12>::Zero();
  for (int i = 0; i < machine::kLegCount; ++i) {
    const Eigen::Vector3d r = contacts[static_cast<std::size_t>(i)] - com;
    A.block<3, 3>(0, 3 * i).setIdentity();
    Eigen::Matrix3d skew;
    skew << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
    A.block<3, 3>(3, 3 * i) = skew;
  }
  // Weights: forces in N, torques in N m over a ~1 m lever.
  Eigen::Matrix<double, 6, 1> s;
  s << 1.0, 1.0, 1.0, 1.0, 1.0, 1.0;
  const Eigen::Matrix<double, 6, 6> S = s.asDiagonal();
  detail::QpProblem qp;
  const double scale = 1e-4;  // keep the problem well scaled (forces of ~1e4 N)
  qp.H = 2.0 * scale * scale * (A.transpose() * S * A + config_.regularization * Eigen::Matrix<double, 12, 12>::Identity());
  qp.g = -2.0 * scale * scale * (A.transpose() * S * w);
  const double mu = config_.friction_coefficient / std::sqrt(2.0);  // inner pyramid of the cone
  qp.A_in = Eigen::MatrixXd::Zero(6 * machine::kLegCount, 12);
  qp.b_in = Eigen::VectorXd::Zero(6 * machine::kLegCount);
  for (int i = 0; i < machine::kLegCount; ++i) {
    const int c = 3 * i;
    const int r = 6 * i;
    const bool on = stance[static_cast<std::size_t>(i)];
    qp.A_in(r, c + 2) = -1.0;  // f_z >= f_min (a wheel in the air: f_z >= 0 ...)
    qp.b_in(r) = on ? -config_.min_contact_force_n : 0.0;
    qp.A_in(r + 5, c + 2) = 1.0;  // ... and f_z <= 0 (with the cone: no force at all)
    qp.b_in(r + 5) = on ? 1.0e7 : 0.0;
    qp.A_in(r + 1, c) = 1.0;   // f_x <= mu f_z
    qp.A_in(r + 1, c + 2) = -mu;
    qp.A_in(r + 2, c) = -1.0;  // -f_x <= mu f_z
    qp.A_in(r + 2, c + 2) = -mu;
    qp.A_in(r + 3, c + 1) = 1.0;
    qp.A_in(r + 3, c + 2) = -mu;
    qp.A_in(r + 4, c + 1) = -1.0;
    qp.A_in(r + 4, c + 2) = -mu;
  }
  const detail::QpResult res = detail::solveQp(qp);
  Eigen::Matrix<double, 12, 1> f;
  if (res.ok) {
    f = res.x;
    out.solver_ok = true;
  } else {
    // Fallback: the vertical load shared evenly (always feasible).
    f.setZero();
    int n_on = 0;
    for (bool on : stance) n_on += on ? 1 : 0;
    for (int i = 0; i < machine::kLegCount; ++i)
      if (stance[static_cast<std::size_t>(i)]) f(3 * i + 2) = std::max(config_.min_contact_force_n, w(2) / std::max(1, n_on));
  }
  out.wrench_achieved = A * f;
  for (int i = 0; i < machine::kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    out.contact_forces_n[u] = f.segment<3>(3 * i);
  }
  return out;
}

BalanceOutput ChassisBalancer::update(const machine::MachineState& state, double dt_s) noexcept {
  const auto& k = kin_.config();
  std::array<Eigen::Vector3d, machine::kLegCount> contacts;
  double height = 0.0;
  for (int i = 0; i < machine::kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    const machine::Leg leg = static_cast<machine::Leg>(i);
    contacts[u] = kin_.contactPoint(leg, state.legs[u].flexion_rad, state.legs[u].abduction_rad);
    height += (kin_.hip(leg).z() - contacts[u].z()) / machine::kLegCount;
  }
  const double hdot = (last_height_ >= 0.0 && dt_s > 0.0) ? (height - last_height_) / dt_s : 0.0;
  last_height_ = height;
  // Gravity in the base frame from the IMU attitude (roll, pitch); the yaw does not matter.
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(state.imu.pitch_rad, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(state.imu.roll_rad, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const Eigen::Vector3d g_base = R.transpose() * Eigen::Vector3d(0.0, 0.0, -9.81);
  const double mass = k.totalMassKg();
  Eigen::Matrix<double, 6, 1> w;
  w.head<3>() = -mass * g_base;
  w(2) += config_.height_stiffness_n_per_m * (config_.height_ref_m - height) - config_.height_damping_ns_per_m * hdot;
  const auto& omega = state.imu.angular_velocity_radps;
  const double e_roll = config_.roll_ref_rad - state.imu.roll_rad;
  const double e_pitch = config_.pitch_ref_rad - state.imu.pitch_rad;
  if (dt_s > 0.0 && std::isfinite(e_roll) && std::isfinite(e_pitch)) {
    // Bounded integrators (anti wind-up): at most 0.5 rad s of accumulated error.
    roll_integral_ = std::clamp(roll_integral_ + e_roll * dt_s, -0.5, 0.5);
    pitch_integral_ = std::clamp(pitch_integral_ + e_pitch * dt_s, -0.5, 0.5);
  }
  w(3) = config_.roll_stiffness_nm_per_rad * e_roll + config_.attitude_integral_gain * roll_integral_ -
         config_.roll_damping_nms_per_rad * omega[0];
  w(4) = config_.pitch_stiffness_nm_per_rad * e_pitch + config_.attitude_integral_gain * pitch_integral_ -
         config_.pitch_damping_nms_per_rad * omega[1];
  w(5) = 0.0;
  std::array<bool, machine::kLegCount> stance{};
  for (int i = 0; i < machine::kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    stance[u] = !(state.legs[u].contact_force_n < config_.contact_threshold_n);  // NaN counts as contact
  }
  BalanceOutput out = distributeStance(w, contacts, stance);
  out.height_m = height;
  for (int i = 0; i < machine::kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    const machine::Leg leg = static_cast<machine::Leg>(i);
    const double fl = state.legs[u].flexion_rad;
    const double fdot = (have_last_flexion_ && dt_s > 0.0) ? (fl - last_flexion_[u]) / dt_s : 0.0;
    last_flexion_[u] = fl;
    double tau = 0.0;
    if (stance[u]) {
      const Eigen::Vector3d r = contacts[u] - kin_.hip(leg);
      const Eigen::Vector3d& f = out.contact_forces_n[u];
      tau = r.x() * f.z() - r.z() * f.x();  // leg statics: tau_act = -(r x f)_y
      const double load = state.legs[u].contact_force_n;
      if (config_.load_feedback_gain > 0.0 && std::isfinite(load)) {
        // Contact-aware law (see load_feedback_gain); no estimate (NaN) = open loop.
        const double a = have_load_ ? dt_s / (config_.load_filter_time_s + dt_s) : 1.0;
        load_filtered_[u] += a * (load - load_filtered_[u]);
        tau += r.x() * config_.load_feedback_gain * (f.z() - load_filtered_[u]);
      }
    } else {
      // Swing: back towards the neutral flexion (the wheel goes down to find the ground).
      tau = config_.swing_stiffness_nm_per_rad * (kin_.neutralFlexion(leg) - fl) - config_.swing_damping_nms_per_rad * fdot;
    }
    // Branch guard: keep the leg on its side of vertical (see branch_margin_rad).
    const double f0 = kin_.neutralFlexion(leg);
    if (f0 < 0.0 && fl > -config_.branch_margin_rad)
      tau += config_.branch_stiffness_nm_per_rad * (-config_.branch_margin_rad - fl) - config_.swing_damping_nms_per_rad * std::max(0.0, fdot);
    if (f0 > 0.0 && fl < config_.branch_margin_rad)
      tau += config_.branch_stiffness_nm_per_rad * (config_.branch_margin_rad - fl) - config_.swing_damping_nms_per_rad * std::min(0.0, fdot);
    out.flexion_force_n[u] = std::clamp(tau / k.flexion_lever_m, -k.flexion_max_force_n, k.flexion_max_force_n);
  }
  have_last_flexion_ = true;
  have_load_ = true;
  return out;
}

void ChassisBalancer::reset() {
  last_height_ = -1.0;
  have_last_flexion_ = false;
  have_load_ = false;
  load_filtered_.fill(0.0);
  roll_integral_ = 0.0;
  pitch_integral_ = 0.0;
}

void ChassisBalancer::apply(const BalanceOutput& out, machine::MachineCommand& command) {
  command.flexion_force_n = out.flexion_force_n;
  command.hold_legs = false;
}

// ---------------------------------------------------------------- BalanceMonitor

BalanceMonitor::BalanceMonitor(const machine::HeapKinematics& kinematics, double contact_threshold_n)
    : kin_(kinematics), threshold_n_(contact_threshold_n) {
  require(std::isfinite(contact_threshold_n) && contact_threshold_n >= 0.0,
          "BalanceMonitor: contact_threshold_n must be finite and >= 0");
  reset();
}

void BalanceMonitor::reset() {
  s_ = BalanceStats{};
  s_.min_contact_force_n.fill(std::numeric_limits<double>::infinity());
  s_.flexion_min_rad.fill(std::numeric_limits<double>::infinity());
  s_.flexion_max_rad.fill(-std::numeric_limits<double>::infinity());
  s_.height_min_m = std::numeric_limits<double>::infinity();
  s_.height_max_m = -std::numeric_limits<double>::infinity();
  sum_roll2_ = 0.0;
  sum_pitch2_ = 0.0;
  loss_now_s_.fill(0.0);
}

void BalanceMonitor::add(const machine::MachineState& state, double dt_s, const BalanceOutput* out) noexcept {
  if (!(dt_s > 0.0) || !std::isfinite(state.imu.roll_rad) || !std::isfinite(state.imu.pitch_rad)) return;
  const auto& k = kin_.config();
  ++s_.samples;
  s_.duration_s += dt_s;
  sum_roll2_ += state.imu.roll_rad * state.imu.roll_rad;
  sum_pitch2_ += state.imu.pitch_rad * state.imu.pitch_rad;
  s_.roll_max_abs_rad = std::max(s_.roll_max_abs_rad, std::abs(state.imu.roll_rad));
  s_.pitch_max_abs_rad = std::max(s_.pitch_max_abs_rad, std::abs(state.imu.pitch_rad));
  double height = 0.0;
  bool stop = false;
  bool vertical = false;
  for (int i = 0; i < machine::kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    const machine::Leg leg = static_cast<machine::Leg>(i);
    const auto& l = state.legs[u];
    height += (kin_.hip(leg).z() - kin_.contactPoint(leg, l.flexion_rad, l.abduction_rad).z()) / machine::kLegCount;
    s_.min_contact_force_n[u] = std::min(s_.min_contact_force_n[u], l.contact_force_n);
    s_.max_contact_force_n[u] = std::max(s_.max_contact_force_n[u], l.contact_force_n);
    loss_now_s_[u] = l.contact_force_n < threshold_n_ ? loss_now_s_[u] + dt_s : 0.0;
    s_.longest_contact_loss_s[u] = std::max(s_.longest_contact_loss_s[u], loss_now_s_[u]);
    s_.longest_contact_loss_max_s = std::max(s_.longest_contact_loss_max_s, s_.longest_contact_loss_s[u]);
    s_.max_flexion_force_n[u] = std::max(s_.max_flexion_force_n[u], std::abs(l.flexion_force_n));
    s_.max_flexion_force_ratio = std::max(s_.max_flexion_force_ratio, std::abs(l.flexion_force_n) / k.flexion_max_force_n);
    s_.flexion_min_rad[u] = std::min(s_.flexion_min_rad[u], l.flexion_rad);
    s_.flexion_max_rad[u] = std::max(s_.flexion_max_rad[u], l.flexion_rad);
    if (l.flexion_rad < k.flexion_min_rad + 0.02 || l.flexion_rad > k.flexion_max_rad - 0.02) stop = true;
    if (std::abs(l.flexion_rad) < 0.1) vertical = true;
  }
  s_.height_min_m = std::min(s_.height_min_m, height);
  s_.height_max_m = std::max(s_.height_max_m, height);
  if (stop) ++s_.flexion_stop_cycles;
  if (vertical) ++s_.vertical_leg_cycles;
  if (out != nullptr) {
    if (!out->solver_ok) ++s_.solver_failures;
    bool saturated = false;
    for (double f : out->flexion_force_n)
      if (std::abs(f) >= k.flexion_max_force_n * (1.0 - 1e-9)) saturated = true;
    if (saturated) ++s_.force_saturated_cycles;
    // The constraints (unilateral contacts, friction, minimum load) bind when the
    // achieved attitude torque falls well short of a sizeable desired one.
    for (int a = 3; a <= 4; ++a) {
      const double want = out->wrench_desired(a);
      if (std::abs(want) > 1.0e4 && out->wrench_achieved(a) * want < 0.5 * want * want) {
        ++s_.wrench_shortfall_cycles;
        break;
      }
    }
  }
}

BalanceStats BalanceMonitor::stats() const {
  BalanceStats s = s_;
  if (s.samples > 0) {
    s.roll_rms_rad = std::sqrt(sum_roll2_ / s.samples);
    s.pitch_rms_rad = std::sqrt(sum_pitch2_ / s.samples);
  } else {
    s.min_contact_force_n.fill(0.0);
    s.flexion_min_rad.fill(0.0);
    s.flexion_max_rad.fill(0.0);
    s.height_min_m = 0.0;
    s.height_max_m = 0.0;
  }
  return s;
}

}  // namespace sylva::control
