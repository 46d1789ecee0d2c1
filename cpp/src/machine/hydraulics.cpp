#include "sylva/machine/hydraulics.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "sylva/core/error.hpp"

namespace sylva::machine {

double CylinderConfig::pistonAreaM2() const { return M_PI * 0.25 * bore_m * bore_m; }
double CylinderConfig::annulusAreaM2() const { return M_PI * 0.25 * (bore_m * bore_m - rod_m * rod_m); }

double CylinderConfig::length(double q) const {
  if (linear()) return stroke_min_m + q;
  const double c = std::cos(q + offset_rad);
  return std::sqrt(std::max(1e-12, lever_a_m * lever_a_m + lever_b_m * lever_b_m - 2.0 * lever_a_m * lever_b_m * c));
}

double CylinderConfig::lengthRate(double q) const {
  if (linear()) return 1.0;
  const double rate = lever_a_m * lever_b_m * std::sin(q + offset_rad) / length(q);
  // Near a dead point the rate vanishes; keep it away from 0 so force/velocity maps stay finite.
  if (std::abs(rate) < 1e-4) return rate < 0.0 ? -1e-4 : 1e-4;
  return rate;
}

double CylinderConfig::flow(double q, double qdot) const {
  const double v = lengthRate(q) * qdot;  // rod speed, + extends
  return v >= 0.0 ? pistonAreaM2() * v : annulusAreaM2() * -v;
}

double CylinderConfig::maxForce(bool push) const {
  return max_pressure_pa * (push ? pistonAreaM2() : annulusAreaM2());
}

void CylinderConfig::visitFields(FieldVisitor& v) {
  v.field("lever_a_m", lever_a_m);
  v.field("lever_b_m", lever_b_m);
  v.field("offset_rad", offset_rad);
  v.field("bore_m", bore_m);
  v.field("rod_m", rod_m);
  v.field("stroke_min_m", stroke_min_m);
  v.field("stroke_max_m", stroke_max_m);
  v.field("max_speed_mps", max_speed_mps);
  v.field("max_pressure_pa", max_pressure_pa);
}

void CylinderConfig::validate(const std::string& name) const {
  auto positive = [&](double value, const char* field) {
    require(std::isfinite(value) && value > 0.0, name + "." + field + " must be finite and > 0 (got " +
                                                     std::to_string(value) + ")");
  };
  require(std::isfinite(lever_a_m) && lever_a_m >= 0.0, name + ".lever_a_m must be >= 0 (0 = linear cylinder)");
  if (!linear()) positive(lever_b_m, "lever_b_m");
  require(std::isfinite(offset_rad), name + ".offset_rad must be finite");
  positive(bore_m, "bore_m");
  require(std::isfinite(rod_m) && rod_m >= 0.0 && rod_m < bore_m, name + ".rod_m must be in [0, bore_m)");
  positive(stroke_min_m, "stroke_min_m");
  require(stroke_max_m > stroke_min_m, name + ".stroke_max_m must be > stroke_min_m");
  positive(max_speed_mps, "max_speed_mps");
  positive(max_pressure_pa, "max_pressure_pa");
}

void HydraulicActuatorConfig::visitFields(FieldVisitor& v) {
  v.field("delay_s", delay_s);
  v.field("time_constant_s", time_constant_s);
  v.field("max_rate", max_rate);
}

void HydraulicActuatorConfig::validate(const std::string& name) const {
  require(std::isfinite(delay_s) && delay_s >= 0.0, name + ".delay_s must be >= 0");
  require(std::isfinite(time_constant_s) && time_constant_s >= 0.0, name + ".time_constant_s must be >= 0");
  require(std::isfinite(max_rate) && max_rate > 0.0, name + ".max_rate must be > 0");
}

HydraulicActuator::HydraulicActuator(const HydraulicActuatorConfig& config, double dt_s, double initial)
    : config_(config), dt_s_(dt_s), output_(initial) {
  config_.validate("HydraulicActuatorConfig");
  require(dt_s > 0.0, "HydraulicActuator: dt_s must be > 0");
  reset(initial);
}

void HydraulicActuator::reset(double value) {
  output_ = value;
  const auto steps = static_cast<std::size_t>(std::lround(config_.delay_s / dt_s_));
  pipeline_.assign(steps, value);
}

double HydraulicActuator::step(double command) {
  double delayed = command;
  if (!pipeline_.empty()) {
    pipeline_.push_back(command);
    delayed = pipeline_.front();
    pipeline_.pop_front();
  }
  // First-order lag (exact discretisation) followed by the rate limit.
  const double alpha = config_.time_constant_s > 0.0 ? 1.0 - std::exp(-dt_s_ / config_.time_constant_s) : 1.0;
  double delta = alpha * (delayed - output_);
  const double max_delta = config_.max_rate * dt_s_;
  delta = std::clamp(delta, -max_delta, max_delta);
  output_ += delta;
  return output_;
}

}  // namespace sylva::machine
