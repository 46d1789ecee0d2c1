#pragma once
// Machine-side tree detection (paper Sec. 6): the scanning manoeuvre on a machine::Machine.
// With the chassis still, the cabin turns +-30 deg in yaw around the direction of the
// expected tree while the two cabin VLP-16 (one rolled 90 deg) stream. The scans are
// stitched from the joint state (chassis roll/pitch from the IMU, cabin yaw from its
// encoder, interpolated per point over each revolution), the machine's own body is removed
// with shapes computed from the machine model (HeapKinematics) and the joint state, and
// TreeDetector runs on a 6 x 6 m patch around the expected tree.
//
// Three levels for the mission code:
//   - machineBodyShapes(): SelfFilter shapes for a joint state;
//   - SweepCollector: passive; feed it every MachineState and every LidarScan, get the
//     local map (the mission keeps control of the cabin);
//   - scanAndDetect(): drives the cabin through the sweep itself and detects.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/machine/machine.hpp"
#include "sylva/perception/local_map.hpp"
#include "sylva/perception/tree_detector.hpp"

namespace sylva::perception {

/// Sizes of the body parts the kinematic model has no geometry for (HeapKinematicsConfig
/// gives the joints and link lengths; these give the volumes around them).
struct MachineBodyConfig {
  /// Chassis box in `base`: centre and half extents (M545 chassis about 4.6 x 1.9 x 0.7 m,
  /// the box of the simulator's model).
  std::vector<double> chassis_centre_m{-0.1, 0.0, 1.45};
  std::vector<double> chassis_half_extents_m{2.3, 0.95, 0.35};  ///< see chassis_centre_m (m)
  /// Cabin box in `cabin` (turns with the cabin yaw): cabin + counterweight, about 2.2 x 1.8 x 1.4 m.
  std::vector<double> cabin_centre_m{-0.5, 0.0, 2.5};
  std::vector<double> cabin_half_extents_m{1.1, 0.9, 0.7};  ///< see cabin_centre_m (m)
  double leg_radius_m = 0.15;     ///< leg beam around the hip-to-wheel-centre axis
  /// Tyre volume: a cylinder of the wheel radius along the axle, this wide. A full wheel
  /// diameter: the hub motor bulges and the tyre deforms sideways (and the simulator draws a sphere).
  double wheel_shape_width_m = 1.1;
  double boom_radius_m = 0.25;    ///< boom beam + cylinders
  double dipper_radius_m = 0.20;  ///< dipper + telescope
  double gripper_radius_m = 0.30; ///< harvester head hanging below the tip (rotator + grapple)

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v) {
    v.field("chassis_centre_m", chassis_centre_m);
    v.field("chassis_half_extents_m", chassis_half_extents_m);
    v.field("cabin_centre_m", cabin_centre_m);
    v.field("cabin_half_extents_m", cabin_half_extents_m);
    v.field("leg_radius_m", leg_radius_m);
    v.field("wheel_shape_width_m", wheel_shape_width_m);
    v.field("boom_radius_m", boom_radius_m);
    v.field("dipper_radius_m", dipper_radius_m);
    v.field("gripper_radius_m", gripper_radius_m);
  }
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// The machine body in `base` for a joint state: chassis, cabin (turned by the cabin yaw),
/// 4 legs, 4 wheels (steered), boom, dipper + telescope, gripper.
std::vector<BodyShape> machineBodyShapes(const machine::HeapKinematics& kinematics, const machine::MachineState& state,
                                         const MachineBodyConfig& body = {});

/// The sweep of the cabin LiDARs around the expected tree and the detection on it (paper
/// Sec. 6); angles in rad, rates in rad/s, times in s.
struct MachineSweepConfig {
  /// LiDARs stitched into the local map (paper Sec. 6: the two cabin VLP-16).
  std::vector<std::string> sensors{"cabin_left", "cabin_right"};
  /// Sweep around the direction of the expected tree (paper Sec. 6: +-30 deg).
  double sweep_half_angle_rad = 0.5235987755982988;
  /// Sweep rate: 0.15 rad/s turns the rolled VLP-16's 2-deg beam fan by 0.86 deg per 10 Hz
  /// revolution, so the vertical scan lines interleave (8 s for the +-30 deg sweep).
  double sweep_rate_radps = 0.15;
  /// Slew to the sweep start (below the M545's 0.6 rad/s) and the P gain that stops it.
  double slew_rate_radps = 0.5;
  double slew_gain_per_s = 2.0;  ///< see slew_rate_radps
  /// Integral gain of the cabin yaw loop (slew and sweep). The machine's cabin command is a
  /// rate; a velocity-servoed slew drive on a rolled chassis lags it by the servo error that
  /// balances the gravity torque of cabin and arm about the tilted slew axis (in the
  /// simulator up to ~0.1 rad/s at 0.15 rad/s), so without integral action the slew stops
  /// short and the sweep crawls. The sweep tracks psi_ref(t) = psi_0 + rate t with
  /// rate + kp e + ki int(e). PI zero at ki / kp = 0.5 /s, well below the loop's ~2 /s.
  double yaw_integral_gain_per_s2 = 1.0;
  /// Largest cabin rate the sweep loop may command to catch up (M545: 0.6 rad/s).
  double max_cabin_rate_radps = 0.6;
  double slew_tolerance_rad = 0.01;  ///< the slew has reached the sweep start within this
  /// A cabin that stalls short of the sweep start is accepted when it is within this of it
  /// (a velocity-servoed slew on a rolled chassis holds a steady offset against the gravity
  /// torque of cabin and arm; the sweep then starts where the cabin stands, the +-30 deg
  /// still span the tree).
  double slew_accept_rad = 0.1;
  /// Stalled: |cabin yaw rate| below slew_stall_rate_radps for slew_stall_s.
  double slew_stall_rate_radps = 0.02;
  double slew_stall_s = 0.5;  ///< see slew_stall_rate_radps
  /// Tuck the arm before the slew: the sweep may begin with the arm anywhere, and an arm held
  /// out (a transport pose with the dipper hanging, boom 0.6, dipper -2.0 rad) puts the dipper
  /// on a ~3.9 m circle around the slew axis, where it hits the trunks beside the tree being
  /// scanned (measured in the simulator, docs/perception.md).
  bool tuck_arm = true;
  /// The tuck pose's boom and dipper angles (rad; the telescope goes in). NaN (the default):
  /// the kinematics' retracted arm (HeapKinematics::retractPose, the machine file's
  /// retract_*: boom 1.15, dipper -2.55 rad, telescope 0, the tip 2.45 m from the slew axis),
  /// the arm the mission drives and swings with, which the machine file holds inside the path
  /// footprint, so the sweep swings the arm its start and approach were found free for. Both
  /// finite: another pose (within the joint limits), the telescope then fully in.
  double tuck_boom_rad = std::numeric_limits<double>::quiet_NaN();
  double tuck_dipper_rad = std::numeric_limits<double>::quiet_NaN();  ///< see tuck_boom_rad
  double tuck_gain_per_s = 1.5;   ///< P gain of the arm joints towards the tuck pose
  double tuck_rate_radps = 0.3;   ///< joint rate limit while tucking (m/s for the telescope)
  double tuck_tolerance_rad = 0.03;  ///< the arm is tucked within this of every joint's target
  /// Give up when a phase takes longer than this (the machine does not follow).
  double max_phase_s = 30.0;
  /// The patch detected around the expected tree (paper Sec. 9.3: 6 x 6 m patches).
  double patch_half_size_m = 3.0;
  /// Cabin joint origin: HeapKinematics' `cabin` frame shares the `base` origin (the
  /// LidarScan extrinsics are base_T_sensor at cabin yaw 0), hence zero here.
  LocalMapAssemblerConfig assembler = [] {
    LocalMapAssemblerConfig c;
    c.cabin_joint_xyz_m = {0.0, 0.0, 0.0};
    c.cabin_crop_box_m = {-1.0, -8.0, -1.0, 8.0, 8.0, 10.0};  // arm reach 8 m (paper Sec. 9.2), ground to crowns
    return c;
  }();
  SelfFilterConfig self_filter;  ///< the machine self-filter's padding
  MachineBodyConfig body;        ///< the machine body's volumes
  TreeDetectorConfig detector;  ///< crop_box_xy_m is set per call to the patch

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v) {
    v.field("sweep_half_angle_rad", sweep_half_angle_rad);
    v.field("sweep_rate_radps", sweep_rate_radps);
    v.field("slew_rate_radps", slew_rate_radps);
    v.field("slew_gain_per_s", slew_gain_per_s);
    v.field("yaw_integral_gain_per_s2", yaw_integral_gain_per_s2);
    v.field("max_cabin_rate_radps", max_cabin_rate_radps);
    v.field("slew_tolerance_rad", slew_tolerance_rad);
    v.field("slew_accept_rad", slew_accept_rad);
    v.field("slew_stall_rate_radps", slew_stall_rate_radps);
    v.field("slew_stall_s", slew_stall_s);
    v.field("max_phase_s", max_phase_s);
    v.field("tuck_arm", tuck_arm);
    v.field("tuck_boom_rad", tuck_boom_rad);
    v.field("tuck_dipper_rad", tuck_dipper_rad);
    v.field("tuck_gain_per_s", tuck_gain_per_s);
    v.field("tuck_rate_radps", tuck_rate_radps);
    v.field("tuck_tolerance_rad", tuck_tolerance_rad);
    v.field("patch_half_size_m", patch_half_size_m);
    v.nested("assembler", assembler);
    v.nested("self_filter", self_filter);
    v.nested("body", body);
    v.nested("detector", detector);
  }
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Collects the sweep: every MachineState (for the yaw and roll/pitch at any time) and every
/// LidarScan of the configured sensors. Scans are placed from the joint state only.
class SweepCollector {
 public:
  /// `kinematics` must outlive the collector; validates `config` (InvalidArgument).
  SweepCollector(const machine::HeapKinematics& kinematics, const MachineSweepConfig& config = {});
  /// The configuration in use.
  const MachineSweepConfig& config() const { return config_; }

