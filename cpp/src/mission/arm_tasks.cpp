// Steps 4, 7 and 8 of the grab sequence: the arm's retract, the grab (planning::ArmPlanner
// tracked by control::ArmController through ArmMotion, which closes the jaws at the grasp
// pose; the grab judged from the jaw sensor) and the open-loop release.
#include "mission_task.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace sylva::mission {
namespace {

/// Arm motions: the grab planned by planning::ArmPlanner and tracked by
/// control::ArmController (through ArmMotion), the retract, and the open-loop release.
class ArmTask final : public MissionTask {
 public:
  enum class Kind { Retract, Grab, Release };
  ArmTask(HarvestMission::Impl& m, std::string type, Kind kind) : MissionTask(m, std::move(type)), kind_(kind) {}
  void onRequest(TickContext&) override {
    started_ = false;
    jaws_ = Jaws::Idle;
  }
  TaskState onPoll(TickContext& ctx) override {
    TreeOutcome* t = m_.tree();
    if (jaws_ != Jaws::Idle) return pollJaws();
    if (!started_) {
      started_ = true;
      std::string why;
      bool ok = true;
      if (kind_ == Kind::Retract) {
        planning::ArmPlanObstacles obstacles;
        obstacles.checker = m_.planning ? m_.planning->grabChecker().get() : nullptr;
        obstacles.base_in_map = m_.basePose();
        ok = m_.arm->startRetract(m_.state, why, obstacles, m_.config.swing_clearance_m);
      }
      if (kind_ == Kind::Release) {
        // Without a release the gripper stays closed (held) through the retract.
        m_.arm->startGripper(m_.state, machine::GripperCommand::Open,
                             m_.config.grab.release_after_grab ? m_.config.grab.gripper_open_s : 0.0);
      }
      if (kind_ == Kind::Grab) {
        if (t == nullptr) return failed("arm_failed", "no current tree");
        ++t->arm_attempts;
        // The grasp point on the trunk axis at the planner's grasp height above the ground
        // there, in the (possibly rolled / pitched) base frame; handed to the planner with the
        // stem's axis there and the point of that axis the grasp height below it, so the
        // gripper meets the detected axis exactly at that height, and where the planner
        // grasps higher (to keep the arm off the stem) it grasps on the same axis.
        const double h = m_.config.arm_planner.grasp_height_m;
        const Eigen::Vector3d grasp_map(m_.grasp_target.x(), m_.grasp_target.y(), m_.grasp_ground_z + h);
        const Eigen::Vector3d axis_in_base = m_.state.base_pose.rotation.inverse() * m_.grasp_axis;
        const Eigen::Vector3d trunk_base =
            m_.state.base_pose.inverse().transform(grasp_map) - (h / axis_in_base.z()) * axis_in_base;
        planning::ArmPlanObstacles obstacles;
        obstacles.checker = m_.planning->grabChecker().get();
        obstacles.base_in_map = m_.basePose();
        Stopwatch sw;
        // The target's trunk among the checker's map trunks is matched by the map's DBH (what
        // those trunks come from), not by a radius fitted on the machine's scan.
        ok = m_.arm->startGrab(m_.state, trunk_base, m_.trunk_radius_m, obstacles, why, m_.config.swing_clearance_m,
                               m_.treeDbhKnown() ? m_.treeDbhRadius() : std::numeric_limits<double>::quiet_NaN(),
                               m_.grasp_axis);
        values_["plan_s"] = sw.elapsedSeconds();
        if (ok) {
          const planning::ArmPlanResult& p = m_.arm->lastPlan();
          values_["trajectory_s"] = p.trajectory.duration();
          values_["grasp_height_m"] = p.grasp_height_m;
          values_["grasp_offset_m"] = p.grasp_offset_m;
          values_["reach_m"] = (trunk_base + (h / axis_in_base.z()) * axis_in_base).head<2>().norm();
          values_["stem_clearance_m"] = p.stem_clearance_m;
          values_["cabin_turn_rad"] = p.cabin_turn_rad;  // the plan's turn: the long way round when the short is blocked
          plan_rotation_ = m_.state.base_pose.rotation;
          const Eigen::Vector3d g = p.grasp_pose.translation;
          towards_stem_ = Eigen::Vector3d(g.x(), g.y(), 0.0).normalized();
        }
      }
      if (!ok) {
        m_.pending = holdCommand();
        if (kind_ == Kind::Grab && m_.arm->lastPlan().status == planning::ArmPlanStatus::Collision) {
          // Refused for what stands at this stand, with the stand (as scan_blocked's).
          const Pose2 base = m_.basePose();
          values_["base_x_m"] = base.x;
          values_["base_y_m"] = base.y;
          values_["base_yaw_rad"] = base.yaw_rad;
          return failed(kArmBlocked, why);
        }
        return failed("arm_failed", why);
      }
    }
    machine::MachineCommand cmd = holdCommand();
    std::string why;
    const ArmMotion::Progress p = m_.arm->step(m_.state, cmd, m_.machine.controlPeriodS(), why);
    m_.pending = cmd;
    const control::ArmControlStep& st = m_.arm->lastStep();
    values_["max_tracking_error_m"] = std::max(values_["max_tracking_error_m"], st.position_error_m);
    if (p == ArmMotion::Progress::Failed) {
      m_.pending = holdCommand();
      return failed("arm_failed", why);
    }
    if (p == ArmMotion::Progress::Done) {
      m_.pending = holdCommand();
      if (kind_ == Kind::Grab) {
        // The gripper stays closed: the hold command does not move it.
        m_.pending.gripper = machine::GripperCommand::Close;
        if (t != nullptr) {
          const Pose3 gripper_map = m_.state.base_pose * m_.arm->gripperInBase(m_.state);
          t->gripper_at_grasp = gripper_map.toPose2();
          t->gripper_at_grasp_m = gripper_map.translation;
          t->grasp_error_m = (gripper_map.translation.head<2>() - m_.grasp_target).norm();
          values_["grasp_error_m"] = t->grasp_error_m;
          values_["goal_error_m"] = st.goal_position_error_m;
          values_["gripper_x_m"] = gripper_map.translation.x();
          values_["gripper_y_m"] = gripper_map.translation.y();
          values_["gripper_z_m"] = gripper_map.translation.z();
          // How far the stem, held by the gripper, has come to lean towards the machine in the
          // base frame since the plan (the chassis tipping under the arm; the planner keeps the
          // arm clear of the stem tipped by ArmPlannerConfig::tipping_margin_rad).
          const Eigen::Vector3d planned = plan_rotation_.inverse() * m_.grasp_axis;
          const Eigen::Vector3d now = m_.state.base_pose.rotation.inverse() * m_.grasp_axis;
          values_["tipped_towards_stem_rad"] = std::asin(std::clamp((planned - now).dot(towards_stem_), -1.0, 1.0));
        }
        return judgeJaws();
      }
      return TaskState::Succeeded;
    }
    (void)ctx;
    return TaskState::Acknowledged;
  }
  void onCancel(TickContext&) override {
    m_.arm->cancel();
    m_.pending = holdCommand();
    jaws_ = Jaws::Idle;
  }

