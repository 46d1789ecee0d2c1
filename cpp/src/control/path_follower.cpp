#include "sylva/control/path_follower.hpp"

#include <algorithm>
#include <cmath>

#include "sylva/core/error.hpp"

namespace sylva::control {

void PathFollowerConfig::visitFields(FieldVisitor& v) {
  v.nested("pursuit", pursuit);
  v.nested("steering", steering);
  v.field("timeout_s", timeout_s);
  v.field("record", record);
  v.field("record_every", record_every);
  v.field("balance_chassis", balance_chassis);
  v.nested("balancer", balancer);
  v.field("balance_stats_after_s", balance_stats_after_s);
}

void PathFollowerConfig::validate() const {
  pursuit.validate();
  steering.validate();
  require(std::isfinite(timeout_s) && timeout_s > 0.0, "PathFollowerConfig.timeout_s must be > 0");
  require(record_every >= 1, "PathFollowerConfig.record_every must be >= 1");
  balancer.validate();
  require(std::isfinite(balance_stats_after_s) && balance_stats_after_s >= 0.0,
          "PathFollowerConfig.balance_stats_after_s must be >= 0");
}

namespace {
// The pursuit's configuration with its curvature cap at the steering's limit (or at its own
// positive cap when lower). The planner's arcs are at the machine's turning radius; the
// follower needs curvature beyond them to pull an error back outside a full-lock arc, and the
// steering has it (HEAP: 1/4.65 m against the plan's 1/8.3 m).
PurePursuitConfig cappedAtSteering(PurePursuitConfig pursuit, const AckermannSteering& steering) {
  const double limit = steering.maxCurvature();
  if (std::isfinite(limit) && (!(pursuit.max_curvature_radpm > 0.0) || pursuit.max_curvature_radpm > limit))
    pursuit.max_curvature_radpm = limit;
  return pursuit;
}
}  // namespace

PathFollower::PathFollower(const machine::HeapKinematics& kinematics, const PathFollowerConfig& config)
    : config_(config),
      steering_(kinematics, config.steering),
      pursuit_(cappedAtSteering(config.pursuit, steering_)),
      kin_(kinematics),
      balancer_(kinematics, config.balancer) {
  config_.validate();
}

double PathFollower::curvatureNeededOnFullLockArcs(double turning_radius_m) const {
  require(std::isfinite(turning_radius_m) && turning_radius_m > 0.0,
          "PathFollower::curvatureNeededOnFullLockArcs: turning_radius_m must be finite and > 0");
  const double kappa = 1.0 / turning_radius_m;
  const SteeringSolution lock = steering_.solve(kappa);
  double delta = 0.0;
  for (const double d : lock.steering_rad) delta = std::max(delta, std::abs(d));
  const double swing_s = 2.0 * delta / kin_.config().steering_rate_radps;
  const PurePursuitConfig& p = pursuit_.config();
  const double v = std::min(std::max(p.max_speed_forward_mps, p.max_speed_backward_mps),
                            std::sqrt(p.max_lateral_accel_mps2 * turning_radius_m));
  const double lookahead = std::clamp(p.lookahead_base_m + p.lookahead_gain_s * v, p.lookahead_min_m, p.lookahead_max_m);
  const double heading_error = v * swing_s * kappa / 4.0;
  return kappa + 2.0 * std::sin(std::min(heading_error, M_PI / 2.0)) / lookahead;
}

machine::MachineCommand PathFollower::step(const machine::MachineState& state) {
  const Pose2 pose = state.base_pose.toPose2();
  last_ = pursuit_.update(pose, state.forward_speed_mps, state.time_s);
  const SteeringSolution steer = steering_.solve(last_.curvature_radpm);
  machine::MachineCommand cmd;
  cmd.steering_rad = steer.steering_rad;
  cmd.wheel_speed_mps = last_.speed_mps;
  cmd.hold_legs = true;
  cmd.mode_request = machine::MachineMode::Autonomous;
  if (config_.balance_chassis) {
    // Machine time since the last step (the first counts one 100 Hz period).
    const double dt = last_step_time_s_ < 0.0 ? 0.01 : std::clamp(state.time_s - last_step_time_s_, 1e-3, 0.1);
    last_step_time_s_ = state.time_s;
    last_balance_ = balancer_.update(state, dt);
    ChassisBalancer::apply(last_balance_, cmd);
  }
  return cmd;
}

FollowResult PathFollower::follow(machine::Machine& machine, const TrackingPath& path,
                                  const std::function<bool(const machine::MachineState&)>& on_cycle) {
  pursuit_.setPath(path);
  balancer_.reset();
  last_step_time_s_ = -1.0;
  BalanceMonitor monitor(kin_);
  FollowResult r;
  const Pose2 goal = path.segments.back().poses.back();
  machine::MachineState s = machine.state();
  const double t0 = s.time_s;
  Eigen::Vector2d last_pos = s.base_pose.toPose2().translation();
  double sum = 0.0;
  double sum2 = 0.0;
  long n = 0;
  long cycle = 0;
  TrackingStatus prev = TrackingStatus::Tracking;
  while (true) {
    s = machine.state();
    const machine::MachineCommand cmd = step(s);
    const Pose2 pose = s.base_pose.toPose2();
    const double err = distanceToPath(path, pose.translation());
    if (last_.status == TrackingStatus::WaitingAtCusp && prev != TrackingStatus::WaitingAtCusp) ++r.cusps_done;
    prev = last_.status;
    if (last_.status == TrackingStatus::Tracking) {
      sum += err;
      sum2 += err * err;
      ++n;
    }
    r.max_error_m = std::max(r.max_error_m, err);
    if (s.time_s - t0 >= config_.balance_stats_after_s)
      monitor.add(s, machine.controlPeriodS(), config_.balance_chassis ? &last_balance_ : nullptr);
    const double step_len = (pose.translation() - last_pos).norm();
    last_pos = pose.translation();
    if (s.forward_speed_mps >= 0.0)
      r.distance_forward_m += step_len;
    else
      r.distance_backward_m += step_len;
    if (config_.record && cycle % config_.record_every == 0)
      r.trajectory.push_back({s.time_s, pose, s.forward_speed_mps, err, last_.segment_index, last_.status});
    ++cycle;
    r.status = last_.status;
    if (last_.status == TrackingStatus::GoalReached || trackingFailed(last_.status)) break;
    if (s.time_s - t0 > config_.timeout_s) {
      r.timed_out = true;
      break;
    }
    if (on_cycle && !on_cycle(s)) break;
    machine.command(cmd);
    if (!machine.advance()) {
      r.machine_fault = true;
      break;
    }
  }
  // Leave the machine standing.
  machine::MachineCommand stop;
  machine.command(stop);
  s = machine.state();
  r.balance = monitor.stats();
  r.duration_s = s.time_s - t0;
  r.final_position_error_m = (s.base_pose.toPose2().translation() - goal.translation()).norm();
  if (n > 0) {
    r.mean_error_m = sum / static_cast<double>(n);
    r.std_error_m = std::sqrt(std::max(0.0, sum2 / static_cast<double>(n) - r.mean_error_m * r.mean_error_m));
  }
  if (config_.record) r.trajectory.push_back({s.time_s, s.base_pose.toPose2(), s.forward_speed_mps,
                                              distanceToPath(path, s.base_pose.toPose2().translation()),
                                              last_.segment_index, r.status});
  return r;
}

}  // namespace sylva::control
