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

struct PathFollowerConfig {
  PurePursuitConfig pursuit;
  AckermannSteeringConfig steering;
  double timeout_s = 600.0;    ///< machine-time budget for one path
  bool record = true;          ///< keep the trajectory samples
  int record_every = 10;       ///< record one sample per this many control cycles
  /// Run the chassis balancer (paper Sec. 7.1) while driving: the legs track the
  /// balancer's flexion forces instead of holding their positions. Off by default (the
  /// paper's tracking experiments and the mission drive with held legs).
  bool balance_chassis = false;
  ChassisBalancerConfig balancer;
  /// FollowResult::balance counts from this machine time after the start on (excludes the
  /// levelling transient of a machine that starts with held legs on a slope).
  double balance_stats_after_s = 0.0;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

struct TrajectorySample {
  double time_s = 0.0;
  Pose2 pose;
  double speed_mps = 0.0;
  double path_error_m = 0.0;   ///< distance to the whole path (x-y)
  int segment_index = 0;
  TrackingStatus status = TrackingStatus::Tracking;
};

struct FollowResult {
  TrackingStatus status = TrackingStatus::Idle;
  bool timed_out = false;
  bool machine_fault = false;
  double duration_s = 0.0;
  double mean_error_m = 0.0;   ///< mean x-y tracking error over every control cycle while moving
  double std_error_m = 0.0;
  double max_error_m = 0.0;
  double final_position_error_m = 0.0;  ///< distance of the final position to the path's last pose
  double distance_forward_m = 0.0;      ///< driven distance forward / backward
  double distance_backward_m = 0.0;
  int cusps_done = 0;
  std::vector<TrajectorySample> trajectory;
  /// Chassis attitude, wheel loads and leg forces over the run (with or without balancing).
  BalanceStats balance;
};

class PathFollower {
 public:
  PathFollower(const machine::HeapKinematics& kinematics, const PathFollowerConfig& config = PathFollowerConfig{});
  /// Drives `path` on `machine` (blocking, in machine time). InvalidArgument for a bad path;
  /// everything else is reported in the result.
  FollowResult follow(machine::Machine& machine, const TrackingPath& path,
                      const std::function<bool(const machine::MachineState&)>& on_cycle = {});
  /// One cycle of the loop on a given state: the command to send (for callers running their own loop).
  machine::MachineCommand step(const machine::MachineState& state);
  /// The balancer output of the last step() (meaningful when balance_chassis is on).
  const BalanceOutput& lastBalance() const { return last_balance_; }
  PurePursuit& pursuit() { return pursuit_; }
  const AckermannSteering& steering() const { return steering_; }

 private:
  PathFollowerConfig config_;
  PurePursuit pursuit_;
  AckermannSteering steering_;
  PurePursuitOutput last_;
  machine::HeapKinematics kin_;
  ChassisBalancer balancer_;
  BalanceOutput last_balance_;
  double last_step_time_s_ = -1.0;
};

}  // namespace sylva::control
