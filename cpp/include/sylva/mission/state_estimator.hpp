#pragma once
// State estimation (paper Sec. 4 "State Estimation" and Sec. 5.2): the localization gives
// the sensor module's (or the base's) pose in the map at a few Hz with some latency; the
// machine gives IMU roll/pitch, yaw rate, wheel odometry and joint angles at 100 Hz. The
// estimator fuses them into the complete machine state: the 6-DoF base pose plus joints.
//
//  - Planar pose (x, y, yaw): an extended Kalman filter, predicted with odometry (forward
//    speed, yaw rate) every control cycle and corrected by localization fixes. Fixes are
//    applied at their own timestamp (the filter re-propagates the stored odometry from
//    there), so latency does not bias the estimate.
//  - Fixes far outside the predicted uncertainty (Mahalanobis gate) are rejected as jumps;
//    repeated rejections, or no accepted fix for too long, mark the localization Lost.
//  - Roll and pitch come from the IMU (high rate, drift free w.r.t. gravity), with a slow
//    complementary correction of the IMU's mounting offset from the fixes; height from the
//    fixes, propagated along the pitched heading between them.
//  - A sensor-module fix is turned into a base pose through the cabin slew joint at the
//    fix's stamp and the sensor's extrinsic calibration (paper Sec. 5.2).
//
// Nothing here throws once configured: inputs that are not usable are reported in the
// result structs, so the estimator can run inside the control loop.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/machine/machine.hpp"
#include "sylva/mission/scan_localization.hpp"

namespace sylva::mission {

/// Parameters of the state estimator: the sensor's extrinsics, the noise model, the fix gate
/// and the localization's health thresholds (metres, radians, seconds).
struct StateEstimatorConfig {
  /// Sensor module pose in the cabin frame [x, y, z, roll, pitch, yaw] (m, rad): the
  /// simulator's "back" sensor module behind the cabin (paper Sec. 4.2, Fig. 3).
  std::vector<double> sensor_in_cabin = {-1.75, -0.4, 3.45, 0.0, 0.0, 3.141592653589793};
  /// 1-sigma of a localization fix; the paper's scan-to-map localization is accurate to a
  /// few cm (Sec. 9.4), 5 cm / 0.6 deg is conservative.
  double fix_position_sigma_m = 0.05;
  double fix_yaw_sigma_rad = 0.01;  ///< 1-sigma of a fix's yaw (rad; 0.6 deg, as above)
  /// Odometry random walk: sigma grows as sqrt(t) * (base + per_speed * |v|) (wheel slip on
  /// forest soil: ~10 % of the distance driven, paper Sec. 9.1 slides on wet slopes).
  double odometry_position_sigma_m_per_sqrt_s = 0.03;
  double odometry_position_sigma_per_speed = 0.10;   ///< the per_speed term above (m per m/s per sqrt(s))
  double odometry_yaw_sigma_rad_per_sqrt_s = 0.01;   ///< yaw random walk (rad per sqrt(s))
  /// Mahalanobis gate (chi-square, 3 DoF, p = 0.999) for accepting a fix.
  double gate_chi2 = 16.27;
  /// This many fixes rejected in a row mark the localization Lost (a jump that persists).
  int max_consecutive_rejections = 5;
  /// No accepted fix for this long: Degraded (dead reckoning), then Lost.
  double degraded_after_s = 0.5;
  double lost_after_s = 3.0;  ///< no accepted fix for this long (s): Lost
  /// Odometry kept for re-propagating late fixes (s); older fixes are rejected as stale.
  double history_s = 2.0;
  /// Complementary filter gain (per fix) for the IMU roll/pitch offset; 0 = IMU only.
  double tilt_offset_gain = 0.02;
  /// Height: weight of a fix's z against the propagated height.
  double height_gain = 0.3;
  /// update(): take the machine's own base pose as a fix at this period (0 = every cycle)
  /// when the machine does not flag it (kFaultLocalizationLost); 10 Hz like the sensor module.
  bool use_machine_pose_as_fix = true;
  double machine_fix_period_s = 0.1;  ///< period of the machine-pose fixes (s), see use_machine_pose_as_fix

