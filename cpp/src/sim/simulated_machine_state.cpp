// The simulated machine's reported state: base pose, joints, IMU, faults, read from MuJoCo.
#include "simulated_machine_impl.hpp"

#include <algorithm>
#include <cmath>

namespace sylva::sim {

Pose3 SimulatedMachine::Impl::basePose() const {
  Pose3 p;
  p.translation = Eigen::Vector3d(d->xpos[3 * chassis_body], d->xpos[3 * chassis_body + 1], d->xpos[3 * chassis_body + 2]);
  const mjtNum* qq = d->xquat + 4 * chassis_body;
  p.rotation = Eigen::Quaterniond(qq[0], qq[1], qq[2], qq[3]).normalized();
  return p;
}

void SimulatedMachine::Impl::updateState() {
  const auto& k = kin.config();
  machine::MachineState s;
  s.time_s = d->time;
  s.base_pose = basePose();
  mjtNum vel[6];
  mj_objectVelocity(m, d, mjOBJ_BODY, chassis_body, vel, 1);  // [angular; linear] in the body frame
  s.forward_speed_mps = vel[3];
  const Eigen::Vector3d w_local(vel[0], vel[1], vel[2]);
  s.yaw_rate_radps = (s.base_pose.rotation * w_local).z();
  // Contact loads per wheel.
  std::array<double, kLegCount> load{};
  for (int c = 0; c < d->ncon; ++c) {
    const mjContact& con = d->contact[c];
    for (int i = 0; i < kLegCount; ++i) {
      const auto u = static_cast<std::size_t>(i);
      if (con.geom1 == wheel_geom[u] || con.geom2 == wheel_geom[u]) {
        mjtNum f[6];
        mj_contactForce(m, d, c, f);
        load[u] += std::abs(f[0]) * std::abs(con.frame[2]);  // normal force projected on world z
      }
    }
  }
  const double flex_area = 0.011;  // m^2: flexion cylinder piston (400 kN at 350 bar)
  for (int i = 0; i < kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    auto& leg = s.legs[u];
    leg.flexion_rad = d->qpos[flex[u].qpos];
    leg.abduction_rad = d->qpos[abd[u].qpos];
    leg.steering_rad = d->qpos[steer[u].qpos];
    leg.wheel_speed_radps = d->qvel[wheel[u].dof];
    leg.flexion_force_n = d->actuator_force[flex[u].act] / k.flexion_lever_m;
    leg.contact_force_n = load[u];
    const double p = leg.flexion_force_n / flex_area;
    leg.cylinder_pressure_pa = {std::max(0.0, p), std::max(0.0, -p)};
  }
  s.cabin_yaw_rad = wrapAngle(d->qpos[cabin.qpos]);
  s.cabin_yaw_rate_radps = d->qvel[cabin.dof];
  s.arm.boom_rad = d->qpos[boom.qpos];
  s.arm.dipper_rad = d->qpos[dipper.qpos];
  s.arm.telescope_m = d->qpos[tele.qpos];
  s.arm.gripper_yaw_rad = d->qpos[gyaw.qpos];
  s.arm.gripper_opening = gripper_opening;
  s.arm.gripper_holding = gripper_holding;
  s.arm.velocity = {d->qvel[boom.dof], d->qvel[dipper.dof], d->qvel[tele.dof]};
  const double rates[3] = {k.boom_cylinder.lengthRate(s.arm.boom_rad), k.dipper_cylinder.lengthRate(s.arm.dipper_rad), 1.0};
  const JointIds* arm[3] = {&boom, &dipper, &tele};
  for (int i = 0; i < 3; ++i) s.arm.cylinder_force_n[static_cast<std::size_t>(i)] = d->actuator_force[arm[i]->act] / rates[i];
  const Eigen::Vector3d rpy = s.base_pose.rpy();
  s.imu.roll_rad = rpy.x();
  s.imu.pitch_rad = rpy.y();
  s.imu.angular_velocity_radps = {d->sensordata[gyro_adr], d->sensordata[gyro_adr + 1], d->sensordata[gyro_adr + 2]};
  s.imu.linear_acceleration_mps2 = {d->sensordata[acc_adr], d->sensordata[acc_adr + 1], d->sensordata[acc_adr + 2]};
  s.mode = mode;
  s.faults = sticky_faults | cycle_faults;
  s.valid = true;
  const Pose3 true_pose = s.base_pose;
  // Injected localization faults change the reported pose only; the LiDARs see the truth.
  if (dropout_active) {
    s.base_pose = frozen_pose;
    s.faults |= machine::kFaultLocalizationLost;
  } else if (pose_jump.squaredNorm() > 0.0) {
    const Eigen::Vector3d true_rpy = true_pose.rpy();
    s.base_pose = Pose3::fromRpy(true_pose.translation + Eigen::Vector3d(pose_jump.x(), pose_jump.y(), 0.0),
                                 true_rpy.x(), true_rpy.y(), true_rpy.z() + pose_jump.z());
  }
  {
    std::lock_guard<std::mutex> lock(mutex);
    state = s;
  }
  history.push_back({s.time_s, true_pose, d->qpos[cabin.qpos]});
  while (!history.empty() && history.front().t < s.time_s - 1.0) history.pop_front();
}

}  // namespace sylva::sim