  /// Records a state (call every control cycle; states must come in time order).
  void addState(const machine::MachineState& state);
  /// Adds a scan of a configured sensor; the cabin yaw at its first and last point comes from
  /// the recorded states. False (not added) for another sensor, an empty scan or a scan
  /// older than the first recorded state.
  bool addScan(const machine::LidarScan& scan);
  /// Forgets the scans (keeps the states), e.g. at the start of the sweep.
  void clearScans();
  /// The scans collected since the last clearScans().
  const std::vector<SweepScan>& scans() const { return scans_; }
  /// States recorded.
  std::size_t stateCount() const { return times_.size(); }

  /// The stitched, self-filtered local map (gravity-aligned, origin at `base`, x along the
  /// base heading). `self_filtered` receives the number of machine points removed.
  PointCloud localMap(LocalMapReport* report = nullptr, std::size_t* self_filtered = nullptr) const;
  /// map_T_local from the last state's base pose (translation + base yaw).
  Eigen::Isometry3d mapFromLocal() const;
  /// The last recorded state (InvalidArgument when none was recorded).
  const machine::MachineState& lastState() const;

 private:
  double yawAt(double t) const;
  const machine::HeapKinematics& kin_;
  MachineSweepConfig config_;
  LocalMapAssembler assembler_;
  std::vector<double> times_;
  std::vector<double> yaws_;  ///< unwrapped cabin yaw
  std::vector<machine::MachineState> states_;
  std::vector<SweepScan> scans_;
  std::size_t scan_filtered_ = 0;  ///< cabin and arm points removed per scan (cabin frame)
};

/// How a sweep ended: done, a bad machine state, the machine refused a command, a phase
/// timed out, or no scans came.
enum class SweepStatus { Ok = 0, InvalidState = 1, MachineRejected = 2, Timeout = 3, NoScans = 4 };
/// The status's name ("ok", "invalid_state", ...).
const char* sweepStatusName(SweepStatus s);

/// A sweep and the detection on its local map.
struct SweepDetectionResult {
  SweepStatus sweep_status = SweepStatus::Ok;  ///< how the sweep ended
  std::string message;               ///< why the sweep failed (empty when Ok)
  DetectionResult detection;         ///< trees in the local frame; target near the expected tree
  std::vector<TreeDetection> trees_in_map;  ///< the same trees in the map frame
  PointCloud local_map;              ///< the stitched, self-filtered map (local frame)
  Eigen::Isometry3d map_T_local = Eigen::Isometry3d::Identity();  ///< local frame -> map frame
  Eigen::Vector2d expected_in_local = Eigen::Vector2d::Zero();    ///< the expected tree in the local frame (m)
  LocalMapReport assembly;              ///< what the assembly did
  std::size_t self_filtered_points = 0;  ///< machine points removed
  double sweep_duration_s = 0.0;     ///< machine time of the sweep
  /// Cabin yaw minus the sweep start when the sweep began (non-zero when the slew stalled
  /// within slew_accept_rad of it).
  double slew_error_rad = 0.0;
  double detect_time_s = 0.0;        ///< wall time of assembly + filter + detection
  /// Process CPU time of the same (all threads): on a shared machine wall time overstates it.
  double detect_cpu_s = 0.0;
  /// The grasp target in the map frame, or nullptr.
  const TreeDetection* targetInMap() const {
    return detection.target_index >= 0 ? &trees_in_map[static_cast<std::size_t>(detection.target_index)] : nullptr;
  }
};

/// Detects on a collected sweep: the patch of half size patch_half_size_m around
/// `expected_map_xy` (map frame), the closest detection is the target.
SweepDetectionResult detectFromSweep(const SweepCollector& collector, const Eigen::Vector2d& expected_map_xy);

/// The whole manoeuvre on a machine: slews the cabin to (direction of the tree) - half angle,
/// sweeps to + half angle collecting scans, stops the cabin, detects. The chassis is held
/// (hold_legs, zero speed). Never throws for machine problems: sweep_status says what failed
/// (on Timeout during the sweep the detection still runs on the scans of the part swept).
SweepDetectionResult scanAndDetect(machine::Machine& machine, const machine::HeapKinematics& kinematics,
                                   const Eigen::Vector2d& expected_map_xy, const MachineSweepConfig& config = {});

}  // namespace sylva::perception
