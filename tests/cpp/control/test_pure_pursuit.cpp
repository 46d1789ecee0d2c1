#include <gtest/gtest.h>

#include <cmath>

#include "sylva/control/pure_pursuit.hpp"
#include "sylva/core/error.hpp"

using namespace sylva;
using namespace sylva::control;

namespace {

TrackingSegment straight(Eigen::Vector2d a, Eigen::Vector2d b, DriveDirection dir, double spacing = 0.25) {
  TrackingSegment s;
  s.direction = dir;
  const Eigen::Vector2d d = b - a;
  double yaw = std::atan2(d.y(), d.x());
  if (dir == DriveDirection::Backward) yaw = wrapAngle(yaw + M_PI);
  const int n = std::max(1, static_cast<int>(std::ceil(d.norm() / spacing)));
  for (int i = 0; i <= n; ++i) {
    const Eigen::Vector2d p = a + d * (static_cast<double>(i) / n);
    s.poses.emplace_back(p.x(), p.y(), yaw);
  }
  return s;
}

struct KinematicSim {
  Pose2 pose;
  double speed = 0.0;
  double kappa = 0.0;
  double time = 0.0;
  // Time constant of the speed when the command is below it (braking); a drive that brakes
  // late or a machine rolling downhill is slower to stop than to speed up.
  double brake_time_s = 0.3;
  // First-order lags stand in for the machine dynamics.
  void step(const PurePursuitOutput& u, double dt) {
    const bool braking = std::abs(u.speed_mps) < std::abs(speed) && u.speed_mps * speed >= 0.0;
    speed += (u.speed_mps - speed) * std::min(1.0, dt / (braking ? brake_time_s : 0.3));
    kappa += (u.curvature_radpm - kappa) * std::min(1.0, dt / 0.2);
    pose.yaw_rad = wrapAngle(pose.yaw_rad + speed * kappa * dt);
    pose.x += speed * std::cos(pose.yaw_rad) * dt;
    pose.y += speed * std::sin(pose.yaw_rad) * dt;
    time += dt;
  }
};

struct RunResult {
  TrackingStatus status = TrackingStatus::Idle;
  double max_error = 0.0;
  double mean_error = 0.0;
  int cusp_waits = 0;
  Pose2 final_pose;
};

RunResult run(PurePursuit& pp, KinematicSim sim, const TrackingPath& path, double max_time = 300.0) {
  RunResult r;
  double sum = 0.0;
  int n = 0;
  TrackingStatus prev = TrackingStatus::Tracking;
  while (sim.time < max_time) {
    const auto u = pp.update(sim.pose, sim.speed, sim.time);
    if (u.status == TrackingStatus::WaitingAtCusp && prev != TrackingStatus::WaitingAtCusp) ++r.cusp_waits;
    prev = u.status;
    if (u.status == TrackingStatus::GoalReached || trackingFailed(u.status)) {
      r.status = u.status;
      break;
    }
    sim.step(u, 0.01);
    const double e = distanceToPath(path, sim.pose.translation());
    r.max_error = std::max(r.max_error, e);
    sum += e;
    ++n;
  }
  r.mean_error = n ? sum / n : 0.0;
  r.final_pose = sim.pose;
  return r;
}

}  // namespace

TEST(PurePursuit, TracksAStraightLineFromAnOffset) {
  TrackingPath path;
  path.segments.push_back(straight({0, 0}, {30, 0}, DriveDirection::Forward));
  PurePursuit pp;
  pp.setPath(path);
  KinematicSim sim;
  sim.pose = Pose2(0.0, 0.5, 0.0);
  const auto r = run(pp, sim, path);
  EXPECT_EQ(r.status, TrackingStatus::GoalReached);
  EXPECT_LT(std::abs(r.final_pose.y), 0.05);
  EXPECT_NEAR(r.final_pose.x, 30.0, 0.3);
}

