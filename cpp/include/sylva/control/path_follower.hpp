#pragma once
// The chassis control loop of the paper (Sec. 7.1, Fig. "chassis control system") over the
// machine::Machine interface: pure pursuit gives speed and curvature, Ackermann steering
// turns the curvature into four steering angles, and the loop runs at the machine's
// control period until the goal, a tracking failure or a time-out. Works the same on the
// simulator and on the CAN machine. Optionally records the driven trajectory with its
// x-y tracking error (the metric of the paper's Table "tracking").
#include <functional>
#include <vector>

#include "sylva/control/ackermann_steering.hpp"
#include "sylva/control/chassis_balancer.hpp"
#include "sylva/control/pure_pursuit.hpp"
#include "sylva/machine/machine.hpp"

namespace sylva::control {

/// Parameters of the chassis control loop.
struct PathFollowerConfig {
  PurePursuitConfig pursuit;         ///< path tracking
  AckermannSteeringConfig steering;  ///< curvature to steering angles
  /// Machine-time budget for one path (PathFollower::follow, and the harvesting mission's
  /// drive): a bound for a drive that never ends, not a tuned figure. The mission's longest
  /// drives in `sylva eval mission` (56-59 m paths with about 50 cusps through a uniform
  /// stand) end well inside it; a blocked machine fails sooner, through the pursuit's
  /// no_progress_timeout_s.
  double timeout_s = 600.0;
  bool record = true;          ///< keep the trajectory samples
  int record_every = 10;       ///< record one sample per this many control cycles
  /// Run the chassis balancer (paper Sec. 7.1) while driving: the legs track the
  /// balancer's flexion forces instead of holding their positions. Off by default (the
  /// paper's tracking experiments and the mission drive with held legs).
  bool balance_chassis = false;
  ChassisBalancerConfig balancer;  ///< used when balance_chassis is on
  /// FollowResult::balance counts from this machine time after the start on (excludes the
  /// levelling transient of a machine that starts with held legs on a slope).
  double balance_stats_after_s = 0.0;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// One recorded control cycle of PathFollower::follow.
struct TrajectorySample {
  double time_s = 0.0;         ///< machine time
  Pose2 pose;                  ///< base pose (map frame) as the machine reported it
  double speed_mps = 0.0;      ///< signed forward speed
  double path_error_m = 0.0;   ///< distance to the whole path (x-y)
  int segment_index = 0;       ///< the segment being tracked
  TrackingStatus status = TrackingStatus::Tracking;  ///< the tracker's state
};

/// The outcome of driving one path.
struct FollowResult {
  TrackingStatus status = TrackingStatus::Idle;  ///< GoalReached or the failure that ended it
  bool timed_out = false;      ///< the machine-time budget (timeout_s) ran out
  bool machine_fault = false;  ///< the machine refused commands or reported a fault
  double duration_s = 0.0;     ///< machine time from start to end
  double mean_error_m = 0.0;   ///< mean x-y tracking error over every control cycle while moving
  double std_error_m = 0.0;    ///< standard deviation of that error
  double max_error_m = 0.0;    ///< largest x-y tracking error
  double final_position_error_m = 0.0;  ///< distance of the final position to the path's last pose
  double distance_forward_m = 0.0;      ///< driven distance forward / backward
  double distance_backward_m = 0.0;     ///< see distance_forward_m
  int cusps_done = 0;                   ///< direction changes completed
  std::vector<TrajectorySample> trajectory;  ///< recorded samples (PathFollowerConfig::record)
  /// Chassis attitude, wheel loads and leg forces over the run (with or without balancing).
  BalanceStats balance;
};

/// The chassis control loop: pure pursuit, Ackermann steering and (optionally) the
/// chassis balancer over a machine::Machine.
class PathFollower {
 public:
  /// A follower of the machine `kinematics` describes; InvalidArgument for a bad config.
  PathFollower(const machine::HeapKinematics& kinematics, const PathFollowerConfig& config = PathFollowerConfig{});
  /// Drives `path` (map frame) on `machine` (blocking, in machine time). `on_cycle`, if
  /// given, sees every state and stops the run by returning false. InvalidArgument for a
  /// bad path; everything else is reported in the result.
  FollowResult follow(machine::Machine& machine, const TrackingPath& path,
                      const std::function<bool(const machine::MachineState&)>& on_cycle = {});
  /// One cycle of the loop on a given state: the command to send (for callers running their own loop).
  machine::MachineCommand step(const machine::MachineState& state);
  /// The balancer output of the last step() (meaningful when balance_chassis is on).
  const BalanceOutput& lastBalance() const { return last_balance_; }
  /// The path tracker (its path and state).
  PurePursuit& pursuit() { return pursuit_; }
  /// The steering.
  const AckermannSteering& steering() const { return steering_; }
  /// Largest curvature command (1/m) the follower gives: the steering's limit
  /// (AckermannSteering::maxCurvature()), or PurePursuitConfig::max_curvature_radpm when that
  /// is positive and lower.
  double maxCurvature() const { return pursuit_.config().max_curvature_radpm; }
  /// Curvature (1/m) the follower must be able to command to track a reversal of full-lock arcs
  /// of radius `turning_radius_m` (an S curve of a plan): the arcs' 1/rho plus pure pursuit's
  /// answer 2 sin(psi) / L to the heading error psi = v T / (4 rho) the steering's swing leaves,
  /// T = 2 max_i |delta_i(1/rho)| / steering_rate_radps (the swing from one lock to the other,
  /// centred on the inflection because pursuit starts it as its look-ahead point passes there),
  /// v the fastest speed on the arc (maximum speed, lateral acceleration), L the look-ahead at v.
  /// HEAP at 8.3 m: 0.120 + 0.033 = 0.153 1/m, within the steering's 0.215 1/m.
  /// InvalidArgument for a non-positive or non-finite radius.
  double curvatureNeededOnFullLockArcs(double turning_radius_m) const;

 private:
  PathFollowerConfig config_;
  AckermannSteering steering_;
  PurePursuit pursuit_;  ///< capped at the steering's limit (constructed after steering_)
  PurePursuitOutput last_;
  machine::HeapKinematics kin_;
  ChassisBalancer balancer_;
  BalanceOutput last_balance_;
  double last_step_time_s_ = -1.0;
};

}  // namespace sylva::control
