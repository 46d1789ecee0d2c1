#pragma once
// Kinematic and hydraulic parameters of HEAP (Menzi Muck M545) and the forward/inverse
// kinematics of its legs, cabin and arm. Frames (REP 103): `base` has its origin on the
// ground below the cabin's slewing axis with the chassis level at nominal height, x
// forward, y left, z up; `cabin` is `base` turned by the cabin yaw about z.
//
// Leg i: hip (flexion axis along y, abduction axis along x) at `leg_mount_xyz[i]`; a
// rigid leg of length `leg_length_m` to the wheel centre; a steering joint about the leg
// axis; a wheel of radius `wheel_radius_m`. With flexion f and abduction a the wheel centre
// is  c = hip + Rx(a) Ry(f) [0, 0, -L]^T = hip + L [-sin f, cos f sin a, -cos f cos a]^T.
//
// Arm (planar in the cabin x-z plane): boom pivot at (boom_pivot_x_m, boom_pivot_z_m),
// boom angle q1 from horizontal (+ up), dipper angle q2 relative to the boom (- folds
// down), telescope extension d along the dipper, gripper hanging `gripper_drop_m` below
// the tip (the paper fixes gripper roll and pitch). In cabin coordinates (r, z):
//   tip = pivot + Lb [cos q1, sin q1] + (Ld + d) [cos(q1+q2), sin(q1+q2)],
//   gripper = tip - [0, gripper_drop_m].
#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/polygon.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/machine/hydraulics.hpp"
#include "sylva/machine/machine.hpp"
#include "sylva/machine/machine_model.hpp"

namespace sylva::machine {

/// Key of the kinematics section in the machine file (config/machines/heap.yaml).
constexpr const char* kMachineFileKinematicsSection = "kinematics";

/// The kinematic, inertial and hydraulic parameters of HEAP, in the `base` frame. The
/// defaults are those of the M545 class (the comments say where each comes from).
struct HeapKinematicsConfig {
  // ---- masses (M545 ~12 t operating weight, split by component size) ----
  double chassis_mass_kg = 6200.0;   ///< chassis + engine
  double cabin_mass_kg = 2800.0;     ///< cabin + counterweight
  double arm_mass_kg = 1000.0;       ///< boom, dipper, telescope and gripper
  double leg_mass_kg = 250.0;        ///< one leg (x4)
  double wheel_mass_kg = 250.0;      ///< one wheel + hub motor (x4); total 12 t
  /// Chassis principal inertia (kg m^2) about its centre of mass (box 5 x 2.2 x 1 m of 6.2 t).
  std::vector<double> chassis_inertia_kgm2 = {3000.0, 13400.0, 15400.0};

  // ---- legs, in LF, RF, LR, RR order ----
  /// Hip joint positions in `base` [x, y, z] x 4. Wheel base ~4.8 m, track ~1.9 m (M545).
  std::vector<double> leg_mount_xyz = {1.60, 0.95, 1.65, 1.60, -0.95, 1.65, -1.80, 0.95, 1.65, -1.80, -0.95, 1.65};
  double leg_length_m = 1.30;          ///< hip to wheel centre
  double wheel_radius_m = 0.55;        ///< M545 forestry tyres ~1.1 m diameter
  /// Tyre width (M545 forestry tyres): with the 1.9 m track the wheels are 2.4 m wide over
  /// the tyres, the path footprint's width (paper Sec. 9.2). The simulator's tyre is a
  /// cylinder of this width where it meets trunks (requireFootprintsHoldTyres).
  double wheel_width_m = 0.50;
  /// Neutral flexion: front wheels ahead of the hips (f < 0), rear wheels behind (f > 0),
  /// so the wheel contacts are on the ground (z = 0) with the chassis at nominal height.
  double front_flexion_neutral_rad = -0.55;
  double rear_flexion_neutral_rad = 0.55;  ///< neutral flexion of the rear legs (see front)
  double flexion_min_rad = -1.2;       ///< mechanical stop of the hip flexion, lower
  double flexion_max_rad = 1.2;        ///< mechanical stop of the hip flexion, upper
  double abduction_limit_rad = 0.30;   ///< |abduction| (not used by the controllers, paper Sec. 7.1)
  double steering_limit_rad = 0.60;    ///< |steering| of every leg (~34 deg, M545 all-wheel steering)
  double steering_rate_radps = 0.40;   ///< steering cylinder speed as joint rate
  double max_speed_mps = 1.5;          ///< autonomous driving speed limit (site driving)
  double max_accel_mps2 = 0.5;         ///< autonomous driving acceleration limit
  /// Flexion cylinder lever: joint torque = force * lever (N m per N).
  double flexion_lever_m = 0.45;
  double flexion_max_force_n = 4.0e5;  ///< flexion cylinder force limit (350 bar on ~0.011 m^2)