TEST(PurePursuit, TracksAnArcWithSmallError) {
  TrackingPath path;
  TrackingSegment arc;
  const double radius = 10.0;
  for (int i = 0; i <= 100; ++i) {
    const double t = M_PI / 2 * i / 100.0;
    arc.poses.emplace_back(radius * std::sin(t), radius * (1 - std::cos(t)), t);
  }
  path.segments.push_back(arc);
  PurePursuit pp;
  pp.setPath(path);
  const auto r = run(pp, KinematicSim{}, path);
  EXPECT_EQ(r.status, TrackingStatus::GoalReached);
  EXPECT_LT(r.mean_error, 0.10);
}

TEST(PurePursuit, StopsAndWaitsAtCuspsThenReverses) {
  TrackingPath path;
  path.segments.push_back(straight({0, 0}, {10, 0}, DriveDirection::Forward));
  path.segments.push_back(straight({10, 0}, {3, 0}, DriveDirection::Backward));
  path.segments.push_back(straight({3, 0}, {12, 0}, DriveDirection::Forward));
  ASSERT_EQ(path.cuspCount(), 2);
  PurePursuitConfig cfg;
  cfg.cusp_wait_s = 2.0;
  PurePursuit pp(cfg);
  pp.setPath(path);
  KinematicSim sim;
  double wait_time = 0.0;
  bool reversed = false;
  TrackingStatus status = TrackingStatus::Tracking;
  while (sim.time < 200.0) {
    const auto u = pp.update(sim.pose, sim.speed, sim.time);
    status = u.status;
    if (status == TrackingStatus::GoalReached || trackingFailed(status)) break;
    if (status == TrackingStatus::WaitingAtCusp) {
      wait_time += 0.01;
      EXPECT_EQ(u.speed_mps, 0.0);
    }
    if (u.speed_mps < 0.0) reversed = true;
    sim.step(u, 0.01);
  }
  EXPECT_EQ(status, TrackingStatus::GoalReached);
  EXPECT_TRUE(reversed);
  EXPECT_GE(wait_time, 2 * 2.0 - 0.05);  // two cusps, each >= cusp_wait_s of machine time
  EXPECT_NEAR(sim.pose.x, 12.0, 0.3);
}

TEST(PurePursuit, BackwardSegmentTurning) {
  // Reverse along an arc: the machine keeps its heading opposite to the travel direction.
  TrackingPath path;
  TrackingSegment arc;
  arc.direction = DriveDirection::Backward;
  for (int i = 0; i <= 80; ++i) {
    const double t = M_PI / 2 * i / 80.0;
    // Moving along -x while heading +x, curving to y > 0.
    arc.poses.emplace_back(-10.0 * std::sin(t), 10.0 * (1 - std::cos(t)), -t);
  }
  path.segments.push_back(arc);
  PurePursuit pp;
  pp.setPath(path);
  const auto r = run(pp, KinematicSim{}, path);
  EXPECT_EQ(r.status, TrackingStatus::GoalReached);
  EXPECT_LT(r.mean_error, 0.12);
}

TEST(PurePursuit, OnePointSegmentsAndSharpCuspsDoNotThrow) {
  TrackingPath path;
  path.segments.push_back(straight({0, 0}, {6, 0}, DriveDirection::Forward));
  TrackingSegment point;
  point.direction = DriveDirection::Backward;
  point.poses.emplace_back(6.0, 0.0, 0.0);  // a degenerate segment at the cusp
  path.segments.push_back(point);
  TrackingSegment sharp;  // reverses back at 30 deg: a sharp cusp
  sharp.direction = DriveDirection::Backward;
  for (int i = 0; i <= 20; ++i) sharp.poses.emplace_back(6.0 - 0.3 * i * std::cos(0.5), 0.3 * i * std::sin(0.5), -0.5);
  path.segments.push_back(sharp);
  TrackingSegment last;
  last.direction = DriveDirection::Forward;
  last.poses.push_back(sharp.poses.back());
  path.segments.push_back(last);
  PurePursuit pp;
  EXPECT_NO_THROW(pp.setPath(path));
  const auto r = run(pp, KinematicSim{}, path, 200.0);
  // The 30 deg cusp is sharper than the 8.3 m turning radius allows: the end may be missed
  // by a little, but the run must end cleanly (goal or goal-missed signal), never throw or hang.
  EXPECT_TRUE(r.status == TrackingStatus::GoalReached || r.status == TrackingStatus::FailedGoalMissed)
      << trackingStatusName(r.status);
  EXPECT_LT((r.final_pose.translation() - sharp.poses.back().translation()).norm(), 1.5);
  // The one-point segments add no motion: the only cusp is the sharp one.
  EXPECT_EQ(r.cusp_waits, 1);
}

