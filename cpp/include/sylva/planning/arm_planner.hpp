#pragma once
// Arm motion planning for the grab (paper Sec. 8.3): the three-stage manoeuvre
//   1) retract the arm, 2) turn the cabin so it faces the tree, 3) extend the arm,
// as waypoints in the machine's joint space (cabin yaw, boom, dipper, telescope, gripper
// yaw) joined by cubic Hermite splines. Gripper roll and pitch are fixed (the gripper
// hangs); its yaw makes the gripper face the tree with the cabin. Segment durations come
// from the paper's average linear (gripper) and angular velocity limits and are then
// stretched until every sampled cylinder speed, the pump flow and the joint accelerations
// stay inside the machine's limits. The swept volume is checked with the planning
// module's GrabManoeuvreChecker (FCL) when obstacles are given.
//
// Frames: everything is in `base` (REP 103; origin on the ground under the slewing axis).
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/machine/heap_kinematics.hpp"

namespace sylva::planning {

class GrabManoeuvreChecker;

/// Joint vector of the arm manoeuvre, indexed by the kArm* constants below.
using ArmVector = Eigen::Matrix<double, 5, 1>;
constexpr int kArmCabin = 0;       ///< cabin yaw relative to the chassis (rad, unwrapped)
constexpr int kArmBoom = 1;        ///< boom angle (rad)
constexpr int kArmDipper = 2;      ///< dipper angle relative to the boom (rad)
constexpr int kArmTelescope = 3;   ///< telescope extension (m)
constexpr int kArmGripperYaw = 4;  ///< gripper rotator relative to the cabin (rad)

/// The joint vector of a cabin yaw (rad, relative to the chassis) and arm joints.
ArmVector armVector(double cabin_yaw_rad, const machine::ArmJoints& joints);
/// The arm joints of a joint vector (the cabin yaw, index kArmCabin, is not part of them).
machine::ArmJoints armJointsOf(const ArmVector& v);

/// The stages of the grab manoeuvre, in their order.
enum class ArmStage : std::uint8_t {
  Retract = 0,  ///< pull the arm in to the retract pose
  Turn = 1,     ///< turn the cabin (and the rotator) to face the tree
  Extend = 2    ///< extend the arm to the pre-grasp point and into the trunk
};
/// "retract", "turn" or "extend".
const char* armStageName(ArmStage stage);

/// A point of an ArmTrajectory.
struct ArmTrajectorySample {
  double time_s = 0.0;                     ///< time from the trajectory's start (s)
  ArmVector position = ArmVector::Zero();  ///< joint positions (rad, telescope m; kArm* order)
  ArmVector velocity = ArmVector::Zero();  ///< joint velocities (rad/s, telescope m/s)
  ArmStage stage = ArmStage::Retract;      ///< the stage this time belongs to
};

/// Time-parameterised joint trajectory: knots (time, position, velocity) joined by cubic
/// Hermite polynomials; each segment belongs to one stage. Immutable once built.
class ArmTrajectory {
 public:
  ArmTrajectory() = default;
  /// `stages[k]` is the stage of the segment from knot k to k+1 (size = knots - 1).
  /// InvalidArgument unless times strictly increase and every value is finite.
  ArmTrajectory(std::vector<double> times_s, std::vector<ArmVector> positions, std::vector<ArmVector> velocities,
                std::vector<ArmStage> stages);

  /// Whether there is no segment (fewer than two knots).
  bool empty() const { return times_.size() < 2; }
  /// Time from the first knot to the last (s); 0 when empty.
  double duration() const { return empty() ? 0.0 : times_.back() - times_.front(); }
  /// Position and velocity at time t (clamped to [0, duration]: before the start the first
  /// knot, after the end the last knot with zero velocity).
  ArmTrajectorySample sample(double t_s) const;
  /// Start time of each stage present (retract, turn, extend); -1 if the stage is absent.
  double stageStart(ArmStage stage) const;
  /// Duration of the stage's segments together (s); 0 if the stage is absent.
  double stageDuration(ArmStage stage) const;
  /// The knots' times (s), strictly increasing.
  const std::vector<double>& knotTimes() const { return times_; }
  /// The joint positions at the knots (rad, telescope m).
  const std::vector<ArmVector>& knotPositions() const { return positions_; }
  /// The joint velocities at the knots (rad/s, telescope m/s).
  const std::vector<ArmVector>& knotVelocities() const { return velocities_; }
  /// The stage of each segment (one fewer than the knots).
  const std::vector<ArmStage>& segmentStages() const { return stages_; }
  /// The joint positions at the end (zero when there is no knot).
  ArmVector finalPosition() const { return positions_.empty() ? ArmVector::Zero() : positions_.back(); }