  // ---- cabin ----
  double cabin_yaw_rate_radps = 0.6;   ///< slewing speed limit (M545 ~6 rpm)
  /// The slewing cabin's body (cab, engine hood and counterweight) as a box in the cabin
  /// frame: its centre this far ahead of the slewing axis (negative: behind it, the tail
  /// that swings out), 2.2 m long, 1.8 m wide, from 1.8 m to 3.2 m above the base origin
  /// (M545 class: tail corners 1.84 m from the axis, inside the 2.0 m tail-swing circle of
  /// MachineModel::cabin_swing_radius_m). The simulator's cabin geom and the swing check's
  /// cabin are this box.
  double cabin_body_x_m = -0.5;
  double cabin_body_length_m = 2.2;   ///< along the cabin's x (m), see cabin_body_x_m
  double cabin_body_width_m = 1.8;    ///< across the cabin (m), see cabin_body_x_m
  double cabin_body_bottom_z_m = 1.8; ///< bottom above the base origin (m), see cabin_body_x_m
  double cabin_body_height_m = 1.4;   ///< bottom to top (m), see cabin_body_x_m

  // ---- arm (stretched reach 8 m = 0.55 + 3.6 + 2.5 + 1.35, paper Sec. 9.2 "about 8 m") ----
  double boom_pivot_x_m = 0.55;    ///< boom pivot ahead of the slewing axis (cabin frame)
  double boom_pivot_z_m = 2.20;    ///< boom pivot height above the base origin
  double boom_length_m = 3.60;     ///< boom pivot to dipper joint
  double dipper_length_m = 2.50;   ///< dipper joint to the telescope's retracted tip
  double telescope_max_m = 1.35;   ///< telescope stroke
  double gripper_drop_m = 0.80;    ///< gripper point below the arm tip (gripper hanging)
  double boom_min_rad = -0.90;     ///< boom joint limit, lower (from horizontal, + up)
  double boom_max_rad = 1.20;      ///< boom joint limit, upper
  double dipper_min_rad = -2.70;   ///< dipper joint limit relative to the boom, folded
  double dipper_max_rad = 0.10;    ///< dipper joint limit relative to the boom, stretched
  double gripper_yaw_limit_rad = 3.14159;  ///< rotator turns (nearly) fully
  /// Distance between the open jaws (m): the gripper's 0.9 m width (MachineModel::arm_slab_width_m's
  /// source). ArmState::gripper_opening is the jaws' distance as a fraction of it.
  double gripper_jaw_span_m = 0.9;
  /// Time (s) the jaws take to close fully from fully open (and to open again): 2 s. The
  /// simulator moves them at this rate; the CAN test controller's kinematic plant
  /// (hardware::KinematicHeapPlantConfig::gripper_close_time_s) defaults to it.
  double gripper_close_time_s = 2.0;
  /// The last stretch of the dipper and telescope before the arm tip (m) that is the gripper:
  /// its link and the open jaws, which close AROUND a stem, so a stem there is grasped, not hit.
  /// The simulator's trunks do not collide with it (the rest of the arm does), the arm planner
  /// keeps the rest of the arm off the target stem (ArmPlanner::stemClearance). The model has
  /// no rotator link beside the trunk: the dipper runs straight to the tip above the grasp
  /// point, so with 0.7 m its folded end met a 0.5 m DBH trunk at 4.5 m reach and the gripper
  /// stopped 7 cm short (measured in the simulator); 1.2 m covers the steepest dipper at grasp
  /// height (the gripper hangs gripper_drop_m 0.8 m below the tip, the jaws open 0.9 m).
  double gripper_jaw_zone_m = 1.2;
  /// Radii (m) of the arm's links as capsules about their axes in the cabin's x-z plane, the
  /// simulator's collision geoms: the boom (pivot to elbow), the dipper (elbow to its end
  /// dipper_length_m on), the telescope inside it (to the arm tip) and the gripper (rotator
  /// and jaws' hinge) a sphere at the arm tip (HeapKinematics::armOutline).
  double boom_radius_m = 0.20;
  double dipper_radius_m = 0.15;     ///< see boom_radius_m
  double telescope_radius_m = 0.11;  ///< see boom_radius_m
  double gripper_radius_m = 0.25;    ///< see boom_radius_m
  /// The retracted arm, the one place it is defined: the pose the mission drives, swings and
  /// scans in (ArmPlanner's retract stage and the mission's retract_arm drive to it; the
  /// ArmPlanner refuses a config with another) and the simulator starts in. Boom up, dipper folded
  /// under it, telescope in: the gripper hangs 2.45 m ahead of the slewing axis at 2.22 m, its
  /// open jaws reach 2.90 m ahead, the dipper's end 2.60 m; inside the 3.1 m of the path
  /// footprint and equal to MachineModel::arm_retracted_reach_m (requireRetractedArmInFootprint).
  double retract_boom_rad = 1.15;
  double retract_dipper_rad = -2.55;  ///< dipper angle of the retracted arm (rad), see retract_boom_rad
  double retract_telescope_m = 0.0;   ///< telescope of the retracted arm (m), see retract_boom_rad

