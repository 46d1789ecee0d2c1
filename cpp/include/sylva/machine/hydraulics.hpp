#pragma once
// Hydraulic cylinders and actuators of HEAP: cylinder geometry (a cylinder between two
// pins at distances a and b from a revolute joint, or a linear telescope), flows, forces,
// and a first-order actuator model with a transport delay and a rate limit that the
// simulator uses to make joints respond like valve-controlled hydraulics.
#include <deque>
#include <string>

#include "sylva/core/config.hpp"

namespace sylva::machine {

/// One hydraulic cylinder. For a revolute joint q the cylinder spans the triangle with
/// sides `lever_a_m`, `lever_b_m` and the angle q + `offset_rad` between them:
///   l(q) = sqrt(a^2 + b^2 - 2 a b cos(q + offset)),  dl/dq = a b sin(q + offset) / l.
/// With `lever_a_m == 0` the cylinder is linear (a telescope): l(q) = stroke_min_m + q.
struct CylinderConfig {
  double lever_a_m = 1.0;        ///< pin distance from the joint axis on the proximal link
  double lever_b_m = 1.5;        ///< pin distance on the distal link
  double offset_rad = 1.5;       ///< angle between the levers at q = 0
  double bore_m = 0.16;          ///< piston diameter (M545 boom class cylinders)
  double rod_m = 0.09;           ///< rod diameter
  double stroke_min_m = 0.9;     ///< pin-to-pin length fully retracted
  double stroke_max_m = 2.5;     ///< pin-to-pin length fully extended
  double max_speed_mps = 0.3;    ///< rod speed limit (valve size)
  double max_pressure_pa = 3.5e7;  ///< relief pressure, 350 bar (M545 system pressure)

  /// Whether this is a linear (telescope) cylinder: `lever_a_m` is 0.
  bool linear() const { return lever_a_m == 0.0; }
  /// Piston-side area (m^2) from `bore_m`.
  double pistonAreaM2() const;
  /// Rod-side (annulus) area (m^2): piston area minus the rod's.
  double annulusAreaM2() const;
  /// Pin-to-pin length (m) at joint position `q` (rad; m for a linear cylinder).
  double length(double q) const;
  /// dl/dq (m/rad, or 1 for a linear cylinder) at `q`. Never 0 inside the valid range.
  double lengthRate(double q) const;
  /// Oil flow (m^3/s, >= 0) the pump must deliver to move the joint at `qdot` (rad/s, or
  /// m/s for a linear cylinder) from `q`.
  double flow(double q, double qdot) const;
  /// Largest force (N) the cylinder can push (sign +) or pull (sign -) with.
  double maxForce(bool push) const;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument, naming `name` and the field, for a field out of range.
  void validate(const std::string& name) const;
};

/// Valve-controlled hydraulic actuator for simulation: the command reaches the valve
/// after `delay_s`, then the output follows with first-order lag `time_constant_s` and
/// a rate limit `max_rate` (units of the output per second).
struct HydraulicActuatorConfig {
  double delay_s = 0.04;          ///< valve + CAN latency (HEAP low-level loop, order of 40 ms)
  double time_constant_s = 0.08;  ///< valve spool dynamics
  double max_rate = 1.0;          ///< output rate limit (units/s)

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument, naming `name` and the field, for a field out of range.
  void validate(const std::string& name) const;
};

/// Discrete-time actuator state (one per joint). Not thread-safe; step once per period.
class HydraulicActuator {
 public:
  /// An actuator of the default config, period 0.01 s, output 0.
  HydraulicActuator() = default;
  /// An actuator stepped every `dt_s` (s) starting at rest at `initial` (the output's
  /// units); InvalidArgument for a bad config or dt_s <= 0.
  HydraulicActuator(const HydraulicActuatorConfig& config, double dt_s, double initial = 0.0);
  /// Feeds the command of this period and returns the actuator output.
  double step(double command);
  /// The output after the last step.
  double output() const { return output_; }
  /// Puts the actuator at rest at `value`: output and every delayed command equal to it.
  void reset(double value);

 private:
  HydraulicActuatorConfig config_;
  double dt_s_ = 0.01;
  double output_ = 0.0;
  std::deque<double> pipeline_;
};

}  // namespace sylva::machine