 private:
  std::vector<double> times_;
  std::vector<ArmVector> positions_;
  std::vector<ArmVector> velocities_;
  std::vector<ArmStage> stages_;
};

/// Parameters of the grab manoeuvre planner: speeds, the retract pose, the grasp and the
/// limits of the time scaling.
struct ArmPlannerConfig {
  /// Average gripper speed along the spline (paper Sec. 8.3 limits the average linear
  /// velocity; 0.5 m/s is a calm crane speed for a 12 t machine).
  double linear_speed_mps = 0.5;
  /// Average angular speed of the cabin and the rotator (paper Sec. 8.3; half the M545
  /// slewing limit of 0.6 rad/s).
  double angular_speed_radps = 0.3;
  /// Slower final approach from the pre-grasp point into the trunk.
  double approach_speed_mps = 0.25;
  /// Cartesian spacing of the extension waypoints (each solved with the analytic IK).
  double waypoint_spacing_m = 0.4;
  /// Retracted arm (stage 1 and 2, and every drive): the machine's, HeapKinematicsConfig::
  /// retract_boom_rad etc. (the machine file's `kinematics:` retract_*), which the simulator
  /// starts in and the loaders check against the path footprint; the ArmPlanner refuses
  /// other values (set them in the machine file). Gripper 2.45 m ahead, open jaws 2.90 m.
  double retract_boom_rad = machine::HeapKinematicsConfig{}.retract_boom_rad;
  double retract_dipper_rad = machine::HeapKinematicsConfig{}.retract_dipper_rad;  ///< see retract_boom_rad
  double retract_telescope_m = machine::HeapKinematicsConfig{}.retract_telescope_m;  ///< see retract_boom_rad
  /// Joints within this distance of the retract pose (rad or m) skip stage 1.
  double retract_tolerance = 0.02;
  /// Grasp height above the trunk base (the paper grabs trunks low, near the ground).
  double grasp_height_m = 1.0;
  /// If the trunk is out of reach at grasp_height_m, the grasp height is raised up to this.
  double grasp_height_max_m = 2.0;
  /// Pre-grasp point: the gripper stops this far outside the trunk surface before the
  /// straight, slow approach into the trunk.
  double approach_clearance_m = 0.4;
  /// Widest trunk the open gripper takes (radius; HEAP's general-purpose gripper).
  double max_trunk_radius_m = 0.4;
  /// A trunk beyond the grasp reach by at most this much (and by at most half its radius)
  /// is grabbed short of its axis: the jaws still close around it. 0.05 m = the 5 cm grasp
  /// tolerance of the mission's grasp target; it lets the 7.97 m grasp reach of the HEAP arm take trunks at 8 m.
  double reach_tolerance_m = 0.05;
  /// Singularity margins of the grasp and the extension waypoints: the dipper stays bent by
  /// at least this much (the stretched arm has no radial authority but the telescope, and
  /// a feedback controller flips across the singularity there) ...
  double min_dipper_bend_rad = 0.1;
  /// ... and the telescope this far from its stroke end (ArmIk keeps 0.01 m of stroke).
  double telescope_margin_m = 0.02;
  /// Preferred telescope extension of the grasp pose (the analytic IK picks the nearest feasible).
  double preferred_telescope_m = 0.6;
  /// Fraction of the cylinder speed / pump flow limits the plan may use (margin for
  /// feedback on top of the feed-forward).
  double limit_fraction = 0.7;
  /// Joint acceleration limits of the time scaling: cabin (the slewing actuator allows
  /// 0.5 rad/s^2) and arm joints (arm actuator rate limit 1 unit/s^2).
  double cabin_accel_max_radps2 = 0.3;
  double arm_accel_max = 0.5;  ///< boom and dipper (rad/s^2) and telescope (m/s^2) acceleration limit
  /// Gripper rotator speed limit (rad/s; simulator clamps at 1 rad/s).
  double gripper_yaw_rate_max_radps = 0.5;
  /// The last stretch of the arm before its tip (m) that is the gripper: its link and the
  /// open jaws, which close around the stem. HEAP: 1.2 m (the gripper hangs 0.8 m below the
  /// tip and the jaws open 0.9 m wide). A copy of the simulator's kJawZoneM (the same
  /// gripper): HeapKinematicsConfig, where the machine's geometry lives, has no jaw zone yet;
  /// when it has, this is read from there.
  double gripper_zone_m = 1.2;
  /// The rest of the arm (boom, dipper, telescope) keeps its axis this far (m) from the
  /// target stem's surface through the extension and at the grasp: half the dipper's 0.3 m
  /// (a copy of HeapKinematicsConfig::dipper_radius_m, the thickest link behind the gripper
  /// zone but the boom, which stays higher) plus 0.05 m for the detected axis's error at the
  /// grasp (at most 0.047 m in the mission eval; 2 m higher a lean error adds 2 m x its
  /// tangent, which the tipping margin below covers with it). A close tree puts the dipper
  /// steep and its telescope against the stem above the jaws: the grasp is then taken with
  /// another telescope extension or higher on the stem (up to grasp_height_max_m).
  double stem_clearance_m = 0.2;
  /// ... also from the stem tipped towards the machine by this (rad) about the grasp point:
  /// the stem may lean towards the machine in the true base frame by more than the plan saw
  /// (the base pose estimate's roll and pitch off the truth, or the chassis, legs held,
  /// tipping towards the extended arm after the plan; the controller holds the gripper on
  /// the stem either way). 0.1 rad: in the mission eval (alley 0.3 seed 3, tree t1) the true
  /// base stood pitched 0.098 and rolled 0.049 rad towards the stem when the telescope met
  /// it, leaving 0.11 m of clearance for the 0.11 m telescope where the plan (on the
  /// estimate, without this margin) had kept 0.29 m.
  double tipping_margin_rad = 0.1;

