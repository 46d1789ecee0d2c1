// The follower on the planner's full-lock arcs: the plans' arcs are at the machine's turning
// radius (MachineModel::turning_radius_m), so the follower must steer tighter than that to
// pull back an error outside such an arc. Driven on the MuJoCo machine (flat, dry ground).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "sylva/control/path_follower.hpp"
#include "sylva/core/error.hpp"
#include "sylva/machine/machine_model.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::control;

namespace {

struct Arc {
  DriveDirection direction;
  double curvature_radpm;  ///< + left
  double length_m;
};

// Exact circular arcs from (0, 0, 0), sampled every 0.1 m; a new segment at each direction change.
TrackingPath arcsPath(const std::vector<Arc>& arcs) {
  TrackingPath path;
  Pose2 q(0.0, 0.0, 0.0);
  for (const Arc& a : arcs) {
    if (path.segments.empty() || path.segments.back().direction != a.direction) {
      TrackingSegment seg;
      seg.direction = a.direction;
      seg.poses.push_back(q);
      path.segments.push_back(seg);
    }
    const int n = static_cast<int>(std::ceil(a.length_m / 0.1));
    const double sign = a.direction == DriveDirection::Forward ? 1.0 : -1.0;
    for (int i = 0; i < n; ++i) {
      const double ds = sign * a.length_m / n;
      const double yaw = q.yaw_rad + a.curvature_radpm * ds;
      q = Pose2(q.x + (std::sin(yaw) - std::sin(q.yaw_rad)) / a.curvature_radpm,
                q.y - (std::cos(yaw) - std::cos(q.yaw_rad)) / a.curvature_radpm, yaw);
      path.segments.back().poses.push_back(q);
    }
  }
  return path;
}

FollowResult drive(const TrackingPath& path, const PathFollowerConfig& cfg) {
  sim::SimulatedMachineConfig sc;
  sc.terrain_size_m = 60.0;
  sim::SimulatedMachine machine(sc);
  PathFollower follower(machine.kinematics(), cfg);
  return follower.follow(machine, path);
}

}  // namespace

// A reverse and a forward S of two quarter circles at full lock (the lattice's primitives and
// the Reeds-Shepp words of the plans are these arcs): the steering swings from full lock one
// way to the other at its rate at the inflection, and the follower pulls the machine back on
// the second arc. With the curvature capped at the plan's own (the old default, 1/8.3 m) it
// cannot: the machine stays outside the arc and stops beyond the goal tolerance
// (failed_goal_missed, 0.37 m / 0.39 m off). Trackable within 0.3 m (measured 0.21 / 0.25 m,
// the transient at the inflection) and ending within the goal tolerance.
TEST(PathFollowerHeadroom, TracksFullLockSCurvesAtTheMachinesTurningRadius) {
  const double rho = machine::MachineModel::heapDefault().turning_radius_m;
  const double quarter = M_PI / 2.0 * rho;
  for (const DriveDirection dir : {DriveDirection::Backward, DriveDirection::Forward}) {
    const TrackingPath path = arcsPath({{dir, 1.0 / rho, quarter}, {dir, -1.0 / rho, quarter}});
    PathFollowerConfig cfg;
    cfg.record = false;
    const FollowResult r = drive(path, cfg);
    const char* name = dir == DriveDirection::Forward ? "forward" : "backward";
    EXPECT_EQ(r.status, TrackingStatus::GoalReached) << name << ": " << trackingStatusName(r.status);
    EXPECT_LT(r.max_error_m, 0.3) << name;
    EXPECT_LT(r.final_position_error_m, cfg.pursuit.goal_tolerance_m) << name;
  }
}

// A half circle at full lock: on the old cap the follower can only hold the arc's curvature,
// so the error it enters with stays (mean 0.066 m); with the headroom it closes (0.011 m).
TEST(PathFollowerHeadroom, HoldsAFullLockArcClose) {
  const double rho = machine::MachineModel::heapDefault().turning_radius_m;
  const TrackingPath path = arcsPath({{DriveDirection::Forward, 1.0 / rho, M_PI * rho}});
  PathFollowerConfig cfg;
  cfg.record = false;
  const FollowResult r = drive(path, cfg);
  EXPECT_EQ(r.status, TrackingStatus::GoalReached) << trackingStatusName(r.status);
  EXPECT_LT(r.mean_error_m, 0.03);
}

// The cap is the steering's limit, not a second copy of the planner's turning radius; a
// positive PurePursuitConfig cap below it is kept; one above it is lowered to it.
TEST(PathFollowerHeadroom, CapsTheCurvatureAtTheSteeringsLimit) {
  const machine::HeapKinematics kin{machine::HeapKinematicsConfig{}};
  PathFollowerConfig cfg;
  const PathFollower by_default(kin, cfg);
  EXPECT_DOUBLE_EQ(by_default.maxCurvature(), by_default.steering().maxCurvature());
  EXPECT_GT(by_default.maxCurvature(), 1.0 / machine::MachineModel::heapDefault().turning_radius_m);
  cfg.pursuit.max_curvature_radpm = 0.1;
  EXPECT_DOUBLE_EQ(PathFollower(kin, cfg).maxCurvature(), 0.1);
  cfg.pursuit.max_curvature_radpm = 10.0;
  EXPECT_DOUBLE_EQ(PathFollower(kin, cfg).maxCurvature(), by_default.steering().maxCurvature());
  cfg.pursuit.max_curvature_radpm = -1.0;
  EXPECT_THROW(PathFollower(kin, cfg), InvalidArgument);
}

// The curvature a reversal of full-lock arcs needs: the arcs' own plus the answer to the
// steering swing's heading error; HEAP's 8.3 m needs 0.153 1/m, within the steering's 0.215.
TEST(PathFollowerHeadroom, CurvatureNeededOnFullLockArcs) {
  const machine::HeapKinematics kin{machine::HeapKinematicsConfig{}};
  const PathFollower follower(kin, PathFollowerConfig{});
  const double rho = machine::MachineModel::heapDefault().turning_radius_m;
  const double needed = follower.curvatureNeededOnFullLockArcs(rho);
  EXPECT_GT(needed, 1.0 / rho + 0.02);
  EXPECT_LT(needed, follower.maxCurvature());
  EXPECT_NEAR(needed, 0.153, 0.005);
  // Tighter arcs need more: at 4.7 m more than the steering has.
  EXPECT_GT(follower.curvatureNeededOnFullLockArcs(4.7), follower.maxCurvature());
  EXPECT_THROW(follower.curvatureNeededOnFullLockArcs(0.0), InvalidArgument);
}