TEST(PurePursuit, AZeroLengthSegmentOfTheOtherDirectionIsNoCusp) {
  // Backward, a forward segment of a few millimetres (as Reeds-Shepp pieces leave), backward
  // again: one backward drive without a stop; a real 2 m forward piece is two cusps.
  TrackingPath path;
  path.segments.push_back(straight({10, 0}, {5, 0}, DriveDirection::Backward));
  TrackingSegment blip;
  blip.direction = DriveDirection::Forward;
  blip.poses = {Pose2(5.0, 0.0, 0.0), Pose2(5.002, 0.0, 0.0), Pose2(5.002, 0.0, 0.0)};
  path.segments.push_back(blip);
  path.segments.push_back(straight({5.002, 0}, {0, 0}, DriveDirection::Backward));
  PurePursuit pp;
  pp.setPath(path);
  KinematicSim sim;
  sim.pose = Pose2(10.0, 0.0, 0.0);
  double min_speed_midway = 1e9;
  RunResult r;
  TrackingStatus prev = TrackingStatus::Tracking;
  while (sim.time < 200.0) {
    const auto u = pp.update(sim.pose, sim.speed, sim.time);
    if (u.status == TrackingStatus::WaitingAtCusp && prev != TrackingStatus::WaitingAtCusp) ++r.cusp_waits;
    prev = u.status;
    if (u.status == TrackingStatus::GoalReached || trackingFailed(u.status)) {
      r.status = u.status;
      break;
    }
    if (std::abs(sim.pose.x - 5.0) < 0.5) min_speed_midway = std::min(min_speed_midway, std::abs(sim.speed));
    sim.step(u, 0.01);
  }
  EXPECT_EQ(r.status, TrackingStatus::GoalReached) << trackingStatusName(r.status);
  EXPECT_EQ(r.cusp_waits, 0);
  EXPECT_GT(min_speed_midway, 0.2);  // it drove through (slowing at the segment end), no stop
  EXPECT_NEAR(sim.pose.x, 0.0, 0.3);
  TrackingPath real;
  real.segments.push_back(straight({10, 0}, {5, 0}, DriveDirection::Backward));
  real.segments.push_back(straight({5, 0}, {7, 0}, DriveDirection::Forward));
  real.segments.push_back(straight({7, 0}, {0, 0}, DriveDirection::Backward));
  PurePursuit pp2;
  pp2.setPath(real);
  KinematicSim sim2;
  sim2.pose = Pose2(10.0, 0.0, 0.0);
  EXPECT_EQ(run(pp2, sim2, real).cusp_waits, 2);
}

TEST(PurePursuit, SinglePoseGoal) {
  TrackingPath path;
  TrackingSegment seg;
  seg.poses.emplace_back(5.0, 0.0, 0.0);
  path.segments.push_back(seg);
  PurePursuit pp;
  pp.setPath(path);
  const auto r = run(pp, KinematicSim{}, path, 100.0);
  EXPECT_EQ(r.status, TrackingStatus::GoalReached);
  EXPECT_NEAR(r.final_pose.x, 5.0, 0.3);
}

