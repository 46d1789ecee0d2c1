// The simulated machine's low-level control: settling on its wheels, and per physics substep
// the joint controllers (steering, driving, leg flex, cabin, arm, gripper) through the
// hydraulic actuator models.
#include "simulated_machine_impl.hpp"

#include <algorithm>
#include <cmath>

namespace sylva::sim {

void SimulatedMachine::Impl::settle() {
  // Let the machine come to rest on its wheels (1 s) before the first state.
  const machine::MachineCommand saved = cmd;
  cmd = machine::MachineCommand{};
  for (int c = 0; c < 100; ++c) {
    for (int s = 0; s < substeps; ++s) {
      controlSubstep();
      mj_step(m, d);
    }
  }
  d->time = 0.0;
  cmd = saved;
  history.clear();
  updateState();
}

void SimulatedMachine::Impl::controlSubstep() {
  const auto& k = kin.config();
  const double dt = config.timestep_s;
  auto q = [&](const JointIds& j) { return d->qpos[j.qpos]; };
  auto qd = [&](const JointIds& j) { return d->qvel[j.dof]; };
  auto setTorque = [&](const JointIds& j, double tau) {
    const double lo = m->actuator_ctrlrange[2 * j.act];
    const double hi = m->actuator_ctrlrange[2 * j.act + 1];
    d->ctrl[j.act] = std::isfinite(tau) ? std::clamp(tau, lo, hi) : 0.0;
  };
  const bool stopped = mode != machine::MachineMode::Autonomous;

  // ---- legs ----
  // Ground speed reference with the acceleration limit of the drive.
  const double v_target = stopped ? 0.0 : std::clamp(cmd.wheel_speed_mps, -k.max_speed_mps, k.max_speed_mps);
  const double dv = k.max_accel_mps2 * dt;
  speed_ref += std::clamp(v_target - speed_ref, -dv, dv);
  // The steering angles the actuators have reached define the instantaneous centre of
  // rotation (least squares over the wheels: tan d_i = kappa (x_i + tan d_i y_i) - m).
  const auto contacts = kin.neutralContactsXy();
  Eigen::Matrix<double, kLegCount, 2> A;
  Eigen::Matrix<double, kLegCount, 1> b;
  for (int i = 0; i < kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    const double t = std::tan(q(steer[u]));
    A(i, 0) = contacts[u].x() + t * contacts[u].y();
    A(i, 1) = -1.0;
    b(i) = t;
  }
  const Eigen::Vector2d km = (A.transpose() * A + 1e-9 * Eigen::Matrix2d::Identity()).ldlt().solve(A.transpose() * b);
  const double kappa = km(0);
  // Hydrostatic drive. HEAP is a Menzi Muck M545, a full-size hydraulic machine (paper Sec. 3.1,
  // DESIGN.md) whose wheels are driven by hydraulic motors fed by a pump; the paper does not
  // describe the circuit, so what follows is the simulator's model of one. The motors are
  // positive displacement: they turn at the speed the oil flow sets whatever the load, up to
  // the relief pressure, and stand still at zero flow (zero swash), on a slope too. They share
  // one pressure (a parallel circuit, like an open differential, so the legs can move the
  // wheels relative to each other). That pressure is a spring: the oil delivered behind the
  // speed reference minus the oil the motors took (`drive_lag_m`, as chassis distance)
  // compresses the oil columns, hoses and tyres, plus the damping of the lines and valves (in
  // form a PI loop on the chassis speed, stiff enough that the load cannot move the machine).
  // The oil taken is counted as the chassis's travel, the wheels rolling under it: counted
  // from the wheels' own turning, a diagonal pair that lost its load on uneven ground (legs
  // held) spun and took the oil while the machine stood. The price: a chassis sliding faster
  // than its wheels turn makes the drive push against the slide, which a locked motor would
  // not (a modelling choice). So a zero command stops the machine within the reference's
  // ramp, and what holds it on a slope is the lag the load compresses (1.7 cm on 6 deg). A
  // PI loop on the chassis speed in its place (1.2e4 N m per m/s against 2e4 N m per m) let
  // the load carry the machine on at 0.05 m/s for 1.8 s after a zero command on a 6 deg
  // rise. A motor held back (a stall against a log) dumps the oil over the relief pressure:
  // the lag is clamped where its spring reaches the motor's torque limit, relief / stiffness
  // = 0.25 m, so a stall stores at most 0.25 m of travel, driven out once the wheel frees
  // itself (the PI loop's clamp stored up to 1 m).
  //   Stiffness 1e5 N m per m and wheel: 4 wheels of 0.55 m give 7.3e5 N/m on 12 t, a 1.2 Hz
  //   mode; damping 1.6e4 N m per m/s, 0.6 of critical on it. A stiffer or more damped drive
  //   (3.4e5 N m per m, or damping 2.4e4) kept the stump's wheel off the ground 0.3-0.5 s in
  //   `sylva eval balance` (0.12-0.15 s with these and with the PI loop).
  constexpr double kDriveStiffnessNmPerM = 1.0e5;
  constexpr double kDriveDampingNmsPerM = 1.6e4;
  mjtNum vel6[6];
  mj_objectVelocity(m, d, mjOBJ_BODY, chassis_body, vel6, 1);
  const double speed_err = speed_ref - vel6[3];
  const double relief_torque_nm = m->actuator_ctrlrange[2 * wheel[0].act + 1];
  const double max_lag_m = relief_torque_nm / kDriveStiffnessNmPerM;
  drive_lag_m = std::clamp(drive_lag_m + speed_err * dt, -max_lag_m, max_lag_m);
  const double drive_torque = kDriveStiffnessNmPerM * drive_lag_m + kDriveDampingNmsPerM * speed_err;
  for (int i = 0; i < kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    // Abduction held at 0 (not used, paper Sec. 7.1).
    setTorque(abd[u], -4e6 * q(abd[u]) + d->qfrc_bias[abd[u].dof]);
    // Flexion: position hold or commanded cylinder force (chassis balancing).
    if (cmd.hold_legs || stopped) {
      setTorque(flex[u], 3e6 * (flex_hold[u] - q(flex[u])) + d->qfrc_bias[flex[u].dof]);
    } else {
      const double force = std::clamp(cmd.flexion_force_n[u], -k.flexion_max_force_n, k.flexion_max_force_n);
      flex_hold[u] = q(flex[u]);
      setTorque(flex[u], force * k.flexion_lever_m);
    }
    // Steering: position servo on the hydraulic actuator output.
    setTorque(steer[u], 4e5 * (steer_act[u].output() - q(steer[u])));
    // Wheels: each at the speed its distance from the centre of rotation implies.
    double factor = 1.0;
    if (std::abs(kappa) > 1e-6) {
      const Eigen::Vector2d c(km(1) / kappa, 1.0 / kappa);
      const double base_r = c.norm();
      factor = (c - contacts[u]).norm() / base_r;
    }
    // The wheel also rolls with the leg's flexion so the contact stays put when the leg
    // moves the wheel fore/aft (wheel centre x = hip_x - L sin f).
    const double leg_roll = k.leg_length_m * std::cos(q(flex[u])) * qd(flex[u]) * std::cos(q(steer[u]));
    const double w_ref = (speed_ref * factor + leg_roll) / k.wheel_radius_m;
    // The drive's shared pressure (above), plus a light per-wheel speed term against spinning.
    setTorque(wheel[u], factor * drive_torque + 2e3 * (w_ref - qd(wheel[u])));
  }

  // ---- cabin slew: velocity servo with the load fed forward ----
  // The hydraulic slewing motor turns at the speed its metered flow sets, whatever the load
  // up to its torque limit, as the arm cylinders do (their servos below feed the bias forward
  // too). A velocity loop alone lets the load set the speed: on a 13.6 deg slope the
  // extended arm's weight (4.5 kN m about the slewing axis at 5.5 m reach across the slope)
  // held the cabin still against a 0.02 rad/s command, and the arm controller saw the cabin
  // not following and stopped the grab 7-14 cm short of the trunk (measured).
  setTorque(cabin, 2e5 * (cabin_vel_ref - qd(cabin)) + d->qfrc_bias[cabin.dof]);

  // ---- arm: position servo on the integrated, limited velocity references ----
  const JointIds* arm[3] = {&boom, &dipper, &tele};
  for (int i = 0; i < 3; ++i) {
    const auto u = static_cast<std::size_t>(i);
    const double kp = i == 2 ? 2e6 : 6e6;
    const double kv = i == 2 ? 1e5 : 4e5;
    setTorque(*arm[i], kp * (arm_pos_ref[u] - q(*arm[i])) + kv * (arm_vel_applied[u] - qd(*arm[i])) +
                           d->qfrc_bias[arm[i]->dof]);
  }
  setTorque(gyaw, 2e4 * (gyaw_pos_ref - q(gyaw)) - 2e3 * qd(gyaw));
}

}  // namespace sylva::sim