 private:
  // At the grasp pose the controller has closed the jaws until they stopped (or closed
  // fully); the opening tells what they hold. A grab that holds nothing or something else
  // opens the jaws again and fails (the behavior tree retracts and retries, then skips the
  // tree with this reason).
  enum class Jaws { Idle, Opening };
  TaskState judgeJaws() {
    const GrabConfig& g = m_.config.grab;
    const double width = m_.state.arm.gripper_opening * m_.kin.config().gripper_jaw_span_m;
    values_["jaw_width_m"] = width;
    if (m_.state.arm.gripper_opening <= m_.config.arm_controller.gripper_closed_opening)
      return openAndFail("nothing between the jaws: they closed fully");
    if (m_.trunk_radius_known) {
      const double expected = 2.0 * m_.trunk_radius_m;
      values_["expected_diameter_m"] = expected;
      const double tol = std::max(g.diameter_tolerance_m, g.diameter_tolerance_fraction * expected);
      if (std::abs(width - expected) > tol) {
        std::ostringstream os;
        os.precision(3);
        os << "the jaws hold something of " << width << " m, expected " << expected << " m (+- " << tol << " m)";
        return openAndFail(os.str());
      }
    }
    return TaskState::Succeeded;  // the jaws stay closed on the stem (m_.pending closes them)
  }
  TaskState openAndFail(const std::string& why) {
    jaw_failure_ = why;
    jaws_ = Jaws::Opening;
    jaws_start_s_ = m_.state.time_s;
    m_.pending = holdCommand();
    m_.pending.gripper = machine::GripperCommand::Open;
    return TaskState::Acknowledged;
  }
  TaskState pollJaws() {
    m_.pending = holdCommand();
    m_.pending.gripper = machine::GripperCommand::Open;
    if (m_.state.time_s - jaws_start_s_ < m_.config.grab.gripper_open_s) return TaskState::Acknowledged;
    m_.pending = holdCommand();
    jaws_ = Jaws::Idle;
    return failed("grab_failed", jaw_failure_);
  }

  Kind kind_;
  bool started_ = false;
  Eigen::Quaterniond plan_rotation_ = Eigen::Quaterniond::Identity();  // the base's orientation the grab was planned in
  Eigen::Vector3d towards_stem_ = Eigen::Vector3d::UnitX();            // from the slewing axis to the grasp, base frame
  Jaws jaws_ = Jaws::Idle;
  double jaws_start_s_ = 0.0;
  std::string jaw_failure_;
};

}  // namespace

std::shared_ptr<MissionTask> makeArmTask(HarvestMission::Impl& m, const std::string& type) {
  if (type == "retract_arm") return std::make_shared<ArmTask>(m, type, ArmTask::Kind::Retract);
  if (type == "grab_tree") return std::make_shared<ArmTask>(m, type, ArmTask::Kind::Grab);
  if (type == "release_tree") return std::make_shared<ArmTask>(m, type, ArmTask::Kind::Release);
  return nullptr;
}

}  // namespace sylva::mission
