#include "harvest_arm.hpp"

#include <algorithm>
#include <cmath>

#include "sylva/core/pose.hpp"

namespace sylva::mission {

namespace {
constexpr int kCabin = 0, kBoom = 1, kDipper = 2, kTele = 3, kGyaw = 4;
}

HarvestArm::HarvestArm(const machine::HeapKinematics& kinematics, const GrabConfig& config)
    : kin_(kinematics), config_(config) {
  config_.validate();
}

HarvestArm::Joints HarvestArm::jointsOf(const machine::MachineState& s) {
  Joints q;
  q << s.cabin_yaw_rad, s.arm.boom_rad, s.arm.dipper_rad, s.arm.telescope_m, s.arm.gripper_yaw_rad;
  return q;
}

Pose3 HarvestArm::gripperInBase(const machine::MachineState& s) const {
  machine::ArmJoints q;
  q.boom_rad = s.arm.boom_rad;
  q.dipper_rad = s.arm.dipper_rad;
  q.telescope_m = s.arm.telescope_m;
  q.gripper_yaw_rad = s.arm.gripper_yaw_rad;
  return kin_.gripperInBase(s.cabin_yaw_rad, q);
}

bool HarvestArm::startRetract(const machine::MachineState& state, std::string& /*why*/) {
  waypoints_.clear();
  Waypoint w;
  w.q = jointsOf(state);
  w.q[kBoom] = config_.retract_boom_rad;
  w.q[kDipper] = config_.retract_dipper_rad;
  w.q[kTele] = config_.retract_telescope_m;
  w.active << false, true, true, true, false;
  waypoints_.push_back(w);
  next_ = 0;
  gripper_ = machine::GripperCommand::Hold;
  gripper_time_s_ = 0.0;
  gripper_start_s_ = -1.0;
  best_error_ = 1e9;
  best_time_s_ = state.time_s;
  active_ = true;
  return true;
}

bool HarvestArm::startGripper(const machine::MachineState& state, machine::GripperCommand command, std::string&) {
  waypoints_.clear();
  next_ = 0;
  gripper_ = command;
  gripper_time_s_ = command == machine::GripperCommand::Close ? config_.gripper_close_s : config_.gripper_open_s;
  gripper_start_s_ = -1.0;
  best_error_ = 1e9;
  best_time_s_ = state.time_s;
  active_ = true;
  return true;
}

bool HarvestArm::startGrab(const machine::MachineState& state, const Eigen::Vector3d& trunk_base_map,
                           double trunk_radius_m, std::string& why) {
  const Eigen::Vector3d grasp_map = trunk_base_map + Eigen::Vector3d(0.0, 0.0, config_.grasp_height_m);
  const Eigen::Vector3d target = state.base_pose.inverse().transform(grasp_map);
  const double dist = std::hypot(target.x(), target.y());
  const double bearing = std::atan2(target.y(), target.x());
  // The gripper faces the tree with the cabin (paper Sec. 8.3: yaw such that the cabin faces the tree).
  const machine::ArmIkSolution ik = kin_.armIk(target, bearing, config_.preferred_telescope_m);
  if (ik.status != machine::IkStatus::Ok) {
    why = std::string(ik.status == machine::IkStatus::OutOfReach ? "grasp point out of reach" : "grasp needs a joint beyond its limit") +
          " (" + std::to_string(dist) + " m from the slewing axis)";
    return false;
  }
  // Pre-grasp: stop short of the trunk surface, then the slow last part into the trunk.
  const double pre_dist = std::max(0.5, dist - trunk_radius_m - 0.5);
  const Eigen::Vector3d pre_target(pre_dist * std::cos(bearing), pre_dist * std::sin(bearing), target.z());
  const machine::ArmIkSolution pre = kin_.armIk(pre_target, bearing, config_.preferred_telescope_m);

  waypoints_.clear();
  const Joints now = jointsOf(state);
  Waypoint retract;
  retract.q = now;
  retract.q[kBoom] = config_.retract_boom_rad;
  retract.q[kDipper] = config_.retract_dipper_rad;
  retract.q[kTele] = config_.retract_telescope_m;
  retract.active << false, true, true, true, false;
  Waypoint turn = retract;
  turn.q[kCabin] = now[kCabin] + wrapAngle(ik.cabin_yaw_rad - now[kCabin]);
  turn.q[kGyaw] = ik.joints.gripper_yaw_rad;
  turn.active << true, true, true, true, true;
  waypoints_ = {retract, turn};
  auto extend = [&](const machine::ArmJoints& j) {
    Waypoint w = turn;
    w.q[kBoom] = j.boom_rad;
    w.q[kDipper] = j.dipper_rad;
    w.q[kTele] = j.telescope_m;
    w.q[kGyaw] = j.gripper_yaw_rad;
    return w;
  };
  if (pre.status == machine::IkStatus::Ok) waypoints_.push_back(extend(pre.joints));
  waypoints_.push_back(extend(ik.joints));
  next_ = 0;
  gripper_ = machine::GripperCommand::Close;
  gripper_time_s_ = config_.gripper_close_s;
  gripper_start_s_ = -1.0;
  best_error_ = 1e9;
  best_time_s_ = state.time_s;
  active_ = true;
  return true;
}

void HarvestArm::cancel() {
  active_ = false;
  waypoints_.clear();
}

HarvestArm::Progress HarvestArm::step(const machine::MachineState& state, machine::MachineCommand& cmd,
                                      std::string& why) {
  cmd.arm_velocity = {0.0, 0.0, 0.0};
  cmd.cabin_yaw_rate_radps = 0.0;
  cmd.gripper_rate_radps = {0.0, 0.0, 0.0};
  cmd.gripper = machine::GripperCommand::Hold;
  if (!active_) {
    why = "no arm motion started";
    return Progress::Failed;
  }
  if (next_ < waypoints_.size()) {
    const Waypoint& w = waypoints_[next_];
    Joints err = w.q - jointsOf(state);
    err[kCabin] = wrapAngle(err[kCabin]);
    err[kGyaw] = wrapAngle(err[kGyaw]);
    double worst = 0.0;
    for (int i = 0; i < 5; ++i)
      if (w.active[i]) worst = std::max(worst, std::abs(err[i]));
    if (worst < config_.joint_tolerance) {
      ++next_;
      best_error_ = 1e9;
      best_time_s_ = state.time_s;
      if (next_ < waypoints_.size()) return Progress::Running;
    } else {
      if (worst < best_error_ - 1e-3) {
        best_error_ = worst;
        best_time_s_ = state.time_s;
      } else if (state.time_s - best_time_s_ > config_.stall_timeout_s) {
        why = "arm does not follow: waypoint " + std::to_string(next_ + 1) + " of " + std::to_string(waypoints_.size()) +
              " still " + std::to_string(worst) + " away after " + std::to_string(config_.stall_timeout_s) +
              " s without progress";
        active_ = false;
        return Progress::Failed;
      }
      auto rate = [&](int i, double limit) { return w.active[i] ? std::clamp(config_.joint_gain_per_s * err[i], -limit, limit) : 0.0; };
      cmd.cabin_yaw_rate_radps = rate(kCabin, config_.max_cabin_rate_radps);
      cmd.arm_velocity = {rate(kBoom, config_.max_arm_rate), rate(kDipper, config_.max_arm_rate),
                          rate(kTele, config_.max_arm_rate)};
      cmd.gripper_rate_radps[2] = rate(kGyaw, config_.max_gripper_yaw_rate_radps);
      // Keep the gripper open on the way to a grab.
      if (gripper_ == machine::GripperCommand::Close) cmd.gripper = machine::GripperCommand::Open;
      return Progress::Running;
    }
  }
  if (gripper_ == machine::GripperCommand::Hold) {
    active_ = false;
    return Progress::Done;
  }
  if (gripper_start_s_ < 0.0) gripper_start_s_ = state.time_s;
  cmd.gripper = gripper_;
  if (state.time_s - gripper_start_s_ >= gripper_time_s_) {
    active_ = false;
    return Progress::Done;
  }
  return Progress::Running;
}

}  // namespace sylva::mission
