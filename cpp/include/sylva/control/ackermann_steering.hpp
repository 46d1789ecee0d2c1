#pragma once
// Ackermann steering of HEAP's four steerable legs (paper Sec. 7.1): from a commanded
// curvature kappa = 1/R (+ left), steering angles so that every wheel points at one
// centre of rotation C = (x_c, 1/kappa) in the base frame.
//
// With wheel contact i at (x_i, y_i), delta_i = atan2(kappa x_i - m, 1 - kappa y_i) where
// m = kappa x_c. The limit |delta_i| <= delta_max is the pair of LINEAR inequalities
//   |kappa x_i - m| <= tan(delta_max) (1 - kappa y_i)
// in (kappa, m), so the nearest feasible centre is the small QP
//   min w_k (kappa - kappa_d)^2 + w_m (m - kappa_d x_c,d)^2  s.t. those 8 inequalities,
// solved with ALGLIB minqp (dense IPM). Steering rate limits are left to the actuators.
#include <array>
#include <string>

#include "sylva/core/config.hpp"
#include "sylva/machine/heap_kinematics.hpp"

namespace sylva::control {

/// Parameters of the Ackermann steering QP.
struct AckermannSteeringConfig {
  /// Desired x of the centre of rotation in the base frame: 0 puts it on the slewing
  /// axis line, so the base origin (the planned point) moves without side slip.
  double center_x_m = 0.0;
  /// Weight of the curvature error versus the centre position error in the QP (both
  /// dimensionless, relative): following the path's curvature matters most.
  double curvature_weight = 100.0;
  double center_weight = 1.0;  ///< weight of the centre position error (relative)
  /// Margin kept from the mechanical steering limit (rad).
  double limit_margin_rad = 0.01;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Steering angles for one curvature command and what was achieved.
struct SteeringSolution {
  std::array<double, machine::kLegCount> steering_rad{0.0, 0.0, 0.0, 0.0};  ///< per leg (machine::Leg order), + left
  double curvature_radpm = 0.0;  ///< achieved curvature (1/m)
  double center_x_m = 0.0;       ///< achieved centre of rotation x
  bool clamped = false;          ///< the commanded curvature was not feasible
  bool solver_ok = true;         ///< false: the QP failed and the closed form was used
  /// Per-wheel ground speed factor |C - w_i| / |C - o| (1 when driving straight).
  std::array<double, machine::kLegCount> wheel_speed_factor{1.0, 1.0, 1.0, 1.0};
};

/// Steering angles of the four legs for a commanded curvature (the wheel contacts come
/// from the kinematics at neutral flexion). Immutable; share by const reference.
class AckermannSteering {
 public:
  /// Steering of the machine `kinematics` describes; InvalidArgument for a bad config.
  explicit AckermannSteering(const machine::HeapKinematics& kinematics,
                             const AckermannSteeringConfig& config = AckermannSteeringConfig{});
  /// The steering for `curvature_radpm` (1/m, + left) with the centre of rotation nearest
  /// to the desired one. Never throws (control loop); a non-finite curvature is treated as 0.
  SteeringSolution solve(double curvature_radpm) const noexcept;
  /// Largest feasible |curvature| (1/m) with the centre at config.center_x_m.
  double maxCurvature() const { return max_curvature_; }
  /// The parameters.
  const AckermannSteeringConfig& config() const { return config_; }

 private:
  AckermannSteeringConfig config_;
  std::array<Eigen::Vector2d, machine::kLegCount> wheels_;
  double tan_limit_ = 0.0;
  double max_curvature_ = 0.0;
};

}  // namespace sylva::control
