#pragma once
// The arm side of the grab sequence (private to the mission): retract, the paper's
// three-stage grab (Sec. 8.3: retract, turn the cabin to face the tree, extend) and the
// open-loop gripper (Sec. 7.2). Trajectories come from planning::ArmPlanner (the grab:
// Hermite splines within the cylinder, flow and acceleration limits, FCL check of the
// manoeuvre) or from retractTrajectory() below (the same limits, one segment); they are
// tracked by control::ArmController, which reports Stalled / TrackingFailure / Timeout so
// the behavior tree can retract and retry.
#include <Eigen/Core>
#include <limits>
#include <string>

#include "sylva/control/arm_controller.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/machine/machine.hpp"
#include "sylva/planning/arm_planner.hpp"

namespace sylva::mission {

/// grab_tree's failure code when the arm plan is refused for a collision at the stand (the
/// cabin's turn blocked both ways round, a trunk in the extension's slab, or the arm's links
/// into the target's stem: planning::ArmPlanStatus::Collision): another stand may be free,
/// unlike for the arm's other failures ("arm_failed"); the log and the eval count it apart.
constexpr const char* kArmBlocked = "arm_blocked";

/// Rest-to-rest cubic segments from the current joints to the planner's retract pose
/// (cabin held, gripper yaw to 0 as the planner's retract stage does), then the cabin back
/// to face forward (the driving position), their durations stretched until the planner's
/// cylinder, flow, rate and acceleration limits hold. Empty when the arm is already
/// retracted and the cabin faces forward (within `retract_tolerance`). The cabin turns to
/// `forward_cabin_rad` (a multiple of 2 pi: which way round it swings); NaN: the nearest.
planning::ArmTrajectory retractTrajectory(const machine::HeapKinematics& kinematics,
                                          const planning::ArmPlannerConfig& config, const machine::MachineState& state,
                                          double forward_cabin_rad = std::numeric_limits<double>::quiet_NaN());

class ArmMotion {
 public:
  enum class Progress { Running, Done, Failed };

  /// InvalidArgument naming both fields when the planner's retract_tolerance lets a retract
  /// leave the gripper further from the retract pose than inDrivingPosition() accepts.
  ArmMotion(const machine::HeapKinematics& kinematics, const planning::ArmPlannerConfig& planner,
            const control::ArmControllerConfig& controller);

  /// Retract (an arm already retracted is Done at once). With `obstacles.checker` the cabin
  /// swings back with the arm in the retract pose the short way when that is free of its
  /// trunks by `clearance_m` (GrabManoeuvreChecker::freeSwing at the base's 3-D pose in
  /// `state`), else the long way round when that is; blocked both ways, false and why (the
  /// cabin never swings into a trunk). False and why also on an internal error.
  bool startRetract(const machine::MachineState& state, std::string& why,
                    const planning::ArmPlanObstacles& obstacles = {}, double clearance_m = 0.0);
  /// True when the machine may drive: the cabin faces forward (mod 2 pi) and the gripper is at
  /// the retract pose, each within twice the controller's reach tolerances (0.1 m, 6 deg:
  /// the retracted arm and the cabin's tail then stay inside the path footprint, which is
  /// all the drive's check holds). Else false and why (where the cabin and the gripper are).
  bool inDrivingPosition(const machine::MachineState& state, std::string& why) const;
  /// Open-loop gripper command for `duration_s` (paper Sec. 7.2: the gripper is open loop).
  void startGripper(const machine::MachineState& state, machine::GripperCommand command, double duration_s);
  /// Plans the grab of the trunk whose axis meets the ground at `trunk_base_in_base` and
  /// rises along `stem_axis_in_map` (the planner grasps on that axis and keeps the arm behind
  /// the gripper off the stem); false with the planner's status and reason when it cannot be planned. With
  /// `obstacles.checker`, the planner checks the plan's cabin turn (the arm in its pose at the turn's
  /// start) as the retract's swing is, at the base's 3-D pose in `state`, with `clearance_m`, the
  /// target's trunk left out (the map trunk at the grasp point, matched with `target_radius_m`, the
  /// map's radius of the tree; NaN: unknown, matched by position; planning::TargetStem), and turns
  /// the way round that is free; blocked both ways, false and where (ArmPlanObstacles).
  /// The grasp is tracked on the stem's axis along `stem_axis_in_map` (ArmController::start).
  bool startGrab(const machine::MachineState& state, const Eigen::Vector3d& trunk_base_in_base, double trunk_radius_m,
                 const planning::ArmPlanObstacles& obstacles, std::string& why, double clearance_m = 0.0,
                 double target_radius_m = std::numeric_limits<double>::quiet_NaN(),
                 const Eigen::Vector3d& stem_axis_in_map = Eigen::Vector3d::UnitZ());
  /// One control cycle: fills the arm part of `cmd`. Never throws.
  Progress step(const machine::MachineState& state, machine::MachineCommand& cmd, double dt_s, std::string& why);
  void cancel();

  /// The last grab plan (valid after a successful startGrab).
  const planning::ArmPlanResult& lastPlan() const { return plan_; }
  /// The last controller cycle (errors, stage, progress).
  const control::ArmControlStep& lastStep() const { return step_; }
  Pose3 gripperInBase(const machine::MachineState& state) const;

 private:
  enum class Kind { None, Trajectory, Gripper };
  machine::HeapKinematics kin_;
  planning::ArmPlanner planner_;
  control::ArmController controller_;
  planning::ArmPlanResult plan_;
  control::ArmControlStep step_;
  Kind kind_ = Kind::None;
  machine::GripperCommand gripper_ = machine::GripperCommand::Hold;
  double gripper_duration_s_ = 0.0;
  double gripper_start_s_ = -1.0;
};

}  // namespace sylva::mission
