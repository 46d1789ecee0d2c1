// HeapCanLimits::fromKinematics: the bus clamps to the machine file's limits.
#include <gtest/gtest.h>

#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/hardware/heap_can_machine.hpp"

using sylva::hardware::HeapCanLimits;
using sylva::machine::HeapKinematicsConfig;

TEST(HeapCanLimits, FromKinematicsTakesTheMachineLimits) {
  const HeapKinematicsConfig k = HeapKinematicsConfig::heapDefault();
  const HeapCanLimits l = HeapCanLimits::fromKinematics(k);
  EXPECT_DOUBLE_EQ(l.max_steering_rad, k.steering_limit_rad);
  EXPECT_DOUBLE_EQ(l.max_wheel_speed_mps, k.max_speed_mps);
  EXPECT_DOUBLE_EQ(l.max_cabin_yaw_rate_radps, k.cabin_yaw_rate_radps);
  EXPECT_DOUBLE_EQ(l.max_telescope_rate_mps, k.telescope_cylinder.max_speed_mps);
  // 400 kN does not fit the s12 x 100 N LegForceCommand signal: capped to what the DBC carries.
  EXPECT_GT(k.flexion_max_force_n, 204700.0);
  EXPECT_LT(l.max_flexion_force_n, 204700.0);
  EXPECT_GT(l.max_flexion_force_n, 200000.0);
}

TEST(HeapCanLimits, ArmRatesAreTheFastestTheCylinderAllowsInTheRange) {
  const HeapKinematicsConfig k = HeapKinematicsConfig::heapDefault();
  const HeapCanLimits l = HeapCanLimits::fromKinematics(k);
  // Never slower than the cylinder permits anywhere in the range (else the bus would clamp a
  // trajectory that respects the exact limit) ...
  for (double q = k.boom_min_rad; q <= k.boom_max_rad; q += 0.05) {
    EXPECT_GE(l.max_boom_rate_radps + 1e-9,
              std::min(3.19, k.boom_cylinder.max_speed_mps / std::abs(k.boom_cylinder.lengthRate(q))));
  }
  for (double q = k.dipper_min_rad; q <= k.dipper_max_rad; q += 0.05) {
    EXPECT_GE(l.max_dipper_rate_radps + 1e-9,
              std::min(3.19, k.dipper_cylinder.max_speed_mps / std::abs(k.dipper_cylinder.lengthRate(q))));
  }
  // ... and attained somewhere (the limit is the maximum, not an arbitrary bound).
  double best = 0.0;
  for (double q = k.boom_min_rad; q <= k.boom_max_rad; q += 0.001)
    best = std::max(best, k.boom_cylinder.max_speed_mps / std::abs(k.boom_cylinder.lengthRate(q)));
  EXPECT_NEAR(l.max_boom_rate_radps, std::min(best, 3.19), 0.01 * best);
  // A slower boom cylinder gives a proportionally slower bus limit.
  HeapKinematicsConfig slow = k;
  slow.boom_cylinder.max_speed_mps *= 0.5;
  EXPECT_NEAR(HeapCanLimits::fromKinematics(slow).max_boom_rate_radps, 0.5 * l.max_boom_rate_radps, 1e-6);
}

TEST(HeapCanLimits, FromKinematicsRejectsAnInvalidMachine) {
  HeapKinematicsConfig k = HeapKinematicsConfig::heapDefault();
  k.cabin_yaw_rate_radps = -1.0;
  EXPECT_THROW(HeapCanLimits::fromKinematics(k), sylva::InvalidArgument);
}
