#pragma once
// The arm side of the grab sequence on the Machine interface (private to the mission):
// retract, the paper's three-stage grab (Sec. 8.3: retract, turn the cabin to face the
// tree, extend to the grasp pose) and the open-loop gripper (Sec. 7.2). Each motion is a
// list of joint-space waypoints tracked one control cycle at a time with a rate-limited
// proportional joint controller; an arm that stops following its command (stall, limit)
// fails the motion so the behavior tree can retract and retry.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/machine/machine.hpp"
#include "sylva/mission/harvest_mission.hpp"

namespace sylva::mission {

class HarvestArm {
 public:
  enum class Progress { Running, Done, Failed };

  HarvestArm(const machine::HeapKinematics& kinematics, const GrabConfig& config);

  /// Starts a motion; false with `why` when it cannot be planned.
  bool startRetract(const machine::MachineState& state, std::string& why);
  bool startGripper(const machine::MachineState& state, machine::GripperCommand command, std::string& why);
  /// Grab of the trunk whose axis meets the ground at `trunk_base_map` (map frame).
  bool startGrab(const machine::MachineState& state, const Eigen::Vector3d& trunk_base_map, double trunk_radius_m,
                 std::string& why);
  /// One control cycle: fills the arm part of `cmd`.
  Progress step(const machine::MachineState& state, machine::MachineCommand& cmd, std::string& why);
  void cancel();
  /// Gripper pose in the base frame for a state.
  Pose3 gripperInBase(const machine::MachineState& state) const;

 private:
  /// Joint target: cabin yaw (rad), boom, dipper (rad), telescope (m), gripper yaw (rad).
  using Joints = Eigen::Matrix<double, 5, 1>;
  struct Waypoint {
    Joints q;
    Eigen::Matrix<bool, 5, 1> active;  ///< joints this waypoint moves (the others hold)
  };
  static Joints jointsOf(const machine::MachineState& state);

  machine::HeapKinematics kin_;
  GrabConfig config_;
  std::vector<Waypoint> waypoints_;
  std::size_t next_ = 0;
  machine::GripperCommand gripper_ = machine::GripperCommand::Hold;
  double gripper_time_s_ = 0.0;
  double gripper_start_s_ = -1.0;
  double best_error_ = 0.0;
  double best_time_s_ = 0.0;
  bool active_ = false;
};

}  // namespace sylva::mission