TEST(PurePursuit, AMachineThatRollsPastTheGoalIsDrivenBackOntoIt) {
  // A machine that takes 3 s to brake from creep speed rolls 0.3 m past the point where the
  // speed command went to zero before it counts as stopped; stopping the command at the
  // goal left it outside the goal tolerance (0.25 m).
  for (const DriveDirection dir : {DriveDirection::Forward, DriveDirection::Backward}) {
    const double sign = dir == DriveDirection::Forward ? 1.0 : -1.0;
    TrackingPath path;
    path.segments.push_back(straight({0, 0}, {sign * 10.0, 0}, dir));
    PurePursuit pp;
    pp.setPath(path);
    KinematicSim sim;
    sim.brake_time_s = 3.0;
    bool drove_back = false;
    double max_reversal_step = 0.0;  // change of the command per cycle while backing onto the goal
    double prev_cmd = 0.0;
    TrackingStatus status = TrackingStatus::Tracking;
    while (sim.time < 100.0) {
      const auto u = pp.update(sim.pose, sim.speed, sim.time);
      status = u.status;
      if (status == TrackingStatus::GoalReached || trackingFailed(status)) break;
      if (u.speed_mps * sign < 0.0) {
        drove_back = true;
        max_reversal_step = std::max(max_reversal_step, std::abs(u.speed_mps - prev_cmd));
      }
      prev_cmd = u.speed_mps;
      sim.step(u, 0.01);
    }
    EXPECT_LE(max_reversal_step, pp.config().max_accel_mps2 * 0.01 + 1e-9);  // the sign changes on the ramp
    EXPECT_EQ(status, TrackingStatus::GoalReached) << trackingStatusName(status);
    EXPECT_TRUE(drove_back);
    EXPECT_NEAR(sim.pose.x, sign * 10.0, 0.2);
    const PurePursuitOutput& last = pp.lastOutput();
    EXPECT_NEAR(last.goal_along_m, sign * (sim.pose.x - sign * 10.0), 0.01);
  }
}

TEST(PurePursuit, AMissAcrossThePathEndsOnTheGoalsLine) {
  // 0.8 m beside a 3 m path: pure pursuit has no distance left to steer the offset out. The
  // machine stops on the goal's line (along ~ 0) and the miss is across the path.
  TrackingPath path;
  path.segments.push_back(straight({0, 0}, {3, 0}, DriveDirection::Forward));
  PurePursuit pp;
  pp.setPath(path);
  KinematicSim sim;
  sim.pose = Pose2(0.0, 0.8, 0.0);
  const auto r = run(pp, sim, path, 100.0);
  EXPECT_EQ(r.status, TrackingStatus::FailedGoalMissed) << trackingStatusName(r.status);
  const PurePursuitOutput& last = pp.lastOutput();
  EXPECT_LT(std::abs(last.goal_along_m), 0.05);
  EXPECT_GT(last.goal_across_m, 0.25);  // left of the direction of travel (+y)
  EXPECT_NEAR(last.goal_distance_m, std::hypot(last.goal_along_m, last.goal_across_m), 1e-9);
}

TEST(PurePursuit, GoalFiguresAlongAndAcrossTheEndDirection) {
  // The path ends at (10, 0) driving towards -y: a machine at (10.3, -0.2) is 0.2 m past the
  // goal and 0.3 m to the left of the direction of travel (+x).
  TrackingPath path;
  path.segments.push_back(straight({10, 5}, {10, 0}, DriveDirection::Forward));
  PurePursuit pp;
  pp.setPath(path);
  const auto u = pp.update(Pose2(10.3, -0.2, -M_PI / 2), 0.0, 0.0);
  EXPECT_NEAR(u.goal_along_m, 0.2, 1e-9);    // 0.2 m past the goal
  EXPECT_NEAR(u.goal_across_m, 0.3, 1e-9);   // +x is left of a machine heading -y
  EXPECT_NEAR(u.goal_distance_m, std::hypot(0.3, 0.2), 1e-9);
}