  // ---- hydraulics ----
  CylinderConfig boom_cylinder{1.0, 1.6, 1.5, 0.16, 0.09, 0.95, 2.55, 0.30, 3.5e7};     ///< boom lift cylinder (M545 boom class)
  CylinderConfig dipper_cylinder{0.7, 1.5, 2.9, 0.14, 0.08, 0.85, 2.25, 0.35, 3.5e7};   ///< dipper cylinder
  CylinderConfig telescope_cylinder{0.0, 0.0, 0.0, 0.10, 0.06, 2.0, 3.35, 0.40, 3.5e7}; ///< telescope (linear) cylinder
  /// Pump flow available for the arm (m^3/s): 300 l/min (M545 load-sensing pump class).
  double pump_flow_max_m3ps = 0.005;
  HydraulicActuatorConfig steering_actuator{0.04, 0.08, 0.40};  ///< steering joints (rate limit = steering_rate_radps)
  HydraulicActuatorConfig arm_actuator{0.04, 0.08, 1.0};        ///< arm joint velocity response
  HydraulicActuatorConfig cabin_actuator{0.05, 0.2, 0.5};       ///< slewing drive

  int control_rate_hz = 100;  ///< paper Sec. 4.1: control loops at 100 Hz

  /// Defaults of the `kinematics:` section of config/machines/heap.yaml.
  static HeapKinematicsConfig heapDefault() { return HeapKinematicsConfig{}; }
  /// Loads the machine file (config/machines/heap.yaml: MachineModel keys plus a
  /// `kinematics:` section with these fields) or a flat file of these fields only.
  /// Unknown keys are an error; missing keys keep the defaults.
  static HeapKinematicsConfig fromYaml(const std::string& path);
  /// fromYaml() from the text of such a file; errors name `source`.
  static HeapKinematicsConfig fromYamlText(const std::string& text, const std::string& source = "<yaml>");
  /// The fields as YAML (a flat file of the kinematics keys).
  std::string toYaml() const;
  /// Operating mass (kg): chassis, cabin, arm, legs and wheels.
  double totalMassKg() const { return chassis_mass_kg + cabin_mass_kg + arm_mass_kg + 4.0 * (leg_mass_kg + wheel_mass_kg); }

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Arm joint positions (planar arm + gripper yaw).
struct ArmJoints {
  double boom_rad = 0.0;         ///< boom angle from horizontal, + up
  double dipper_rad = -1.5;      ///< dipper angle relative to the boom, - folds down
  double telescope_m = 0.0;      ///< telescope extension along the dipper
  double gripper_yaw_rad = 0.0;  ///< rotator angle relative to the cabin
};

/// The joints of a machine state's arm (boom, dipper, telescope and gripper yaw; the free-hanging
/// gripper roll and pitch, the rates and the jaw opening are not joints of the kinematic model):
/// what HeapKinematics' forward kinematics and the arm planner take for "the arm now".
inline ArmJoints armJoints(const MachineState& state) {
  ArmJoints q;
  q.boom_rad = state.arm.boom_rad;
  q.dipper_rad = state.arm.dipper_rad;
  q.telescope_m = state.arm.telescope_m;
  q.gripper_yaw_rad = state.arm.gripper_yaw_rad;
  return q;
}

/// The arm seen from above with the cabin facing forward (cabin frame, m): every link's
/// capsule, the gripper's sphere and the open jaws (a disc of gripper_jaw_span_m about the
/// gripper point, where the simulator's jaws catch stems) projected on the ground plane.
struct ArmOutline {
  double ahead_m = 0.0;       ///< the farthest point ahead of the slewing axis (x max)
  double behind_m = 0.0;      ///< the nearest point (x min; the boom pivot's capsule end)
  double half_width_m = 0.0;  ///< the farthest point to either side (|y| max)
  std::string farthest_part;  ///< "boom", "dipper", "telescope", "gripper" or "open jaws": what reaches ahead_m
};

/// Outcome of the arm inverse kinematics.
enum class IkStatus : std::uint8_t {
  Ok = 0,          ///< the joints reach the target within their limits
  OutOfReach = 1,  ///< no arm pose reaches the target
  JointLimit = 2,  ///< the target is reached only with a joint beyond its limit
};

/// Arm IK result: the cabin yaw that faces the target and the arm joints.
struct ArmIkSolution {
  IkStatus status = IkStatus::OutOfReach;  ///< whether `joints` reach the target
  double cabin_yaw_rad = 0.0;              ///< cabin yaw relative to the base that faces the target
  ArmJoints joints;                        ///< the joints (the best found when status is not Ok)
};

/// Forward and inverse kinematics. Immutable after construction; share by const reference.
class HeapKinematics {
 public:
  /// Kinematics of the machine `config` describes; InvalidArgument if it is invalid.
  explicit HeapKinematics(const HeapKinematicsConfig& config = HeapKinematicsConfig{});
  /// The parameters.
  const HeapKinematicsConfig& config() const { return config_; }