  /// The fields for YAML and the CLI, by their C++ names.
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument, naming the field, for a sensor pose of other than 6 values or a
  /// sigma, gate, period, gain or time that is out of range or not finite.
  void validate() const;
};

/// The health of the localization as the estimator sees it.
enum class LocalizationStatus : std::uint8_t {
  Uninitialized = 0,  ///< no pose yet (neither reset() nor a first fix)
  Ok = 1,             ///< fixes arrive and are accepted
  Degraded = 2,       ///< no accepted fix for degraded_after_s: dead reckoning
  Lost = 3            ///< no accepted fix for lost_after_s, or max_consecutive_rejections in a row
};
/// "uninitialized", "ok", "degraded" or "lost".
const char* toString(LocalizationStatus status);

/// The frame whose pose a localization fix gives.
enum class FixFrame : std::uint8_t {
  Base = 0,         ///< the machine's base
  SensorModule = 1  ///< the sensor module on the cabin (turned into a base pose through the slew joint)
};

/// A pose from the localization, with its time and uncertainty.
struct LocalizationFix {
  double stamp_s = 0.0;        ///< time the pose holds at (machine time, s)
  Pose3 pose;                  ///< pose of `frame` in the map frame
  FixFrame frame = FixFrame::Base;  ///< which frame `pose` is of
  double position_sigma_m = 0.0;  ///< <= 0: the config's sigma
  double yaw_sigma_rad = 0.0;     ///< 1-sigma of the yaw (rad); <= 0: the config's sigma
  /// A partial fix: the unit direction (map frame) along which the pose carries no
  /// information (a scan that constrains the other directions only,
  /// localization::LocalizationStatus::Partial). Mostly horizontal: the fix updates the
  /// estimate across it and the yaw, and does not renew the fix age (EstimatedState::last_fix_s:
  /// such fixes alone end in Lost after lost_after_s); mostly vertical: x, y and yaw. A
  /// partial fix never updates the height and cannot start the filter. Zero: a full fix.
  Eigen::Vector3d unconstrained_direction = Eigen::Vector3d::Zero();
};

/// What the estimator did with a fix.
enum class FixStatus : std::uint8_t {
  Accepted = 0,        ///< fused into the estimate
  Initialized = 1,     ///< the estimate starts (or restarts) at the fix
  RejectedJump = 2,    ///< outside the Mahalanobis gate
  RejectedStale = 3,   ///< older than the odometry history (history_s)
  RejectedInvalid = 4  ///< a non-finite pose, stamp or direction, or a partial fix before the first full one
};
/// "accepted", "initialized", "rejected_jump", "rejected_stale" or "rejected_invalid".
const char* toString(FixStatus status);

/// The outcome of StateEstimator::addFix().
struct FixResult {
  FixStatus status = FixStatus::RejectedInvalid;  ///< accepted, or why not
  double mahalanobis2 = 0.0;                              ///< squared Mahalanobis distance of the innovation
  Eigen::Vector3d innovation = Eigen::Vector3d::Zero();   ///< fix - prediction (x, y, yaw)
};

/// The complete machine state (paper Sec. 4): 6-DoF base pose plus joints.
struct EstimatedState {
  double time_s = 0.0;                  ///< time of the estimate (machine time, s)
  Pose3 base_pose;                      ///< base in the map frame
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  ///< of (x, y, yaw)
  double forward_speed_mps = 0.0;       ///< base speed along its heading (m/s, odometry)
  double yaw_rate_radps = 0.0;          ///< base yaw rate (rad/s, IMU)
  double cabin_yaw_rad = 0.0;           ///< cabin slew angle relative to the base (rad)
  Pose3 cabin_pose;                     ///< cabin frame in the map (base * slew)
  Pose3 sensor_pose;                    ///< sensor module in the map
  std::array<machine::LegState, machine::kLegCount> legs{};  ///< the legs' joints, as the machine reports them
  machine::ArmState arm;                ///< the arm's joints, as the machine reports them
  LocalizationStatus localization = LocalizationStatus::Uninitialized;  ///< the localization's health
  /// Stamp of the last accepted fix that measured x and y (-1: none): a partial fix with a
  /// mostly horizontal unconstrained direction does not count (LocalizationFix).
  double last_fix_s = -1.0;
  int consecutive_rejections = 0;       ///< fixes rejected since the last accepted one
  int fixes_accepted = 0;               ///< fixes accepted since reset()
  int fixes_rejected = 0;               ///< fixes rejected since reset()
  /// Position 1-sigma (m): sqrt of the largest eigenvalue of the x-y covariance.
  double positionSigmaM() const;
};

/// Fuses the machine's proprioception (100 Hz) and localization fixes into the complete
/// machine state (map frame). Never throws once constructed.
class StateEstimator {
 public:
  /// Throws InvalidArgument for an invalid config (the message names the field).
  explicit StateEstimator(StateEstimatorConfig config = StateEstimatorConfig{});

  /// Starts at a known base pose (e.g. the mission's start); clears the history.
  void reset(const Pose3& base_pose, double time_s);
  /// Proprioceptive update (every control cycle): predicts the planar pose with odometry,
  /// takes roll/pitch from the IMU and copies the joints. Ignored if `state.valid` is false
  /// or time goes backwards.
  void addMachineState(const machine::MachineState& state);
  /// A localization fix; late fixes (within history_s) are applied at their stamp.
  FixResult addFix(const LocalizationFix& fix);
  /// addMachineState() plus, if configured, the machine's own base_pose as a fix (the
  /// simulator's and the CAN machine's localization source); returns the estimate.
  const EstimatedState& update(const machine::MachineState& state);
  /// Accepts the next fix whatever the gate says (an operator confirmed the pose).
  void relocalize() { force_next_fix_ = true; }

