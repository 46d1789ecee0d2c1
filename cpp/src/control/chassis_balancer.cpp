#include "sylva/control/chassis_balancer.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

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
}

ChassisBalancer::ChassisBalancer(const machine::HeapKinematics& kinematics, const ChassisBalancerConfig& config)
    : kin_(kinematics), config_(config) {
  config_.validate();
}

BalanceOutput ChassisBalancer::distribute(const Eigen::Matrix<double, 6, 1>& w,
                                          const std::array<Eigen::Vector3d, machine::kLegCount>& contacts) const noexcept {
  BalanceOutput out;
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
  qp.A_in = Eigen::MatrixXd::Zero(5 * machine::kLegCount, 12);
  qp.b_in = Eigen::VectorXd::Zero(5 * machine::kLegCount);
  for (int i = 0; i < machine::kLegCount; ++i) {
    const int c = 3 * i;
    const int r = 5 * i;
    qp.A_in(r, c + 2) = -1.0;  // f_z >= f_min
    qp.b_in(r) = -config_.min_contact_force_n;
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
    for (int i = 0; i < machine::kLegCount; ++i) f(3 * i + 2) = std::max(config_.min_contact_force_n, w(2) / 4.0);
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
  BalanceOutput out = distribute(w, contacts);
  out.height_m = height;
  for (int i = 0; i < machine::kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    const Eigen::Vector3d r = contacts[u] - kin_.hip(static_cast<machine::Leg>(i));
    const Eigen::Vector3d& f = out.contact_forces_n[u];
    const double tau = r.x() * f.z() - r.z() * f.x();  // leg statics: tau_act = -(r x f)_y
    out.flexion_force_n[u] = std::clamp(tau / k.flexion_lever_m, -k.flexion_max_force_n, k.flexion_max_force_n);
  }
  return out;
}

void ChassisBalancer::apply(const BalanceOutput& out, machine::MachineCommand& command) {
  command.flexion_force_n = out.flexion_force_n;
  command.hold_legs = false;
}

}  // namespace sylva::control