  // ---- legs ----
  /// Hip joint position of `leg` in `base` (m).
  Eigen::Vector3d hip(Leg leg) const;
  /// Neutral flexion (rad) of `leg`: the front or rear value of the config.
  double neutralFlexion(Leg leg) const;
  /// Wheel centre in `base` (m) for the given flexion and abduction (rad).
  Eigen::Vector3d wheelCenter(Leg leg, double flexion_rad, double abduction_rad = 0.0) const;
  /// Lowest wheel point in `base` (m) with the chassis level, for the given joints (rad).
  Eigen::Vector3d contactPoint(Leg leg, double flexion_rad, double abduction_rad = 0.0) const;
  /// Leg IK: flexion and abduction (rad) that put the wheel centre closest to `wheel_center`
  /// (`base`, m; its direction from the hip counts, the leg length is fixed). False if the direction needs
  /// a joint beyond its limit (the values are then clamped).
  bool legIk(Leg leg, const Eigen::Vector3d& wheel_center, double& flexion_rad, double& abduction_rad) const;
  /// Flexion (rad) that puts the hip `hip_height_m` above the contact (on the leg's neutral
  /// branch); clamped to the reachable range.
  double flexionForHipHeight(Leg leg, double hip_height_m) const;
  /// Quasi-static map between the flexion actuator torque and the vertical wheel load:
  /// tau = dx * Fz with dx the wheel centre's x offset from the hip (leg statics): the
  /// vertical load (N) for a flexion torque (N m) at `flexion_rad`.
  double verticalForceFromTorque(Leg leg, double flexion_rad, double torque_nm) const;
  /// The inverse map: the flexion torque (N m) that carries a vertical load `force_n` (N).
  double torqueFromVerticalForce(Leg leg, double flexion_rad, double force_n) const;
  /// Wheel contact positions (x, y) in `base` (m) at neutral flexion, used by Ackermann steering.
  std::array<Eigen::Vector2d, kLegCount> neutralContactsXy() const;
  /// The tyre of `leg` seen from above (`base`, m, counter-clockwise): the rectangle of the
  /// tyre's diameter (2 wheel_radius_m, along its rolling direction) by its width
  /// (wheel_width_m) about the wheel centre at `flexion_rad`, abduction 0, steered by
  /// `steering_rad`. The flexion tilts the wheel about its axle, which leaves the outline as it is.
  Polygon2 tyreOutline(Leg leg, double flexion_rad, double steering_rad = 0.0) const;

