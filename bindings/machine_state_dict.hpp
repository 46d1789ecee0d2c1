#pragma once
// machine::MachineState as a Python dict: what sylva.machine.Machine.state() returns for every
// machine, and what the simulated CAN controller reports of its plant, so all give the same keys.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

#include "sylva/machine/machine.hpp"

namespace sylva::bindings {
namespace py = pybind11;

inline py::dict machineStateToDict(const machine::MachineState& s) {
  py::dict d;
  d["time_s"] = s.time_s;
  d["pose"] = s.base_pose.toPose2();
  d["position"] = s.base_pose.translation;
  d["roll_rad"] = s.imu.roll_rad;
  d["pitch_rad"] = s.imu.pitch_rad;
  d["valid"] = s.valid;
  d["mode"] = static_cast<int>(s.mode);
  d["faults"] = s.faults;
  d["forward_speed_mps"] = s.forward_speed_mps;
  d["yaw_rate_radps"] = s.yaw_rate_radps;
  d["cabin_yaw_rad"] = s.cabin_yaw_rad;
  d["cabin_yaw_rate_radps"] = s.cabin_yaw_rate_radps;
  py::list legs;
  for (const auto& l : s.legs) {
    py::dict ld;
    ld["flexion_rad"] = l.flexion_rad;
    ld["abduction_rad"] = l.abduction_rad;
    ld["steering_rad"] = l.steering_rad;
    ld["wheel_speed_radps"] = l.wheel_speed_radps;
    ld["flexion_force_n"] = l.flexion_force_n;
    ld["contact_force_n"] = l.contact_force_n;
    ld["cylinder_pressure_pa"] = py::make_tuple(l.cylinder_pressure_pa[0], l.cylinder_pressure_pa[1]);
    legs.append(ld);
  }
  d["legs"] = legs;
  py::dict arm;
  arm["boom_rad"] = s.arm.boom_rad;
  arm["dipper_rad"] = s.arm.dipper_rad;
  arm["telescope_m"] = s.arm.telescope_m;
  arm["gripper_roll_rad"] = s.arm.gripper_roll_rad;
  arm["gripper_pitch_rad"] = s.arm.gripper_pitch_rad;
  arm["gripper_yaw_rad"] = s.arm.gripper_yaw_rad;
  arm["gripper_opening"] = s.arm.gripper_opening;
  arm["gripper_holding"] = s.arm.gripper_holding;
  arm["velocity"] = py::make_tuple(s.arm.velocity[0], s.arm.velocity[1], s.arm.velocity[2]);
  d["arm"] = arm;
  py::dict imu;
  imu["roll_rad"] = s.imu.roll_rad;
  imu["pitch_rad"] = s.imu.pitch_rad;
  imu["angular_velocity_radps"] = py::make_tuple(s.imu.angular_velocity_radps[0], s.imu.angular_velocity_radps[1],
                                                 s.imu.angular_velocity_radps[2]);
  imu["linear_acceleration_mps2"] = py::make_tuple(s.imu.linear_acceleration_mps2[0], s.imu.linear_acceleration_mps2[1],
                                                   s.imu.linear_acceleration_mps2[2]);
  d["imu"] = imu;
  return d;
}

}  // namespace sylva::bindings