TEST(PurePursuit, FailureSignals) {
  TrackingPath path;
  path.segments.push_back(straight({0, 0}, {20, 0}, DriveDirection::Forward));
  PurePursuit pp;
  pp.setPath(path);
  // Far from the path: off-path failure, zero speed.
  auto u = pp.update(Pose2(5.0, 3.0, 0.0), 0.0, 0.0);
  EXPECT_EQ(u.status, TrackingStatus::FailedOffPath);
  EXPECT_EQ(u.speed_mps, 0.0);
  // Stuck machine: no progress for longer than the timeout (machine time).
  pp.setPath(path);
  TrackingStatus s = TrackingStatus::Tracking;
  for (int i = 0; i < 2000 && !trackingFailed(s); ++i) s = pp.update(Pose2(0.0, 0.1, 0.0), 0.0, 0.01 * i).status;
  EXPECT_EQ(s, TrackingStatus::FailedNoProgress);
  // Garbage pose: no throw, zero command.
  pp.setPath(path);
  u = pp.update(Pose2(std::nan(""), 0.0, 0.0), 0.0, 0.0);
  EXPECT_EQ(u.speed_mps, 0.0);
}

TEST(PurePursuit, InvalidInput) {
  PurePursuit pp;
  EXPECT_THROW(pp.setPath(TrackingPath{}), InvalidArgument);
  TrackingPath p;
  p.segments.emplace_back();
  EXPECT_THROW(pp.setPath(p), InvalidArgument);
  PurePursuitConfig c;
  c.lookahead_max_m = 0.5;
  EXPECT_THROW(PurePursuit{c}, InvalidArgument);
  EXPECT_EQ(pp.update(Pose2(), 0.0, 0.0).status, TrackingStatus::Idle);
}

// Slip compensation: a machine crabbing (moving along x while its nose points 0.2 rad to
// the left, as when it slides downhill on a wet slope) has a slip angle of -0.2 rad, and the
// look-ahead grows by slip_lookahead_gain * 0.2; with the gain at 0 it does not.
TEST(PurePursuit, SlipAngleFromThePoseTrackLengthensTheLookahead) {
  TrackingPath path;
  path.segments.push_back(straight({0.0, 0.0}, {40.0, 0.0}, DriveDirection::Forward));
  auto lookahead_at_end = [&](double gain, double& slip) {
    PurePursuitConfig cfg;
    cfg.slip_lookahead_gain_m_per_rad = gain;
    PurePursuit pp(cfg);
    pp.setPath(path);
    PurePursuitOutput out;
    for (int i = 0; i <= 500; ++i) {  // 5 s at 1 m/s along x, yaw 0.2 rad
      const double t = 0.01 * i;
      out = pp.update(Pose2(1.0 * t, 0.0, 0.2), 1.0, t);
    }
    slip = out.slip_angle_rad;
    return (out.lookahead_point - Eigen::Vector2d(5.0, 0.0)).norm();
  };
  double slip_on = 0.0;
  double slip_off = 0.0;
  const double on = lookahead_at_end(10.0, slip_on);
  const double off = lookahead_at_end(0.0, slip_off);
  EXPECT_NEAR(slip_on, -0.2, 0.01);
  EXPECT_NEAR(slip_off, -0.2, 0.01);  // estimated either way, used only with a gain
  EXPECT_NEAR(off, 3.0, 0.05);        // 2 m + 1 s x 1 m/s
  EXPECT_NEAR(on - off, 10.0 * 0.2, 0.1);
  PurePursuitConfig bad;
  bad.slip_min_speed_mps = 0.0;
  EXPECT_THROW(PurePursuit{bad}, InvalidArgument);
}

TEST(TrackingPath, FromPosesSplitsAtCusps) {
  std::vector<Pose2> poses = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {1, 0, 0}, {0, 0, 0}, {1, 0, 0}};
  const auto path = TrackingPath::fromPosesInferDirection(poses);
  ASSERT_EQ(path.segments.size(), 3u);
  EXPECT_EQ(path.segments[0].direction, DriveDirection::Forward);
  EXPECT_EQ(path.segments[1].direction, DriveDirection::Backward);
  EXPECT_EQ(path.cuspCount(), 2);
  EXPECT_NEAR(path.length(), 5.0, 1e-12);
  EXPECT_NEAR(path.backwardLength(), 2.0, 1e-12);
  EXPECT_THROW(TrackingPath::fromPoses(poses, {1, 1}), InvalidArgument);
  const auto r = path.resampled(0.1);
  EXPECT_NEAR(r.length(), 5.0, 1e-9);
  EXPECT_GE(r.poseCount(), 50u);
}
