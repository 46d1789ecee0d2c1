// State estimator: EKF on (x, y, yaw) with odometry prediction and delayed localization
// fixes, IMU roll/pitch, joints. See state_estimator.hpp and docs/mission_demo.md.
#include "sylva/mission/state_estimator.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"

namespace sylva::mission {

void StateEstimatorConfig::visitFields(FieldVisitor& v) {
  v.field("sensor_in_cabin", sensor_in_cabin);
  v.field("fix_position_sigma_m", fix_position_sigma_m);
  v.field("fix_yaw_sigma_rad", fix_yaw_sigma_rad);
  v.field("odometry_position_sigma_m_per_sqrt_s", odometry_position_sigma_m_per_sqrt_s);
  v.field("odometry_position_sigma_per_speed", odometry_position_sigma_per_speed);
  v.field("odometry_yaw_sigma_rad_per_sqrt_s", odometry_yaw_sigma_rad_per_sqrt_s);
  v.field("gate_chi2", gate_chi2);
  v.field("max_consecutive_rejections", max_consecutive_rejections);
  v.field("degraded_after_s", degraded_after_s);
  v.field("lost_after_s", lost_after_s);
  v.field("history_s", history_s);
  v.field("tilt_offset_gain", tilt_offset_gain);
  v.field("height_gain", height_gain);
  v.field("use_machine_pose_as_fix", use_machine_pose_as_fix);
  v.field("machine_fix_period_s", machine_fix_period_s);
}

void StateEstimatorConfig::validate() const {
  const std::string n = "StateEstimatorConfig.";
  require(sensor_in_cabin.size() == 6, n + "sensor_in_cabin must be [x, y, z, roll, pitch, yaw] (got " +
                                           std::to_string(sensor_in_cabin.size()) + " values)");
  for (double v : sensor_in_cabin) require(std::isfinite(v), n + "sensor_in_cabin must be finite");
  auto positive = [&](double v, const char* name) {
    require(std::isfinite(v) && v > 0.0, n + name + " must be > 0 (got " + std::to_string(v) + ")");
  };
  auto nonNegative = [&](double v, const char* name) {
    require(std::isfinite(v) && v >= 0.0, n + name + " must be >= 0 (got " + std::to_string(v) + ")");
  };
  positive(fix_position_sigma_m, "fix_position_sigma_m");
  positive(fix_yaw_sigma_rad, "fix_yaw_sigma_rad");
  positive(odometry_position_sigma_m_per_sqrt_s, "odometry_position_sigma_m_per_sqrt_s");
  nonNegative(odometry_position_sigma_per_speed, "odometry_position_sigma_per_speed");
  positive(odometry_yaw_sigma_rad_per_sqrt_s, "odometry_yaw_sigma_rad_per_sqrt_s");
  positive(gate_chi2, "gate_chi2");
  require(max_consecutive_rejections >= 1, n + "max_consecutive_rejections must be >= 1");
  positive(degraded_after_s, "degraded_after_s");
  require(std::isfinite(lost_after_s) && lost_after_s > degraded_after_s,
          n + "lost_after_s must be > degraded_after_s");
  positive(history_s, "history_s");
  require(std::isfinite(tilt_offset_gain) && tilt_offset_gain >= 0.0 && tilt_offset_gain <= 1.0,
          n + "tilt_offset_gain must be in [0, 1]");
  require(std::isfinite(height_gain) && height_gain > 0.0 && height_gain <= 1.0, n + "height_gain must be in (0, 1]");
  nonNegative(machine_fix_period_s, "machine_fix_period_s");
}

const char* toString(LocalizationStatus s) {
  switch (s) {
    case LocalizationStatus::Uninitialized: return "uninitialized";
    case LocalizationStatus::Ok: return "ok";
    case LocalizationStatus::Degraded: return "degraded";
    case LocalizationStatus::Lost: return "lost";
  }
  return "?";
}

const char* toString(FixStatus s) {
  switch (s) {
    case FixStatus::Accepted: return "accepted";
    case FixStatus::Initialized: return "initialized";
    case FixStatus::RejectedJump: return "rejected_jump";
    case FixStatus::RejectedStale: return "rejected_stale";
    case FixStatus::RejectedInvalid: return "rejected_invalid";
  }
  return "?";
}

double EstimatedState::positionSigmaM() const {
  const Eigen::Matrix2d c = covariance.topLeftCorner<2, 2>();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(c);
  return std::sqrt(std::max(0.0, es.eigenvalues().maxCoeff()));
}

namespace {

Pose3 yawRotation(double yaw) { return Pose3::fromRpy(Eigen::Vector3d::Zero(), 0.0, 0.0, yaw); }

bool finitePose(const Pose3& p) {
  return p.translation.allFinite() && p.rotation.coeffs().allFinite() && p.rotation.norm() > 0.5;
}

}  // namespace

StateEstimator::StateEstimator(StateEstimatorConfig config) : config_(std::move(config)) {
  config_.validate();
  const auto& s = config_.sensor_in_cabin;
  sensor_in_cabin_ = Pose3::fromRpy(Eigen::Vector3d(s[0], s[1], s[2]), s[3], s[4], s[5]);
  refreshPose();
}

void StateEstimator::reset(const Pose3& base_pose, double time_s) {
  require(finitePose(base_pose) && std::isfinite(time_s), "StateEstimator::reset: pose and time must be finite");
  const Eigen::Vector3d rpy = base_pose.rpy();
  x_ = Eigen::Vector3d(base_pose.translation.x(), base_pose.translation.y(), rpy.z());
  P_ = Eigen::Vector3d(config_.fix_position_sigma_m * config_.fix_position_sigma_m,
                       config_.fix_position_sigma_m * config_.fix_position_sigma_m,
                       config_.fix_yaw_sigma_rad * config_.fix_yaw_sigma_rad)
           .asDiagonal();
  z_ = base_pose.translation.z();
  history_.clear();
  // The reset pose is the first history entry, so fixes stamped at the reset time apply.
  history_.push_back({time_s, x_, P_, 0.0, 0.0, 0.0, 0.0, estimate_.cabin_yaw_rad});
  have_state_ = true;
  initialized_ = true;
  estimate_.time_s = time_s;
  estimate_.last_fix_s = time_s;
  estimate_.consecutive_rejections = 0;
  refreshPose();
  refreshStatus(time_s);
}

void StateEstimator::propagate(Eigen::Vector3d& x, Eigen::Matrix3d& P, double v, double w, double pitch,
                               double dt) const {
  const double c = std::cos(x(2)), s = std::sin(x(2)), cp = std::cos(pitch);
  x(0) += v * cp * c * dt;
  x(1) += v * cp * s * dt;
  x(2) = wrapAngle(x(2) + w * dt);
  Eigen::Matrix3d F = Eigen::Matrix3d::Identity();
  F(0, 2) = -v * cp * s * dt;
  F(1, 2) = v * cp * c * dt;
  const double sp = config_.odometry_position_sigma_m_per_sqrt_s + config_.odometry_position_sigma_per_speed * std::abs(v);
  const double sy = config_.odometry_yaw_sigma_rad_per_sqrt_s;
  const Eigen::Matrix3d Q = Eigen::Vector3d(sp * sp * dt, sp * sp * dt, sy * sy * dt).asDiagonal();
  P = F * P * F.transpose() + Q;
}

void StateEstimator::addMachineState(const machine::MachineState& state) {
  if (!state.valid || !std::isfinite(state.time_s)) return;
  if (have_state_ && state.time_s < estimate_.time_s - 1e-9) return;  // out of order: ignore
  const double dt = have_state_ ? state.time_s - estimate_.time_s : 0.0;
  const double v = std::isfinite(state.forward_speed_mps) ? state.forward_speed_mps : 0.0;
  const double w = std::isfinite(state.yaw_rate_radps) ? state.yaw_rate_radps : 0.0;
  const double imu_roll = std::isfinite(state.imu.roll_rad) ? state.imu.roll_rad : 0.0;
  const double imu_pitch = std::isfinite(state.imu.pitch_rad) ? state.imu.pitch_rad : 0.0;
  if (initialized_ && dt > 0.0) {
    propagate(x_, P_, v, w, imu_pitch, dt);
    z_ -= v * std::sin(imu_pitch) * dt;  // the base x axis points down the slope by sin(pitch)
  }
  if (dt > 0.0 || !have_state_) {
    history_.push_back({state.time_s, x_, P_, v, w, imu_pitch, dt, state.cabin_yaw_rad});
    while (history_.size() > 1 && history_.front().t_s < state.time_s - config_.history_s) history_.pop_front();
  }
  have_state_ = true;
  estimate_.time_s = state.time_s;
  estimate_.forward_speed_mps = v;
  estimate_.yaw_rate_radps = w;
  estimate_.cabin_yaw_rad = state.cabin_yaw_rad;
  estimate_.legs = state.legs;
  estimate_.arm = state.arm;
  roll_ = imu_roll;
  pitch_ = imu_pitch;
  refreshPose();
  refreshStatus(state.time_s);
}

FixResult StateEstimator::addFix(const LocalizationFix& fix) {
  FixResult r;
  const Eigen::Vector3d& unconstrained = fix.unconstrained_direction;
  const bool partial = unconstrained.squaredNorm() > 0.0;
  if (!finitePose(fix.pose) || !std::isfinite(fix.stamp_s) || !unconstrained.allFinite() ||
      (partial && !initialized_)) {
    r.status = FixStatus::RejectedInvalid;
    return r;
  }
  const double now = have_state_ ? estimate_.time_s : fix.stamp_s;
  if (fix.stamp_s < now - config_.history_s || (!history_.empty() && fix.stamp_s < history_.front().t_s - 1e-9 &&
                                                 initialized_)) {
    r.status = FixStatus::RejectedStale;
    ++estimate_.fixes_rejected;
    return r;
  }
  // The history entry at (or just before) the stamp: its state and cabin yaw.
  int k = -1;
  for (int i = static_cast<int>(history_.size()) - 1; i >= 0; --i) {
    if (history_[static_cast<std::size_t>(i)].t_s <= fix.stamp_s + 1e-9) {
      k = i;
      break;
    }
  }
  const double cabin_yaw = k >= 0 ? history_[static_cast<std::size_t>(k)].cabin_yaw : estimate_.cabin_yaw_rad;
  Pose3 base = fix.pose;
  if (fix.frame == FixFrame::SensorModule) base = fix.pose * (yawRotation(cabin_yaw) * sensor_in_cabin_).inverse();
  const Eigen::Vector3d rpy = base.rpy();
  const Eigen::Vector3d z(base.translation.x(), base.translation.y(), rpy.z());
  const double sp = fix.position_sigma_m > 0.0 ? fix.position_sigma_m : config_.fix_position_sigma_m;
  const double sy = fix.yaw_sigma_rad > 0.0 ? fix.yaw_sigma_rad : config_.fix_yaw_sigma_rad;
  const Eigen::Matrix3d R = Eigen::Vector3d(sp * sp, sp * sp, sy * sy).asDiagonal();

  auto repropagateFrom = [&](std::size_t first) {
    for (std::size_t j = first; j < history_.size(); ++j) {
      Step& st = history_[j];
      propagate(x_, P_, st.v, st.w, st.pitch, st.dt);
      st.x = x_;
      st.P = P_;
    }
  };

  if (!initialized_) {
    // The first fix starts the filter at its stamp; later odometry is replayed on top.
    x_ = z;
    P_ = R;
    z_ = base.translation.z();
    std::size_t first = 0;
    while (first < history_.size() && history_[first].t_s <= fix.stamp_s + 1e-9) ++first;
    history_.erase(history_.begin(), history_.begin() + static_cast<std::ptrdiff_t>(first));
    repropagateFrom(0);
    initialized_ = true;
    estimate_.last_fix_s = fix.stamp_s;
    ++estimate_.fixes_accepted;
    r.status = FixStatus::Initialized;
    refreshPose();
    refreshStatus(now);
    return r;
  }

  Eigen::Vector3d xs = k >= 0 ? history_[static_cast<std::size_t>(k)].x : x_;
  Eigen::Matrix3d Ps = k >= 0 ? history_[static_cast<std::size_t>(k)].P : P_;
  Eigen::Vector3d nu = z - xs;
  nu(2) = wrapAngle(nu(2));
  // The measured combinations of (x, y, yaw): all three, or for a partial fix whose
  // unconstrained direction u is mostly horizontal the position across it and the yaw. A
  // mostly vertical u (|u_xy|^2 < 1/2) leaves every horizontal direction more than half
  // of the scan's second-weakest translation information: x and y are measured.
  Eigen::MatrixXd Hm = Eigen::MatrixXd::Identity(3, 3);
  const Eigen::Vector2d u_h = unconstrained.head<2>();
  if (partial && u_h.squaredNorm() >= 0.5 * unconstrained.squaredNorm()) {
    const Eigen::Vector2d across = Eigen::Vector2d(-u_h.y(), u_h.x()).normalized();
    Hm = Eigen::MatrixXd::Zero(2, 3);
    Hm.row(0) << across.x(), across.y(), 0.0;
    Hm(1, 2) = 1.0;
  }
  const Eigen::VectorXd nu_m = Hm * nu;
  const Eigen::MatrixXd R_m = Hm * R * Hm.transpose();
  const Eigen::MatrixXd S = Hm * Ps * Hm.transpose() + R_m;
  const Eigen::MatrixXd S_inv = S.inverse();
  r.innovation = nu;
  // The 3-dof gate also for the 2-dof partial fix (99.9 % of the 2-dof innovations are
  // below 13.8): slightly permissive, never stricter.
  r.mahalanobis2 = nu_m.dot(S_inv * nu_m);
  if (r.mahalanobis2 > config_.gate_chi2 && !force_next_fix_) {
    r.status = FixStatus::RejectedJump;
    ++estimate_.consecutive_rejections;
    ++estimate_.fixes_rejected;
    refreshStatus(now);
    return r;
  }
  const Eigen::MatrixXd K = Ps * Hm.transpose() * S_inv;
  xs += K * nu_m;
  xs(2) = wrapAngle(xs(2));
  const Eigen::Matrix3d I_K = Eigen::Matrix3d::Identity() - K * Hm;
  Ps = I_K * Ps * I_K.transpose() + K * R_m * K.transpose();  // Joseph form: stays symmetric positive definite
  x_ = xs;
  P_ = Ps;
  if (k >= 0) {
    history_[static_cast<std::size_t>(k)].x = xs;
    history_[static_cast<std::size_t>(k)].P = Ps;
    repropagateFrom(static_cast<std::size_t>(k) + 1);
  }
  if (!partial) z_ += config_.height_gain * (base.translation.z() - z_);
  // IMU mounting offset: the fix's roll/pitch against the IMU's, low-pass filtered.
  const Eigen::Vector2d tilt_error(wrapAngle(rpy.x() - roll_), wrapAngle(rpy.y() - pitch_));
  tilt_offset_ += config_.tilt_offset_gain * (tilt_error - tilt_offset_);
  force_next_fix_ = false;
  estimate_.consecutive_rejections = 0;
  // Only a fix that measured x and y renews the fix age: along a partial fix's horizontal
  // unconstrained direction the position dead-reckons, so a stream of such fixes ends in
  // Degraded and Lost as no fixes would (the yaw and the position across it still improve).
  if (Hm.rows() == 3) estimate_.last_fix_s = std::max(estimate_.last_fix_s, fix.stamp_s);
  ++estimate_.fixes_accepted;
  r.status = FixStatus::Accepted;
  refreshPose();
  refreshStatus(now);
  return r;
}

const EstimatedState& StateEstimator::update(const machine::MachineState& state) {
  addMachineState(state);
  if (config_.use_machine_pose_as_fix && state.valid && (state.faults & machine::kFaultLocalizationLost) == 0u &&
      state.time_s - last_machine_fix_s_ >= config_.machine_fix_period_s - 1e-9) {
    LocalizationFix fix;
    fix.stamp_s = state.time_s;
    fix.pose = state.base_pose;
    fix.frame = FixFrame::Base;
    addFix(fix);
    last_machine_fix_s_ = state.time_s;
  }
  return estimate_;
}

void StateEstimator::refreshPose() {
  const double roll = roll_ + tilt_offset_(0);
  const double pitch = pitch_ + tilt_offset_(1);
  estimate_.base_pose = Pose3::fromRpy(Eigen::Vector3d(x_(0), x_(1), z_), roll, pitch, x_(2));
  estimate_.covariance = P_;
  estimate_.cabin_pose = estimate_.base_pose * yawRotation(estimate_.cabin_yaw_rad);
  estimate_.sensor_pose = estimate_.cabin_pose * sensor_in_cabin_;
}

void StateEstimator::refreshStatus(double now_s) {
  if (!initialized_) {
    estimate_.localization = LocalizationStatus::Uninitialized;
    return;
  }
  const double age = now_s - estimate_.last_fix_s;
  if (estimate_.consecutive_rejections >= config_.max_consecutive_rejections || age > config_.lost_after_s)
    estimate_.localization = LocalizationStatus::Lost;
  else if (age > config_.degraded_after_s)
    estimate_.localization = LocalizationStatus::Degraded;
  else
    estimate_.localization = LocalizationStatus::Ok;
}

machine::MachineState StateEstimator::fused(const machine::MachineState& state) const {
  machine::MachineState out = state;
  out.faults &= ~static_cast<std::uint32_t>(machine::kFaultLocalizationLost);
  if (initialized_) out.base_pose = estimate_.base_pose;
  if (estimate_.localization == LocalizationStatus::Lost || estimate_.localization == LocalizationStatus::Uninitialized)
    out.faults |= machine::kFaultLocalizationLost;
  return out;
}

// ---------------------------------------------------------------------------------------

EstimatingMachine::EstimatingMachine(std::shared_ptr<machine::Machine> inner, StateEstimatorConfig config,
                                     bool stop_when_lost)
    : inner_(std::move(inner)), estimator_(std::move(config)), stop_when_lost_(stop_when_lost) {
  require(inner_ != nullptr, "EstimatingMachine: the wrapped machine must not be null");
  const machine::MachineState s = inner_->state();
  estimator_.update(s);
  fused_ = estimator_.fused(s);
}

machine::CommandStatus EstimatingMachine::command(const machine::MachineCommand& command) noexcept {
  if (stopped_for_localization_ && command.mode_request != machine::MachineMode::SafeStop) {
    inner_->command(machine::MachineCommand::safeStop());
    return machine::CommandStatus::Rejected;
  }
  return inner_->command(command);
}

void EstimatingMachine::setScanLocalization(std::shared_ptr<ScanLocalization> localization,
                                            const Pose3& initial_base_pose) {
  require(localization != nullptr, "EstimatingMachine::setScanLocalization: the localization must not be null");
  require(initial_base_pose.translation.allFinite() && initial_base_pose.rotation.coeffs().allFinite(),
          "EstimatingMachine::setScanLocalization: initial_base_pose must be finite");
  scan_localization_ = std::move(localization);
  const machine::MachineState s = inner_->state();
  estimator_.reset(initial_base_pose, s.time_s);
  estimator_.addMachineState(s);
  refreshFused(s);
}

bool EstimatingMachine::awaitingStartFix() const { return scan_localization_ && !scan_localization_->localized(); }

void EstimatingMachine::refreshFused(const machine::MachineState& s) {
  fused_ = estimator_.fused(s);
  // Before its first fix (the re-localization at the start) the machine has no pose to
  // drive on: it reports no localization.
  if (awaitingStartFix()) fused_.faults |= machine::kFaultLocalizationLost;
}

bool EstimatingMachine::advance() noexcept {
  const bool ok = inner_->advance();
  try {
    const machine::MachineState s = inner_->state();
    if (scan_localization_) {
      estimator_.addMachineState(s);
      scan_localization_->step(*inner_, estimator_, s.time_s);
    } else {
      estimator_.update(s);
    }
    refreshFused(s);
    // Held like a lost machine until the first fix.
    const bool awaiting_start = awaitingStartFix();
    const bool lost = estimator_.estimate().localization == LocalizationStatus::Lost;
    if (stop_when_lost_ && (lost || awaiting_start) && !stopped_for_localization_) {
      stopped_for_localization_ = true;
      inner_->command(machine::MachineCommand::safeStop());
      if (awaiting_start) {
        logInfo("EstimatingMachine: no localization yet at t = " + std::to_string(s.time_s) +
                " s (re-localizing in the prior map): the machine is held");
      } else {
        logWarning("EstimatingMachine: localization lost at t = " + std::to_string(s.time_s) +
                   " s: safe stop (" + std::to_string(estimator_.estimate().consecutive_rejections) +
                   " fixes rejected in a row, last fix " + std::to_string(s.time_s - estimator_.estimate().last_fix_s) +
                   " s ago)");
      }
    } else if (stopped_for_localization_ && !awaiting_start &&
               estimator_.estimate().localization == LocalizationStatus::Ok) {
      stopped_for_localization_ = false;  // the next autonomous command releases the safe stop
    }
    return ok && !stopped_for_localization_;
  } catch (...) {
    return false;
  }
}

void EstimatingMachine::operatorStop(bool engaged) noexcept {
  inner_->operatorStop(engaged);
  try {
    refreshFused(inner_->state());
  } catch (...) {
  }
}

}  // namespace sylva::mission
