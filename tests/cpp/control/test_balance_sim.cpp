#include <gtest/gtest.h>

#include <cmath>

#include "sylva/control/path_follower.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::control;

// The chassis balancer while driving along a 15 deg lateral slope (issue #5 item 2): the
// legs level the chassis that stands at 15 deg roll with held legs.
TEST(ChassisBalancerSim, LevelsTheChassisDrivingAlongA15DegSlope) {
  sim::SimulatedMachineConfig sc;
  sc.slope_deg = 15.0;
  sc.slope_azimuth_rad = -M_PI / 2;  // falls towards -y: the left side is uphill
  sc.terrain_size_m = 30.0;
  sim::SimulatedMachine machine(sc);
  ASSERT_GT(machine.state().imu.roll_rad, 0.2);
  TrackingSegment seg;
  for (int i = 0; i <= 60; ++i) seg.poses.emplace_back(0.2 * i, 0.0, 0.0);
  TrackingPath path;
  path.segments.push_back(seg);
  PathFollowerConfig cfg;
  cfg.balance_chassis = true;
  cfg.balancer.height_ref_m = 1.5;
  cfg.balance_stats_after_s = 6.0;
  cfg.pursuit.max_speed_forward_mps = 0.5;
  PathFollower follower(machine.kinematics(), cfg);
  const FollowResult r = follower.follow(machine, path);
  EXPECT_EQ(r.status, TrackingStatus::GoalReached) << trackingStatusName(r.status);
  EXPECT_GT(r.balance.samples, 500);
  EXPECT_LT(r.balance.roll_rms_rad * 180.0 / M_PI, 2.0);  // the issue: 2 deg RMS
  EXPECT_LT(r.balance.pitch_rms_rad * 180.0 / M_PI, 1.0);
  EXPECT_LT(r.balance.longest_contact_loss_max_s, 0.2);
}
