#include <gtest/gtest.h>

#include <cmath>

#include "sylva/control/ackermann_steering.hpp"
#include "sylva/core/error.hpp"

using namespace sylva;
using namespace sylva::control;
using namespace sylva::machine;

namespace {
// Every wheel axle line (perpendicular to the wheel heading) passes through the centre.
double axleMiss(const HeapKinematics& k, const SteeringSolution& s) {
  const Eigen::Vector2d c(s.center_x_m, 1.0 / s.curvature_radpm);
  const auto wheels = k.neutralContactsXy();
  double worst = 0.0;
  for (std::size_t i = 0; i < wheels.size(); ++i) {
    const Eigen::Vector2d heading(std::cos(s.steering_rad[i]), std::sin(s.steering_rad[i]));
    worst = std::max(worst, std::abs((c - wheels[i]).dot(heading)));
  }
  return worst;
}
}  // namespace

TEST(AckermannSteering, StraightIsZero) {
  HeapKinematics k;
  AckermannSteering a(k);
  const auto s = a.solve(0.0);
  for (double d : s.steering_rad) EXPECT_NEAR(d, 0.0, 1e-12);
  EXPECT_FALSE(s.clamped);
  for (double f : s.wheel_speed_factor) EXPECT_DOUBLE_EQ(f, 1.0);
}

TEST(AckermannSteering, FeasibleTurnSharesOneCentre) {
  HeapKinematics k;
  AckermannSteering a(k);
  for (double radius : {8.3, -8.3, 12.0, -30.0}) {
    const auto s = a.solve(1.0 / radius);
    EXPECT_FALSE(s.clamped) << radius;
    EXPECT_NEAR(s.curvature_radpm, 1.0 / radius, 1e-12);
    EXPECT_NEAR(s.center_x_m, 0.0, 1e-9);
    EXPECT_LT(axleMiss(k, s), 1e-9);
    // Left turn: front wheels steer left, rear wheels right.
    const double sign = radius > 0 ? 1.0 : -1.0;
    EXPECT_GT(sign * s.steering_rad[0], 0.0);
    EXPECT_LT(sign * s.steering_rad[2], 0.0);
    // The inner front wheel steers more than the outer one.
    EXPECT_GT(std::abs(s.steering_rad[radius > 0 ? 0 : 1]), std::abs(s.steering_rad[radius > 0 ? 1 : 0]));
    // Outer wheels roll faster.
    EXPECT_GT(s.wheel_speed_factor[radius > 0 ? 1 : 0], s.wheel_speed_factor[radius > 0 ? 0 : 1]);
  }
}

TEST(AckermannSteering, InfeasibleTurnIsClampedByTheQpWithinLimits) {
  HeapKinematics k;
  AckermannSteering a(k);
  ASSERT_GT(a.maxCurvature(), 1.0 / 8.3);  // the planner's 8.3 m radius is feasible
  for (double kappa : {0.5, -0.5, 2.0, -10.0}) {
    const auto s = a.solve(kappa);
    EXPECT_TRUE(s.clamped);
    EXPECT_TRUE(s.solver_ok);
    for (double d : s.steering_rad) EXPECT_LE(std::abs(d), k.config().steering_limit_rad + 1e-9);
    EXPECT_LT(std::abs(s.curvature_radpm), std::abs(kappa));
    EXPECT_GT(std::abs(s.curvature_radpm), 0.9 * a.maxCurvature());
    EXPECT_EQ(s.curvature_radpm > 0, kappa > 0);
    EXPECT_LT(axleMiss(k, s), 1e-6);
  }
  // Non-finite input never throws and steers straight.
  const auto n = a.solve(std::nan(""));
  for (double d : n.steering_rad) EXPECT_EQ(d, 0.0);
}

TEST(AckermannSteering, CentreOffsetMovesTheCentre) {
  HeapKinematics k;
  AckermannSteeringConfig cfg;
  cfg.center_x_m = -1.0;
  AckermannSteering a(k, cfg);
  const auto s = a.solve(1.0 / 15.0);
  EXPECT_NEAR(s.center_x_m, -1.0, 1e-9);
  EXPECT_GT(std::abs(s.steering_rad[0]), std::abs(s.steering_rad[2]));
  cfg.curvature_weight = 0.0;
  EXPECT_THROW(AckermannSteering(k, cfg), sylva::InvalidArgument);
}
