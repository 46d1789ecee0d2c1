#include <gtest/gtest.h>

#include <cmath>

#include "sylva/control/path_follower.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::control;

namespace {
// Drives a straight path along +x of `length_m` at 0.5 m/s with the chassis balancer on
// (height 1.5 m), the balance figures taken from `stats_after_s` on.
FollowResult driveStraightBalanced(sim::SimulatedMachine& machine, double length_m, double stats_after_s,
                                   double timeout_s) {
  TrackingSegment seg;
  const int n = static_cast<int>(std::lround(length_m / 0.2));
  for (int i = 0; i <= n; ++i) seg.poses.emplace_back(0.2 * i, 0.0, 0.0);
  TrackingPath path;
  path.segments.push_back(seg);
  PathFollowerConfig cfg;
  cfg.balance_chassis = true;
  cfg.balancer.height_ref_m = 1.5;
  cfg.balance_stats_after_s = stats_after_s;
  cfg.pursuit.max_speed_forward_mps = 0.5;
  cfg.timeout_s = timeout_s;
  PathFollower follower(machine.kinematics(), cfg);
  return follower.follow(machine, path);
}
}  // namespace

// The chassis balancer while driving along a 15 deg lateral slope (`sylva eval balance`): the
// legs level the chassis that stands at 15 deg roll with held legs.
TEST(ChassisBalancerSim, LevelsTheChassisDrivingAlongA15DegSlope) {
  sim::SimulatedMachineConfig sc;
  sc.slope_deg = 15.0;
  sc.slope_azimuth_rad = -M_PI / 2;  // falls towards -y: the left side is uphill
  sc.terrain_size_m = 30.0;
  sim::SimulatedMachine machine(sc);
  ASSERT_GT(machine.state().imu.roll_rad, 0.2);
  const FollowResult r = driveStraightBalanced(machine, 12.0, 6.0, PathFollowerConfig{}.timeout_s);
  EXPECT_EQ(r.status, TrackingStatus::GoalReached) << trackingStatusName(r.status);
  EXPECT_GT(r.balance.samples, 500);
  EXPECT_LT(r.balance.roll_rms_rad * 180.0 / M_PI, 2.0);  // the issue: 2 deg RMS
  EXPECT_LT(r.balance.pitch_rms_rad * 180.0 / M_PI, 1.0);
  EXPECT_LT(r.balance.longest_contact_loss_max_s, 0.2);
}

// Over a 0.4 m stump in the left wheels' track (`sylva eval balance`): the
// contact-aware leg law keeps every wheel on the ground (open-loop force tracking left the
// left rear wheel in the air for 1.0 s while the left front wheel climbed the stump).
TEST(ChassisBalancerSim, KeepsEveryWheelOnTheGroundOverA04mStump) {
  machine::HeapKinematics kin;
  sim::SimulatedMachineConfig sc;
  const double y_left = kin.contactPoint(machine::Leg::LeftFront, kin.neutralFlexion(machine::Leg::LeftFront)).y();
  sc.extra_cylinders = {8.0, y_left, 0.35, 0.4};
  sc.terrain_size_m = 52.0;
  sc.terrain_resolution_m = 0.4;
  sim::SimulatedMachine machine(sc);
  const FollowResult r = driveStraightBalanced(machine, 16.0, 5.0, 120.0);
  EXPECT_EQ(r.status, TrackingStatus::GoalReached) << trackingStatusName(r.status);
  EXPECT_LT(r.balance.roll_rms_rad * 180.0 / M_PI, 2.0);
  EXPECT_LT(r.balance.pitch_rms_rad * 180.0 / M_PI, 2.0);
  EXPECT_LT(r.balance.longest_contact_loss_max_s, 0.2);
  EXPECT_LT(r.max_error_m, 0.3);
}
