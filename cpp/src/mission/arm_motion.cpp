#include "arm_motion.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"

namespace sylva::mission {

using planning::ArmVector;

namespace {

void zeroArm(machine::MachineCommand& cmd) {
  cmd.cabin_yaw_rate_radps = 0.0;
  cmd.arm_velocity = {0.0, 0.0, 0.0};
  cmd.gripper_rate_radps = {0.0, 0.0, 0.0};
}

/// The planner's retract pose: the arm during every swing and drive.
machine::ArmJoints retractPose(const planning::ArmPlannerConfig& c) {
  machine::ArmJoints q;
  q.boom_rad = c.retract_boom_rad;
  q.dipper_rad = c.retract_dipper_rad;
  q.telescope_m = c.retract_telescope_m;
  return q;
}

}  // namespace

planning::ArmTrajectory retractTrajectory(const machine::HeapKinematics& kin, const planning::ArmPlannerConfig& c,
                                          const machine::MachineState& state, double forward_cabin_rad) {
  const ArmVector q0 = planning::armVector(state.cabin_yaw_rad, machine::armJoints(state));
  // Stage 1: the arm to the planner's retract pose, cabin held.
  ArmVector q1 = q0;
  q1[planning::kArmBoom] = c.retract_boom_rad;
  q1[planning::kArmDipper] = c.retract_dipper_rad;
  q1[planning::kArmTelescope] = c.retract_telescope_m;
  q1[planning::kArmGripperYaw] = 0.0;  // as the planner's retract stage: the gripper faces along the cabin
  // Stage 2: the cabin back to face forward (the driving position): the path-planning
  // footprint holds the retracted arm only ahead of the slewing axis; a cabin left turned
  // towards the last tree swings the retracted arm 2.45 m out to the side, where it caught
  // the next trunk at the alley edge (measured: the machine was pushed 1 m off its path).
  ArmVector q2 = q1;
  q2[planning::kArmCabin] = std::isfinite(forward_cabin_rad) ? forward_cabin_rad
                                                             : q0[planning::kArmCabin] - wrapAngle(q0[planning::kArmCabin]);
  std::vector<double> times = {0.0};
  std::vector<ArmVector> knots = {q0};
  std::vector<planning::ArmStage> stages;
  const ArmVector d1 = q1 - q0;
  if (d1.cwiseAbs().maxCoeff() > c.retract_tolerance) {
    // Initial duration from the planner's average speeds, and from the acceleration limit
    // of a rest-to-rest cubic (peak |q''| = 6 |dq| / h^2).
    const double lin = (kin.gripperInCabin(planning::armJointsOf(q1)) - kin.gripperInCabin(planning::armJointsOf(q0))).norm() /
                       c.linear_speed_mps;
    const double ang = std::abs(d1[planning::kArmGripperYaw]) / c.angular_speed_radps;
    const double acc = std::sqrt(6.0 * d1.segment<3>(planning::kArmBoom).cwiseAbs().maxCoeff() / c.arm_accel_max);
    times.push_back(std::max({lin, ang, acc, 0.5}));
    knots.push_back(q1);
    stages.push_back(planning::ArmStage::Retract);
  }
  const double turn = std::abs(q2[planning::kArmCabin] - q1[planning::kArmCabin]);
  if (turn > c.retract_tolerance) {
    const double h = std::max({turn / c.angular_speed_radps, std::sqrt(6.0 * turn / c.cabin_accel_max_radps2), 0.5});
    times.push_back(times.back() + h);
    knots.push_back(q2);
    stages.push_back(planning::ArmStage::Turn);
  }
  if (knots.size() < 2) return {};
  const planning::ArmPlanner limits(kin, c);
  const std::vector<ArmVector> rest(knots.size(), ArmVector::Zero());
  planning::ArmTrajectory traj;
  for (int iter = 0; iter < 40; ++iter) {
    traj = planning::ArmTrajectory(times, knots, rest, stages);
    const double ratio = limits.limitRatio(traj, 0.02);
    if (ratio <= 1.0) break;
    // Stretch every segment (rest-to-rest cubics: the ratio scales with 1/h).
    const double f = std::min(ratio, 4.0) * 1.01;
    for (double& t : times) t *= f;
  }
  return traj;
}

ArmMotion::ArmMotion(const machine::HeapKinematics& kinematics, const planning::ArmPlannerConfig& planner,
                     const control::ArmControllerConfig& controller)
    : kin_(kinematics), planner_(kinematics, planner), controller_(kinematics, controller) {
  // A retract leaves the arm where it is when every joint is within retract_tolerance of the
  // retract pose (retractTrajectory), and follow_path drives only with the gripper within
  // twice the controller's position tolerance of it (inDrivingPosition). Were the first box
  // wider than the second, an arm left inside it but outside the drive's allowance (a real
  // machine's cylinders creep; an operator parks the arm near the pose) would stay there
  // through every retract, and every drive would be refused arm_not_stowed. The gripper's
  // offset is checked at the corners, edge and face centres of the box (the offset is
  // nearly linear in joint offsets this small; the box is clipped to the joint ranges).
  const double t = planner.retract_tolerance;
  const auto& k = kinematics.config();
  const machine::ArmJoints retracted = retractPose(planner);
  const Eigen::Vector3d home = kinematics.gripperInCabin(retracted);
  double worst = 0.0;
  for (int i = -1; i <= 1; ++i)
    for (int j = -1; j <= 1; ++j)
      for (int l = -1; l <= 1; ++l) {
        machine::ArmJoints q = retracted;
        q.boom_rad = std::clamp(retracted.boom_rad + i * t, k.boom_min_rad, k.boom_max_rad);
        q.dipper_rad = std::clamp(retracted.dipper_rad + j * t, k.dipper_min_rad, k.dipper_max_rad);
        q.telescope_m = std::clamp(retracted.telescope_m + l * t, 0.0, k.telescope_max_m);
        worst = std::max(worst, (kinematics.gripperInCabin(q) - home).norm());
      }
  if (worst > 2.0 * controller.position_tolerance_m) {
    std::ostringstream os;
    os.precision(3);
    os << "HarvestMission (its config checked against the arm's kinematics): arm_planner.retract_tolerance (" << t << ") lets a retract leave the gripper up to "
       << worst << " m from the retract pose, more than twice arm_controller.position_tolerance_m ("
       << 2.0 * controller.position_tolerance_m
       << " m) that follow_path accepts as stowed: an arm left there would have every drive refused";
    throw InvalidArgument(os.str());
  }
}

Pose3 ArmMotion::gripperInBase(const machine::MachineState& s) const {
  return kin_.gripperInBase(s.cabin_yaw_rad, machine::armJoints(s));
}

bool ArmMotion::startRetract(const machine::MachineState& state, std::string& why,
                             const planning::ArmPlanObstacles& obstacles, double clearance_m) {
  const double yaw = state.cabin_yaw_rad;
  double forward = yaw - wrapAngle(yaw);
  // A turn within retract_tolerance is not made (retractTrajectory skips it): nothing to check.
  if (obstacles.checker != nullptr && std::abs(wrapAngle(yaw)) > planner_.config().retract_tolerance) {
    // No tree is left out: the arm is retracted before the cabin turns.
    const planning::TargetStem none;
    const machine::ArmJoints retracted = retractPose(planner_.config());
    planning::SwingCheck blocked;
    const double turn = obstacles.checker->freeSwing(kin_, state.base_pose, retracted, yaw, 0.0, none, clearance_m, &blocked);
    if (!std::isfinite(turn)) {
      why = "the cabin's swing back to the driving direction with the arm retracted is blocked both ways: " +
            blocked.describe();
      return false;
    }
    forward = yaw + turn;
  }
  const planning::ArmTrajectory traj = retractTrajectory(kin_, planner_.config(), state, forward);
  step_ = control::ArmControlStep{};
  if (traj.empty()) {  // already retracted: nothing to track
    kind_ = Kind::Gripper;
    gripper_ = machine::GripperCommand::Hold;
    gripper_duration_s_ = 0.0;
    gripper_start_s_ = -1.0;
    return true;
  }
  try {
    controller_.start(traj, false);
  } catch (const std::exception& e) {
    why = e.what();
    return false;
  }
  kind_ = Kind::Trajectory;
  return true;
}

bool ArmMotion::inDrivingPosition(const machine::MachineState& state, std::string& why) const {
  const control::ArmControllerConfig& t = controller_.config();
  const machine::ArmJoints retracted = retractPose(planner_.config());
  const double cabin = wrapAngle(state.cabin_yaw_rad);
  const double off = (kin_.gripperInCabin(machine::armJoints(state)) - kin_.gripperInCabin(retracted)).norm();
  if (std::abs(cabin) <= 2.0 * t.yaw_tolerance_rad && off <= 2.0 * t.position_tolerance_m) return true;
  std::ostringstream os;
  os.precision(3);
  os << "the arm is not in its driving position (cabin " << cabin << " rad from forward, gripper " << off
     << " m from the retract pose; allowed " << 2.0 * t.yaw_tolerance_rad << " rad and " << 2.0 * t.position_tolerance_m
     << " m): retract the arm before driving";
  why = os.str();
  return false;
}

void ArmMotion::startGripper(const machine::MachineState&, machine::GripperCommand command, double duration_s) {
  kind_ = Kind::Gripper;
  gripper_ = command;
  gripper_duration_s_ = duration_s;
  gripper_start_s_ = -1.0;
  step_ = control::ArmControlStep{};
}

bool ArmMotion::startGrab(const machine::MachineState& state, const Eigen::Vector3d& trunk_base_in_base,
                          double trunk_radius_m, const planning::ArmPlanObstacles& obstacles, std::string& why,
                          double clearance_m, double target_radius_m, const Eigen::Vector3d& stem_axis_in_map) {
  kind_ = Kind::None;
  plan_ = planning::ArmPlanResult{};  // lastPlan() is this attempt's, also when the planner throws
  // The plan's cabin turn is checked by the planner on the arm's links at the base's 3-D
  // pose, with the swing clearance and the target left out by the map's radius, and taken
  // the way round that is free: the trajectory the controller tracks turns that way.
  planning::ArmPlanObstacles checked = obstacles;
  checked.base_pose_in_map = state.base_pose;
  checked.clearance_m = clearance_m;
  checked.target_radius_m = target_radius_m;
  try {
    plan_ = planner_.plan(state.cabin_yaw_rad, machine::armJoints(state), trunk_base_in_base, trunk_radius_m, checked,
                          state.base_pose.rotation.inverse() * stem_axis_in_map);
  } catch (const std::exception& e) {
    why = e.what();
    return false;
  }
  if (!plan_.ok()) {
    why = std::string("arm plan ") + planning::armPlanStatusName(plan_.status) + ": " + plan_.reason;
    return false;
  }
  try {
    controller_.start(plan_.trajectory, true, state.base_pose, stem_axis_in_map);  // the grasp held on the stem's axis
  } catch (const std::exception& e) {
    why = e.what();
    return false;
  }
  kind_ = Kind::Trajectory;
  step_ = control::ArmControlStep{};
  return true;
}

void ArmMotion::cancel() { kind_ = Kind::None; }

ArmMotion::Progress ArmMotion::step(const machine::MachineState& state, machine::MachineCommand& cmd, double dt_s,
                                    std::string& why) {
  zeroArm(cmd);
  cmd.gripper = machine::GripperCommand::Hold;
  if (kind_ == Kind::None) {
    why = "no arm motion started";
    return Progress::Failed;
  }
  if (kind_ == Kind::Gripper) {
    if (gripper_start_s_ < 0.0) gripper_start_s_ = state.time_s;
    if (state.time_s - gripper_start_s_ >= gripper_duration_s_) {
      kind_ = Kind::None;
      return Progress::Done;
    }
    cmd.gripper = gripper_;
    return Progress::Running;
  }
  step_ = controller_.update(state, cmd, dt_s);
  if (step_.status == control::ArmTrackingStatus::Running) return Progress::Running;
  kind_ = Kind::None;
  if (step_.status == control::ArmTrackingStatus::Reached) return Progress::Done;
  std::ostringstream os;
  os << "arm " << control::armTrackingStatusName(step_.status) << " in the " << planning::armStageName(step_.stage)
     << " stage at " << static_cast<int>(std::lround(100.0 * step_.progress)) << "% of the trajectory (tracking error "
     << step_.position_error_m << " m, " << step_.goal_position_error_m << " m from the goal)";
  why = os.str();
  return Progress::Failed;
}

}  // namespace sylva::mission
