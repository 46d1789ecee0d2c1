#pragma once
// Pure pursuit path tracking (paper Sec. 7.1, after Kuwata et al. 2008) for forward and
// backward segments with cusps. For the look-ahead point p = (p_x, p_y) in the base frame
// the circle through the base origin, tangent to the heading, has curvature
//   kappa = 2 p_y / (p_x^2 + p_y^2),
// which holds for points ahead (forward) and behind (backward) alike. The look-ahead
// distance grows with speed: L = clamp(L_0 + k_v |v|, L_min, L_max).
//
// Per segment: the speed is limited by the remaining distance (v <= sqrt(2 a d)) so the
// machine stops at the segment end; at a cusp it waits `cusp_wait_s` of MACHINE time with
// zero speed (steering re-aligns) before starting the next segment. At the path's end the
// speed is a position control of the along-path distance to the goal, signed: a machine
// that rolls past the goal after the zero command (a drive that brakes late, as the
// simulated one climbing a rise) is driven back onto it at creep speed instead of stopping
// where it rolled to. The
// across-path distance cannot be corrected there; a machine that stops on the goal's line
// outside the tolerance has missed it (FailedGoalMissed). Failure signals: the
// machine is farther than `max_path_error_m` from the path, or it makes less than
// `min_progress_m` of progress within `no_progress_timeout_s`.
#include <Eigen/Core>
#include <string>

#include "sylva/control/tracking_path.hpp"
#include "sylva/core/config.hpp"

namespace sylva::control {

/// Parameters of the pure pursuit tracker (speeds, look-ahead, failure detection).
struct PurePursuitConfig {
  double lookahead_base_m = 2.0;        ///< L_0 (about half the 4.8 m wheel base)
  double lookahead_gain_s = 1.0;        ///< k_v: look-ahead grows 1 m per m/s
  double lookahead_min_m = 1.5;         ///< L_min: lower bound of the look-ahead distance
  double lookahead_max_m = 5.0;         ///< L_max: upper bound of the look-ahead distance
  double max_speed_forward_mps = 1.0;   ///< paper Sec. 9.1 tracking runs at walking pace
  double max_speed_backward_mps = 0.8;  ///< reversing slower (visibility, sensor module at the back)
  double min_speed_mps = 0.15;          ///< creep speed when approaching a segment end
  double max_accel_mps2 = 0.4;          ///< speed ramp (acceleration and braking)
  double max_lateral_accel_mps2 = 0.5;  ///< speed limit in curves: v^2 kappa <= a_lat
  /// Cap of the curvature command (1/m); 0 = no cap of its own (a PurePursuit used alone then
  /// commands any curvature and the steering clamps what it cannot do). PathFollower caps it at the
  /// steering's limit (AckermannSteering::maxCurvature(), from the machine's steering limit and
  /// wheel positions) and at this value when it is positive. Not the planner's turning radius:
  /// a plan's full-lock arcs are at that radius, and a cap there leaves the follower no
  /// curvature to pull back an error outside such an arc (PathFollower::maxCurvature).
  double max_curvature_radpm = 0.0;
  double goal_tolerance_m = 0.25;       ///< final position tolerance
  double segment_end_tolerance_m = 0.15;  ///< a segment end counts as reached within this
  double stopped_speed_mps = 0.05;      ///< |v| below this counts as stopped
  double cusp_wait_s = 1.0;             ///< stand still at a cusp (machine time) for the steering to turn
  double max_path_error_m = 2.0;        ///< tracking failure: farther than this from the path
  double no_progress_timeout_s = 15.0;  ///< tracking failure: no progress for this long
  double min_progress_m = 0.2;          ///< progress that counts within no_progress_timeout_s
  double heading_error_gain = 0.0;      ///< optional heading feedback added to kappa (1/rad/m)
  /// Slip compensation: the look-ahead grows with the measured slip angle beta (course of
  /// the ground velocity from the pose track, low-pass filtered, minus the direction of
  /// travel): L += slip_lookahead_gain * |beta|. On the wet 15 deg slope the friction cone
  /// is nearly used up by gravity (mu 0.275 vs tan 15 deg = 0.268), so every steering
  /// correction uphill adds a force demand that makes the machine slide more; a longer
  /// look-ahead steers back more gently while it slides. (Steering the measured course at
  /// the look-ahead point, and integral action on the cross-track error, were tried: both
  /// turned the machine further uphill and ran away off the path.) 0 disables it.
  double slip_lookahead_gain_m_per_rad = 10.0;
  double slip_filter_time_s = 0.5;      ///< low-pass time constant of the ground velocity
  double slip_min_speed_mps = 0.1;      ///< below this ground speed no slip is estimated

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// State of the tracker; the Failed* states end the tracking (the mission replans).
enum class TrackingStatus : std::uint8_t {
  Idle = 0,           ///< no path
  Tracking = 1,       ///< driving along the current segment
  WaitingAtCusp = 2,  ///< stopped at a cusp, waiting before the direction change
  GoalReached = 3,    ///< stopped at the path end within the goal tolerance
  FailedOffPath = 4,      ///< too far from the path: replan
  FailedNoProgress = 5,   ///< no progress (stuck, sliding): replan
  FailedGoalMissed = 6,   ///< stopped on the goal's line (along the path) outside the goal tolerance
};
/// The status as a lower-case name ("tracking", "failed_off_path", ...).
std::string trackingStatusName(TrackingStatus s);
/// Whether the status is one of the failures.
inline bool trackingFailed(TrackingStatus s) {
  return s == TrackingStatus::FailedOffPath || s == TrackingStatus::FailedNoProgress ||
         s == TrackingStatus::FailedGoalMissed;
}

/// One control step's commands and tracking figures.
struct PurePursuitOutput {
  TrackingStatus status = TrackingStatus::Idle;  ///< the tracker's state after the step
  double speed_mps = 0.0;        ///< signed speed command (+ forward)
  double curvature_radpm = 0.0;  ///< turning curvature command 1/R (+ left)
  int segment_index = 0;         ///< index of the current segment in the path
  double path_error_m = 0.0;     ///< x-y distance to the current segment
  double progress_m = 0.0;       ///< arc length done on the current segment
  double remaining_m = 0.0;      ///< arc length left on the current segment
  double slip_angle_rad = 0.0;   ///< estimated course minus direction of travel (+ = left), 0 when not moving
  /// Signed distance (m) along the path's end direction of travel from the goal (the last
  /// pose) to the machine: + = past the goal, - = short of it.
  double goal_along_m = 0.0;
  /// Signed distance (m) across the path's end direction from the goal: + = left of it.
  double goal_across_m = 0.0;
  /// x-y distance (m) from the machine to the goal (the path's last pose).
  double goal_distance_m = 0.0;
  Eigen::Vector2d lookahead_point = Eigen::Vector2d::Zero();  ///< map frame
};

/// Pure pursuit over a TrackingPath in the map frame: speed and curvature commands per
/// control step. Keeps the progress along the path; not thread-safe.
class PurePursuit {
 public:
  /// A tracker without a path (Idle); InvalidArgument for a bad config.
  explicit PurePursuit(const PurePursuitConfig& config = PurePursuitConfig{});
  /// Sets a new path (validated: InvalidArgument if malformed). Single-pose segments and
  /// duplicate points are accepted.
  void setPath(const TrackingPath& path);
  /// Restarts the current path from its first segment (progress and timers cleared).
  void reset();
  /// One control step with the machine's base pose (map frame), signed speed (m/s, +
  /// forward) and MACHINE time (s). Never throws.
  PurePursuitOutput update(const Pose2& pose, double speed_mps, double time_s) noexcept;
  /// The state after the last update.
  TrackingStatus status() const { return status_; }
  /// The output of the last update (its goal_* figures say where a stop left the machine).
  const PurePursuitOutput& lastOutput() const { return last_; }
  /// The path being tracked.
  const TrackingPath& path() const { return path_; }
  /// The parameters.
  const PurePursuitConfig& config() const { return config_; }

