// HeapCanLimits from a machine description (see heap_can_machine.hpp).
#include <algorithm>
#include <cmath>

#include "sylva/hardware/heap_can_machine.hpp"

namespace sylva::hardware {
namespace {

// Largest value each command signal of config/can/heap.dbc carries, a little inside its
// range so that validate()'s open intervals hold.
constexpr double kDbcRateMax = 3.19;           // s16 at 1e-4 (rad/s, m/s)
constexpr double kDbcSteeringMax = 1.99;       // validate(): (0, 2)
constexpr double kDbcWheelSpeedMax = 31.9;     // s16 at 1e-3
constexpr double kDbcFlexionForceMax = 204600.0;  // s12 at 100 N

// The fastest the joint moves anywhere in [q_min, q_max] with its cylinder at full rod speed.
double fastestJointRate(const machine::CylinderConfig& cylinder, double q_min, double q_max) {
  if (cylinder.linear()) return cylinder.max_speed_mps;
  constexpr int kSamples = 400;
  double fastest = 0.0;
  for (int i = 0; i <= kSamples; ++i) {
    const double q = q_min + (q_max - q_min) * static_cast<double>(i) / kSamples;
    const double rate = std::abs(cylinder.lengthRate(q));
    if (rate > 1e-9) fastest = std::max(fastest, cylinder.max_speed_mps / rate);
  }
  return fastest;
}

}  // namespace

HeapCanLimits HeapCanLimits::fromKinematics(const machine::HeapKinematicsConfig& k) {
  k.validate();
  HeapCanLimits l;
  l.max_steering_rad = std::min(k.steering_limit_rad, kDbcSteeringMax);
  l.max_wheel_speed_mps = std::min(k.max_speed_mps, kDbcWheelSpeedMax);
  l.max_flexion_force_n = std::min(k.flexion_max_force_n, kDbcFlexionForceMax);
  l.max_cabin_yaw_rate_radps = std::min(k.cabin_yaw_rate_radps, kDbcRateMax);
  l.max_boom_rate_radps = std::min(fastestJointRate(k.boom_cylinder, k.boom_min_rad, k.boom_max_rad), kDbcRateMax);
  l.max_dipper_rate_radps =
      std::min(fastestJointRate(k.dipper_cylinder, k.dipper_min_rad, k.dipper_max_rad), kDbcRateMax);
  l.max_telescope_rate_mps = std::min(k.telescope_cylinder.max_speed_mps, kDbcRateMax);
  // The rotator has no rate in the kinematics: keep the default.
  l.validate();
  return l;
}

}  // namespace sylva::hardware