  /// The fields for YAML and the CLI, by their C++ names.
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument, naming the field, for a speed, spacing, fraction or limit that
  /// is not finite and > 0, a non-finite retract pose or a negative grasp height.
  void validate() const;
};

/// The outcome of ArmPlanner::plan().
enum class ArmPlanStatus : std::uint8_t {
  Ok = 0,             ///< a trajectory within every limit
  OutOfReach = 1,     ///< no arm configuration reaches the grasp point
  JointLimit = 2,     ///< a waypoint needs a joint or cylinder beyond its limit
  TrunkTooThick = 3,  ///< trunk radius above the gripper's opening
  Collision = 4,      ///< the manoeuvre's swept volume hits an obstacle (FCL check)
};
/// "ok", "out_of_reach", "joint_limit", "trunk_too_thick" or "collision".
const char* armPlanStatusName(ArmPlanStatus status);

/// Optional obstacle check: a GrabManoeuvreChecker built on trunks and terrain in the
/// map frame plus the base pose in that map. The plan's cabin turn is tested on the arm's
/// links (GrabManoeuvreChecker::checkSwing: the same test as the mission's scan swings and
/// the approach poses' swing check) and taken the way round that is free; the extension on
/// the planar slab (GrabManoeuvreChecker::checkExtension).
struct ArmPlanObstacles {
  const GrabManoeuvreChecker* checker = nullptr;  ///< null: no collision check
  Pose2 base_in_map;                               ///< the machine's base in the checker's map frame
  /// The base's full 3-D pose in that map (roll, pitch, height: the turn's links are placed
  /// on it); absent: level at base_in_map, at the checker's ground height there.
  std::optional<Pose3> base_pose_in_map;
  /// The turn's links grown by this (m, >= 0): the error of the base's pose and of the map's
  /// trunks (the mission's swing_clearance_m).
  double clearance_m = 0.0;
  /// The target's radius among the checker's trunks (the map's; TargetStem), NaN: unknown,
  /// matched by position.
  double target_radius_m = std::numeric_limits<double>::quiet_NaN();
};

/// A planned grab: the status, the joint trajectory and the grasp.
struct ArmPlanResult {
  ArmPlanStatus status = ArmPlanStatus::OutOfReach;  ///< Ok, or why there is no trajectory
  ArmTrajectory trajectory;                          ///< the manoeuvre (empty unless ok())
  std::string reason;            ///< human-readable cause when status != Ok
  Pose3 grasp_pose;              ///< gripper pose in base at the end (roll/pitch 0)
  double grasp_height_m = 0.0;   ///< height above the trunk base actually used
  double grasp_offset_m = 0.0;   ///< grasp point short of the trunk axis (edge of the reach), else 0
  std::vector<Pose3> waypoints;  ///< gripper pose in base at every knot (for plots)
  /// Smallest distance (m) of the arm's axis behind the gripper zone from the target stem's
  /// surface over the extension and at the grasp (ArmPlannerConfig::stem_clearance_m).
  double stem_clearance_m = 0.0;
  /// The cabin's turn of the plan's turn stage (rad, signed, positive counter-clockwise): the
  /// short way to the tree, or the long way round where a checker finds the short way
  /// blocked and that one free; 0 without a turn.
  double cabin_turn_rad = 0.0;
  /// Whether status is Ok.
  bool ok() const { return status == ArmPlanStatus::Ok; }
};

/// Plans the three-stage grab manoeuvre of the HEAP arm in joint space.
class ArmPlanner {
 public:
  /// Throws InvalidArgument for an invalid config or a retract pose beyond a joint or
  /// cylinder limit of `kinematics`.
  explicit ArmPlanner(const machine::HeapKinematics& kinematics, const ArmPlannerConfig& config = ArmPlannerConfig{});
  /// The configuration (validated).
  const ArmPlannerConfig& config() const { return config_; }