  /// The current estimate.
  const EstimatedState& estimate() const { return estimate_; }
  /// `state` with the estimated base pose, and kFaultLocalizationLost set exactly when the
  /// estimate is Lost or uninitialized (the mission stops the machine on it).
  machine::MachineState fused(const machine::MachineState& state) const;
  /// The configuration (validated).
  const StateEstimatorConfig& config() const { return config_; }
  /// The sensor module's pose in the cabin frame (from config().sensor_in_cabin).
  const Pose3& sensorInCabin() const { return sensor_in_cabin_; }

 private:
  struct Step {
    double t_s;
    Eigen::Vector3d x;       // after the step
    Eigen::Matrix3d P;
    double v, w, pitch, dt, cabin_yaw;
  };
  void propagate(Eigen::Vector3d& x, Eigen::Matrix3d& P, double v, double w, double pitch, double dt) const;
  void refreshPose();
  void refreshStatus(double now_s);

  StateEstimatorConfig config_;
  Pose3 sensor_in_cabin_;
  EstimatedState estimate_;
  Eigen::Vector3d x_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d P_ = Eigen::Matrix3d::Zero();
  double z_ = 0.0;
  double roll_ = 0.0, pitch_ = 0.0;
  Eigen::Vector2d tilt_offset_ = Eigen::Vector2d::Zero();  // fix (roll, pitch) - IMU
  std::deque<Step> history_;
  bool initialized_ = false;
  bool have_state_ = false;
  bool force_next_fix_ = false;
  double last_machine_fix_s_ = -1e9;
};

/// A Machine that forwards to another and reports the estimator's fused state: mission
/// code written against machine::Machine gets the estimated pose (and a
/// kFaultLocalizationLost when the localization is lost) without knowing about it.
/// With `stop_when_lost` (default), a Lost localization is a fault: the inner machine gets
/// the safe-stop command, advance() returns false and commands are replaced by safe stops
/// until the localization is Ok again (the mission stops rather than drive blind).
class EstimatingMachine final : public machine::Machine {
 public:
  /// Wraps `inner`. Throws InvalidArgument for a null machine or an invalid config.
  EstimatingMachine(std::shared_ptr<machine::Machine> inner, StateEstimatorConfig config = StateEstimatorConfig{},
                    bool stop_when_lost = true);
  machine::MachineState state() const override { return fused_; }
  machine::CommandStatus command(const machine::MachineCommand& command) noexcept override;
  bool advance() noexcept override;
  double controlPeriodS() const override { return inner_->controlPeriodS(); }
  std::vector<std::string> lidarIds() const override { return inner_->lidarIds(); }
  bool latestScan(const std::string& sensor_id, double after_s, machine::LidarScan& scan) override {
    return inner_->latestScan(sensor_id, after_s, scan);
  }
  void operatorStop(bool engaged) noexcept override;
  /// The estimator behind state().
  const StateEstimator& estimator() const { return estimator_; }
  /// The estimator behind state() (e.g. to add fixes or relocalize()).
  StateEstimator& estimator() { return estimator_; }
  /// Localizes with the sensor module's scans against a prior map (ScanLocalization) from
  /// now on, instead of taking the machine's own base pose as the fix: the estimator restarts
  /// at `initial_base_pose` (the operator's initial pose; the paper starts from one too).
  /// With the localization's relocalize_at_start (default) that pose is only the search's
  /// centre: until the first scan is re-localized in the map the state carries
  /// kFaultLocalizationLost and commands are replaced by safe stops.
  void setScanLocalization(std::shared_ptr<ScanLocalization> localization, const Pose3& initial_base_pose);
  /// nullptr when the machine's own pose is the fix.
  const ScanLocalization* scanLocalization() const { return scan_localization_.get(); }
  /// The wrapped machine.
  machine::Machine& inner() { return *inner_; }
  /// True while commands are replaced by safe stops because the localization is lost.
  bool stoppedForLocalization() const { return stopped_for_localization_; }
  /// True while the scan localization waits for its first fix (re-localization at the start).
  bool awaitingStartFix() const;

 private:
  void refreshFused(const machine::MachineState& s);
  std::shared_ptr<machine::Machine> inner_;
  StateEstimator estimator_;
  std::shared_ptr<ScanLocalization> scan_localization_;
  machine::MachineState fused_;
  bool stop_when_lost_ = true;
  bool stopped_for_localization_ = false;
};

}  // namespace sylva::mission