  // ---- cabin and arm ----
  /// Gripper position in the cabin frame (m) for the arm joints `q`.
  Eigen::Vector3d gripperInCabin(const ArmJoints& q) const;
  /// Gripper pose in `base` (m, rad): position and yaw (cabin yaw + gripper yaw), roll/pitch 0.
  Pose3 gripperInBase(double cabin_yaw_rad, const ArmJoints& q) const;
  /// d(r, z)/d(boom, dipper, telescope) of the gripper in the cabin plane (m/rad, m/m).
  Eigen::Matrix<double, 2, 3> armJacobian(const ArmJoints& q) const;
  /// Arm IK for a gripper position `target_in_base` (m; the cabin faces the target) with
  /// the gripper yaw chosen so the gripper's yaw is `gripper_world_yaw_rad` relative to
  /// the base. Prefers the telescope at `preferred_telescope_m` and an elbow-down dipper.
  ArmIkSolution armIk(const Eigen::Vector3d& target_in_base, double gripper_world_yaw_rad = 0.0,
                      double preferred_telescope_m = 0.5) const;
  /// Geometric reach: horizontal distance from the slewing axis of the gripper at height
  /// `gripper_height_m` (base frame) with the telescope fully out and boom and dipper in
  /// line, 0 if that height is out of reach. HEAP: 8.00 m at 1.4 m height (the boom pivot
  /// height minus the gripper drop). It is a singular pose: ArmPlanner::graspReach is the
  /// reach a grasp can be planned and tracked at.
  double stretchedReach(double gripper_height_m) const;
  /// The retracted arm of the config (retract_boom_rad, retract_dipper_rad,
  /// retract_telescope_m; gripper yaw 0: it faces along the cabin).
  ArmJoints retractPose() const;
  /// The arm at `q` seen from above with the cabin forward (ArmOutline): the links' capsules
  /// (boom_radius_m, dipper_radius_m, telescope_radius_m), the gripper sphere at the arm tip
  /// (gripper_radius_m) and the open jaws about the gripper point (gripper_jaw_span_m / 2).
  ArmOutline armOutline(const ArmJoints& q) const;
  /// Whether every arm joint of `q` lies within its limits, allowing `tolerance` (rad or m).
  bool armJointsWithinLimits(const ArmJoints& q, double tolerance = 1e-9) const;
  /// Cylinder lengths [boom, dipper, telescope] (m) for the arm joints.
  Eigen::Vector3d cylinderLengths(const ArmJoints& q) const;
  /// Pump flow (m^3/s) the arm needs for the joint velocities `qdot` [boom, dipper (rad/s),
  /// telescope (m/s)] at `q`.
  double armFlow(const ArmJoints& q, const Eigen::Vector3d& qdot) const;

 private:
  HeapKinematicsConfig config_;
};

/// Throws InvalidArgument unless both footprints of `model` (path_footprint_xy and
/// approach_footprint_xy) contain the outline of every tyre (HeapKinematics::tyreOutline)
/// with the wheels straight ahead at neutral flexion, the legs as the mission drives: the
/// machine the planner plans for must be the one that drives. The message starts with
/// `source` (the machine file) and names the footprint, the leg, how far its tyre reaches
/// past the footprint and the kinematic keys the tyre's place follows from. The machine
/// file loaders (MachineModel::fromYaml, HeapKinematicsConfig::fromYaml) call it.
/// Not covered: a steered tyre's corners reach further out (0.95 + 0.25 cos s + 0.55 sin s
/// for HEAP: 1.32-1.36 m at the 0.24-0.33 rad of an 8.3 m arc), inside the band the
/// footprint sweeps along the arc; a leg flexed towards its limit (the chassis balancer)
/// takes its tyre past the footprint's ends (docs/sim.md, "The simulated machine's tyres
/// and the footprint").
void requireFootprintsHoldTyres(const MachineModel& model, const HeapKinematics& kinematics,
                                const std::string& source = "");

/// Throws InvalidArgument unless the retracted arm (HeapKinematics::retractPose, seen from
/// above with the cabin forward: armOutline, all its links, the gripper and the open jaws)
/// lies inside the path footprint (path_footprint_xy) and reaches as far ahead as
/// MachineModel::arm_retracted_reach_m says (within 5 cm): the planner's free path and start
/// must hold the arm the machine drives and starts with, and the grab manoeuvre check's turn
/// must be of that arm. The message starts with `source` and names the footprint or
/// arm_retracted_reach_m, the retract pose's keys and how far the arm reaches. The machine
/// file loaders call it.
void requireRetractedArmInFootprint(const MachineModel& model, const HeapKinematics& kinematics,
                                    const std::string& source = "");

}  // namespace sylva::machine