 private:
  struct Segment {
    DriveDirection direction = DriveDirection::Forward;
    std::vector<Eigen::Vector2d> points;
    std::vector<double> s;  ///< cumulative arc length
    Eigen::Vector2d end_tangent = Eigen::Vector2d::UnitX();  ///< unit, direction of travel
    double length = 0.0;
  };
  double project(const Segment& seg, const Eigen::Vector2d& p, double s_lo, double s_hi, double& dist) const;
  /// `kappa` within +-max_curvature_radpm (unchanged when that is 0).
  double capCurvature(double kappa) const;
  Eigen::Vector2d pointAt(const Segment& seg, double s) const;

  PurePursuitConfig config_;
  TrackingPath path_;
  std::vector<Segment> segments_;
  TrackingStatus status_ = TrackingStatus::Idle;
  std::size_t current_ = 0;
  double s_ = 0.0;
  bool fresh_segment_ = true;
  double last_speed_cmd_ = 0.0;
  double last_time_s_ = 0.0;
  bool have_time_ = false;
  double wait_start_s_ = -1.0;
  double progress_ref_s_ = 0.0;
  double progress_ref_time_s_ = 0.0;
  // Ground velocity from the pose track (map frame, low-pass) for the slip estimate.
  bool have_prev_pos_ = false;
  Eigen::Vector2d prev_pos_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d ground_velocity_ = Eigen::Vector2d::Zero();
  PurePursuitOutput last_;
};

}  // namespace sylva::control