  /// Plans the grab of the trunk whose axis meets the ground at `trunk_base_in_base` and
  /// rises along `stem_axis_in_base` (its lean; vertical by default): the grasp point is on
  /// that axis at the grasp height above the base point. Of the grasp heights and telescope
  /// extensions that reach it, the lowest height and the extension nearest
  /// preferred_telescope_m whose arm keeps stem_clearance_m from the stem (behind the
  /// gripper zone) through the extension is taken; none does: the one that keeps the most,
  /// and Collision if its arm would meet the stem. InvalidArgument on non-finite input, a
  /// radius <= 0 or an axis more than 60 deg from the vertical; expected failures come back
  /// as a status.
  ArmPlanResult plan(double cabin_yaw_rad, const machine::ArmJoints& current, const Eigen::Vector3d& trunk_base_in_base,
                     double trunk_radius_m, const ArmPlanObstacles& obstacles = ArmPlanObstacles{},
                     const Eigen::Vector3d& stem_axis_in_base = Eigen::Vector3d::UnitZ()) const;
  /// Smallest distance (m) of the arm's axis behind the gripper zone (boom, dipper,
  /// telescope) from the surface of the stem of radius `trunk_radius_m` along the line
  /// through `stem_point_in_base` along `stem_axis_in_base`, for the cabin yaw and joints.
  double stemClearance(double cabin_yaw_rad, const machine::ArmJoints& joints, const Eigen::Vector3d& stem_point_in_base,
                       const Eigen::Vector3d& stem_axis_in_base, double trunk_radius_m) const;

  /// Grasp reach: the largest horizontal distance from the slewing axis at which the
  /// gripper reaches a point `grasp_z_m` high (base frame) within every joint and cylinder
  /// limit and the singularity margins (min_dipper_bend_rad, telescope_margin_m).
  /// 0 if no distance works at that height. HEAP at 1.4 m: 7.97 m (stretched: 8.00 m).
  double graspReach(double grasp_z_m) const;
  /// The farthest trunk (slewing axis to trunk axis, horizontal) plan() accepts for a trunk
  /// of this radius standing at `trunk_base_z_m`: the grasp reach at the best grasp height
  /// plus the allowed grab short of the axis (min(reach_tolerance_m, radius / 2)).
  double maxTrunkDistance(double trunk_radius_m, double trunk_base_z_m = 0.0) const;

  /// Largest cylinder-speed, flow and acceleration ratio (to the configured fraction of
  /// the limit) over a trajectory sampled every `dt_s`; <= 1 means within limits.
  double limitRatio(const ArmTrajectory& trajectory, double dt_s = 0.01) const;

 private:
  machine::HeapKinematics kin_;  // a copy: small, and callers (Python) need not keep theirs alive
  ArmPlannerConfig config_;
  machine::HeapKinematics grasp_kin_;  // kin_ with the singularity margins as joint limits
};

}  // namespace sylva::planning
