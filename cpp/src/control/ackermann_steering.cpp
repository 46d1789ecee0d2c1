#include "sylva/control/ackermann_steering.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "qp_solver.hpp"
#include "sylva/core/error.hpp"

namespace sylva::control {

void AckermannSteeringConfig::visitFields(FieldVisitor& v) {
  v.field("center_x_m", center_x_m);
  v.field("curvature_weight", curvature_weight);
  v.field("center_weight", center_weight);
  v.field("limit_margin_rad", limit_margin_rad);
}

void AckermannSteeringConfig::validate() const {
  require(std::isfinite(center_x_m), "AckermannSteeringConfig.center_x_m must be finite");
  require(std::isfinite(curvature_weight) && curvature_weight > 0.0,
          "AckermannSteeringConfig.curvature_weight must be > 0");
  require(std::isfinite(center_weight) && center_weight > 0.0, "AckermannSteeringConfig.center_weight must be > 0");
  require(std::isfinite(limit_margin_rad) && limit_margin_rad >= 0.0,
          "AckermannSteeringConfig.limit_margin_rad must be >= 0");
}

AckermannSteering::AckermannSteering(const machine::HeapKinematics& kinematics,
                                     const AckermannSteeringConfig& config)
    : config_(config) {
  config_.validate();
  wheels_ = kinematics.neutralContactsXy();
  const double limit = kinematics.config().steering_limit_rad - config_.limit_margin_rad;
  require(limit > 0.0, "AckermannSteeringConfig.limit_margin_rad must be smaller than the steering limit");
  tan_limit_ = std::tan(limit);
  // Largest |kappa| with m = kappa x_c: |kappa (x_i - x_c)| <= t (1 - |kappa| |y_i|) for all i.
  max_curvature_ = std::numeric_limits<double>::infinity();
  for (const auto& w : wheels_) {
    const double denom = std::abs(w.x() - config_.center_x_m) + tan_limit_ * std::abs(w.y());
    if (denom > 1e-12) max_curvature_ = std::min(max_curvature_, tan_limit_ / denom);
  }
}

SteeringSolution AckermannSteering::solve(double kappa_d) const noexcept {
  SteeringSolution out;
  if (!std::isfinite(kappa_d)) kappa_d = 0.0;
  const double m_d = kappa_d * config_.center_x_m;
  // Variables x = (kappa, m). Inequalities per wheel:
  //   kappa (x_i + t y_i) - m <= t,   -kappa (x_i - t y_i) + m <= t.
  detail::QpProblem qp;
  qp.H = Eigen::Matrix2d::Zero();
  qp.H(0, 0) = 2.0 * config_.curvature_weight;
  qp.H(1, 1) = 2.0 * config_.center_weight;
  qp.g = Eigen::Vector2d(-2.0 * config_.curvature_weight * kappa_d, -2.0 * config_.center_weight * m_d);
  qp.A_in.resize(2 * machine::kLegCount, 2);
  qp.b_in.resize(2 * machine::kLegCount);
  const double t = tan_limit_;
  for (int i = 0; i < machine::kLegCount; ++i) {
    const Eigen::Vector2d& w = wheels_[static_cast<std::size_t>(i)];
    qp.A_in.row(2 * i) << w.x() + t * w.y(), -1.0;
    qp.b_in(2 * i) = t;
    qp.A_in.row(2 * i + 1) << -(w.x() - t * w.y()), 1.0;
    qp.b_in(2 * i + 1) = t;
  }
  double kappa = kappa_d;
  double m = m_d;
  const bool feasible = (qp.A_in * Eigen::Vector2d(kappa_d, m_d) - qp.b_in).maxCoeff() <= 1e-12;
  if (!feasible) {
    const detail::QpResult r = detail::solveQp(qp);
    if (r.ok) {
      kappa = r.x(0);
      m = r.x(1);
    } else {
      // Closed-form fallback: clamp the curvature with the centre where it was asked.
      out.solver_ok = false;
      kappa = std::clamp(kappa_d, -max_curvature_, max_curvature_);
      m = kappa * config_.center_x_m;
    }
    out.clamped = true;
  }
  out.curvature_radpm = kappa;
  out.center_x_m = std::abs(kappa) > 1e-12 ? m / kappa : config_.center_x_m;
  const double limit = std::atan(t) + 1e-9;
  const Eigen::Vector2d center(out.center_x_m, std::abs(kappa) > 1e-12 ? 1.0 / kappa : 0.0);
  const double base_radius = std::abs(kappa) > 1e-12 ? center.norm() : 1.0;
  for (int i = 0; i < machine::kLegCount; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Eigen::Vector2d& w = wheels_[k];
    double delta = std::atan2(kappa * w.x() - m, 1.0 - kappa * w.y());
    // Guard the numerical tolerance of the solver: never command beyond the limit.
    delta = std::clamp(delta, -limit, limit);
    out.steering_rad[k] = delta;
    out.wheel_speed_factor[k] = std::abs(kappa) > 1e-12 ? (center - w).norm() / base_radius : 1.0;
  }
  return out;
}

}  // namespace sylva::control
