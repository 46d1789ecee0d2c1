#pragma once
// Arm inverse kinematics as a hierarchy of prioritised tasks (paper Sec. 7.2, Table "arm
// controller tasks", after Bellicoso et al. 2016), solved as a stack of QPs (ALGLIB minqp)
// over the joint velocities x = [cabin yaw rate, boom, dipper, telescope, rotator rate]:
//   1  equations of motion: quasi-static, tau = G(q) + J^T f_load, gives the cylinder
//      forces F_i = tau_i / l_i'(q) the force limits act on (the valves are velocity
//      controlled, so joint velocities are the decision variables)
//   2  pump flow limit          sum_i max(A_p,i l_i' qd_i, -A_a,i l_i' qd_i) <= Q_max
//   3  cylinder force, velocity and position limits (linearised one cycle ahead)
//   4  end-effector orientation (gripper yaw) and position (3D, base frame)
//   5  (lowest) the planned joint trajectory, which resolves the arm's redundancy
// Levels 1-3 are inequalities that the zero velocity always satisfies, so they hold
// exactly (hard constraints of every lower level); level k+1 is solved in the null space
// of the tasks above it: x = x_k + Z_k w.
#include <Eigen/Core>
#include <cstdint>

#include "sylva/core/config.hpp"
#include "sylva/machine/heap_kinematics.hpp"

namespace sylva::control {

/// x = [cabin yaw rate, boom, dipper, telescope, gripper yaw rate] (rad/s, m/s).
using ArmVelocity = Eigen::Matrix<double, 5, 1>;

/// Parameters of the task-priority arm IK (paper Sec. 7.2, Table "task priorities"):
/// level 1-3 limits, level 4 the gripper task, level 5 the planned joints.
struct ArmIkConfig {
  double position_gain_per_s = 2.0;   ///< feedback on the gripper position error (level 4)
  double yaw_gain_per_s = 2.0;        ///< feedback on the gripper yaw error (level 4)
  double joint_gain_per_s = 1.0;      ///< feedback on the planned joints (level 5)
  double yaw_weight_m_per_rad = 2.0;  ///< yaw vs position in level 4 (2 m per rad: 3 deg ~ 10 cm)
  /// Fraction of the cylinder speed and pump flow limits the IK may command (the valves'
  /// lag and the simulator's own limiter must never be reached).
  double limit_fraction = 0.9;
  /// Cylinder strokes and joint ranges are approached at most at this rate (1/s) and kept
  /// this far inside (m of stroke or rad / m of joint).
  double position_limit_gain_per_s = 2.0;
  double position_limit_margin = 0.01;  ///< see position_limit_gain_per_s (m of stroke, rad or m of joint)
  /// The dipper is kept bent by at least this much (an upper limit on the dipper angle,
  /// like a joint limit): at the stretched arm the boom and dipper lose radial authority and
  /// the IK flips the elbow across the singularity. Below ArmPlannerConfig::min_dipper_bend_rad
  /// so planned grasps stay strictly inside.
  double dipper_singularity_margin_rad = 0.05;
  /// Fraction of each cylinder's relief-pressure force the static load may reach.
  double force_limit_fraction = 0.95;
  /// Mass distribution of the arm for the quasi-static model (fractions of arm_mass_kg at
  /// the boom / dipper / telescope midpoints and the gripper; as the simulator's bodies).
  double boom_mass_fraction = 0.5;
  double dipper_mass_fraction = 0.25;     ///< see boom_mass_fraction
  double telescope_mass_fraction = 0.1;   ///< see boom_mass_fraction
  double gripper_mass_fraction = 0.15;    ///< see boom_mass_fraction
  double payload_kg = 0.0;            ///< load in the gripper (the paper lifts 400-2400 kg stones)
  double gripper_yaw_rate_max_radps = 0.5;  ///< rotator speed limit
  double regularization = 1e-6;       ///< damping of every level (keeps the QPs strictly convex)

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Reference of one cycle: gripper pose and velocity in `base`, plus the planned joints.
struct ArmIkReference {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< gripper position (m, base frame)
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  ///< gripper velocity (m/s, base frame), feed-forward
  double yaw_rad = 0.0;                                ///< gripper yaw relative to the base
  double yaw_rate_radps = 0.0;                         ///< gripper yaw rate, feed-forward
  bool has_joint_reference = false;                    ///< use the planned joints (level 5)
  Eigen::Matrix<double, 5, 1> joint_position = Eigen::Matrix<double, 5, 1>::Zero();  ///< as planning::ArmVector
  Eigen::Matrix<double, 5, 1> joint_velocity = Eigen::Matrix<double, 5, 1>::Zero();  ///< as planning::ArmVector, per second
};

/// Outcome of one IK cycle.
enum class ArmIkStatus : std::uint8_t {
  Ok = 0,            ///< the gripper task is met within the limits
  Limited = 1,       ///< a limit (levels 1-3) kept the end-effector task from being met exactly
  SolverFailed = 2,  ///< a QP failed: the command is zero (stop)
};
/// The status as a lower-case name ("ok", "limited", "solver_failed").
const char* armIkStatusName(ArmIkStatus status);

/// The joint rates of one IK cycle and the loads they imply.
struct ArmIkOutput {
  ArmIkStatus status = ArmIkStatus::SolverFailed;  ///< whether the command is usable
  ArmVelocity velocity = ArmVelocity::Zero();      ///< the command (zero when the solver failed)
  double task_residual = 0.0;                                ///< || A4 x - b4 || of level 4
  double flow_m3ps = 0.0;                                    ///< pump flow of the command
  Eigen::Vector3d cylinder_speed_mps = Eigen::Vector3d::Zero();  ///< rod speeds of the command
  Eigen::Vector3d cylinder_force_n = Eigen::Vector3d::Zero();    ///< quasi-static forces at q
};

/// Task-priority inverse kinematics of the arm (hierarchical QPs, ALGLIB). Immutable;
/// one instance may serve several controllers.
class ArmIk {
 public:
  /// IK of the arm `kinematics` describes; InvalidArgument for a bad config.
  explicit ArmIk(const machine::HeapKinematics& kinematics, const ArmIkConfig& config = ArmIkConfig{});
  /// The parameters.
  const ArmIkConfig& config() const { return config_; }
  /// The machine's kinematics.
  const machine::HeapKinematics& kinematics() const { return kin_; }

  /// One cycle of `dt_s` (s): joint velocities that track `ref` from the measured cabin yaw
  /// (rad) and arm joints `q`. Never throws.
  ArmIkOutput solve(double cabin_yaw_rad, const machine::ArmJoints& q, const ArmIkReference& ref,
                    double dt_s) const noexcept;
  /// Level 1: quasi-static cylinder forces [boom, dipper, telescope] (N, + pushes).
  Eigen::Vector3d staticCylinderForces(const machine::ArmJoints& q) const;
  /// d(gripper position in base)/dx (3 x 5; m per rad or m) at the cabin yaw (rad) and joints.
  Eigen::Matrix<double, 3, 5> positionJacobian(double cabin_yaw_rad, const machine::ArmJoints& q) const;

 private:
  machine::HeapKinematics kin_;  // a copy: small and immutable
  ArmIkConfig config_;
};

}  // namespace sylva::control
