// Python bindings of HEAP's kinematics and hydraulics (sylva::machine), a part registered
// after bind_machine (see bindings/CMakeLists.txt).
#include "bind_common.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/machine/hydraulics.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::machine;

void bind_machine_kinematics(py::module_& m) {
  py::enum_<Leg>(m, "Leg")
      .value("LEFT_FRONT", Leg::LeftFront)
      .value("RIGHT_FRONT", Leg::RightFront)
      .value("LEFT_REAR", Leg::LeftRear)
      .value("RIGHT_REAR", Leg::RightRear);

  py::class_<CylinderConfig> cyl(m, "CylinderConfig", "A hydraulic cylinder on a revolute (or linear) joint.");
  cyl.def(py::init<>())
      .def_readwrite("lever_a_m", &CylinderConfig::lever_a_m)
      .def_readwrite("lever_b_m", &CylinderConfig::lever_b_m)
      .def_readwrite("offset_rad", &CylinderConfig::offset_rad)
      .def_readwrite("bore_m", &CylinderConfig::bore_m)
      .def_readwrite("rod_m", &CylinderConfig::rod_m)
      .def_readwrite("stroke_min_m", &CylinderConfig::stroke_min_m)
      .def_readwrite("stroke_max_m", &CylinderConfig::stroke_max_m)
      .def_readwrite("max_speed_mps", &CylinderConfig::max_speed_mps)
      .def_readwrite("max_pressure_pa", &CylinderConfig::max_pressure_pa)
      .def("length", &CylinderConfig::length, py::arg("q"))
      .def("length_rate", &CylinderConfig::lengthRate, py::arg("q"))
      .def("flow", &CylinderConfig::flow, py::arg("q"), py::arg("qdot"))
      .def("max_force", &CylinderConfig::maxForce, py::arg("push"));

  py::class_<HeapKinematicsConfig> cfg(m, "HeapKinematicsConfig",
                                       "HEAP kinematic/hydraulic parameters (config/machines/heap_kinematics.yaml).");
  cfg.def(py::init<>())
      .def_static("heap_default", &HeapKinematicsConfig::heapDefault)
      .def_static("from_yaml_file", &HeapKinematicsConfig::fromYaml, py::arg("path"),
                  "Loads the machine file's kinematics (or a flat file of these fields).")
      .def("total_mass_kg", &HeapKinematicsConfig::totalMassKg)
      .def_readwrite("leg_mount_xyz", &HeapKinematicsConfig::leg_mount_xyz)
      .def_readwrite("leg_length_m", &HeapKinematicsConfig::leg_length_m)
      .def_readwrite("wheel_radius_m", &HeapKinematicsConfig::wheel_radius_m)
      .def_readwrite("steering_limit_rad", &HeapKinematicsConfig::steering_limit_rad)
      .def_readwrite("max_speed_mps", &HeapKinematicsConfig::max_speed_mps)
      .def_readwrite("cabin_yaw_rate_radps", &HeapKinematicsConfig::cabin_yaw_rate_radps)
      .def_readwrite("cabin_body_x_m", &HeapKinematicsConfig::cabin_body_x_m)
      .def_readwrite("cabin_body_length_m", &HeapKinematicsConfig::cabin_body_length_m)
      .def_readwrite("cabin_body_width_m", &HeapKinematicsConfig::cabin_body_width_m)
      .def_readwrite("cabin_body_bottom_z_m", &HeapKinematicsConfig::cabin_body_bottom_z_m)
      .def_readwrite("cabin_body_height_m", &HeapKinematicsConfig::cabin_body_height_m)
      .def_readwrite("boom_length_m", &HeapKinematicsConfig::boom_length_m)
      .def_readwrite("dipper_length_m", &HeapKinematicsConfig::dipper_length_m)
      .def_readwrite("telescope_max_m", &HeapKinematicsConfig::telescope_max_m)
      .def_readwrite("gripper_jaw_span_m", &HeapKinematicsConfig::gripper_jaw_span_m)
      .def_readwrite("gripper_jaw_zone_m", &HeapKinematicsConfig::gripper_jaw_zone_m)
      .def_readwrite("gripper_close_time_s", &HeapKinematicsConfig::gripper_close_time_s)
      .def_readwrite("boom_radius_m", &HeapKinematicsConfig::boom_radius_m)
      .def_readwrite("dipper_radius_m", &HeapKinematicsConfig::dipper_radius_m)
      .def_readwrite("telescope_radius_m", &HeapKinematicsConfig::telescope_radius_m)
      .def_readwrite("gripper_radius_m", &HeapKinematicsConfig::gripper_radius_m)
      .def_readwrite("retract_boom_rad", &HeapKinematicsConfig::retract_boom_rad)
      .def_readwrite("retract_dipper_rad", &HeapKinematicsConfig::retract_dipper_rad)
      .def_readwrite("retract_telescope_m", &HeapKinematicsConfig::retract_telescope_m)
      .def_readwrite("pump_flow_max_m3ps", &HeapKinematicsConfig::pump_flow_max_m3ps)
      .def_readwrite("boom_cylinder", &HeapKinematicsConfig::boom_cylinder)
      .def_readwrite("dipper_cylinder", &HeapKinematicsConfig::dipper_cylinder)
      .def_readwrite("telescope_cylinder", &HeapKinematicsConfig::telescope_cylinder);
  sylva::bindings::addConfigYaml(cfg);

  py::class_<ArmJoints>(m, "ArmJoints")
      .def(py::init<>())
      .def_readwrite("boom_rad", &ArmJoints::boom_rad)
      .def_readwrite("dipper_rad", &ArmJoints::dipper_rad)
      .def_readwrite("telescope_m", &ArmJoints::telescope_m)
      .def_readwrite("gripper_yaw_rad", &ArmJoints::gripper_yaw_rad);

  py::class_<ArmOutline>(m, "ArmOutline", "The arm seen from above with the cabin forward (cabin frame, m).")
      .def_readonly("ahead_m", &ArmOutline::ahead_m)
      .def_readonly("behind_m", &ArmOutline::behind_m)
      .def_readonly("half_width_m", &ArmOutline::half_width_m)
      .def_readonly("farthest_part", &ArmOutline::farthest_part);

  py::class_<ArmIkSolution>(m, "ArmIkSolution")
      .def_property_readonly("status", [](const ArmIkSolution& s) {
        return s.status == IkStatus::Ok ? "ok" : s.status == IkStatus::OutOfReach ? "out_of_reach" : "joint_limit";
      })
      .def_readonly("cabin_yaw_rad", &ArmIkSolution::cabin_yaw_rad)
      .def_readonly("joints", &ArmIkSolution::joints);

  py::class_<HeapKinematics>(m, "HeapKinematics", "Forward/inverse kinematics of HEAP's legs, cabin and arm.")
      .def(py::init<const HeapKinematicsConfig&>(), py::arg("config") = HeapKinematicsConfig{})
      .def_property_readonly("config", &HeapKinematics::config)
      .def("hip", &HeapKinematics::hip, py::arg("leg"))
      .def("neutral_flexion", &HeapKinematics::neutralFlexion, py::arg("leg"))
      .def("wheel_center", &HeapKinematics::wheelCenter, py::arg("leg"), py::arg("flexion_rad"),
           py::arg("abduction_rad") = 0.0)
      .def("contact_point", &HeapKinematics::contactPoint, py::arg("leg"), py::arg("flexion_rad"),
           py::arg("abduction_rad") = 0.0)
      .def("leg_ik", [](const HeapKinematics& k, Leg leg, const Eigen::Vector3d& w) {
             double f = 0, a = 0;
             const bool ok = k.legIk(leg, w, f, a);
             return py::make_tuple(ok, f, a);
           }, py::arg("leg"), py::arg("wheel_center"), "(ok, flexion_rad, abduction_rad)")
      .def("flexion_for_hip_height", &HeapKinematics::flexionForHipHeight, py::arg("leg"), py::arg("hip_height_m"))
      .def("gripper_in_cabin", &HeapKinematics::gripperInCabin, py::arg("joints"))
      .def("gripper_in_base", &HeapKinematics::gripperInBase, py::arg("cabin_yaw_rad"), py::arg("joints"))
      .def("arm_jacobian", [](const HeapKinematics& k, const ArmJoints& q) { return Eigen::MatrixXd(k.armJacobian(q)); },
           py::arg("joints"))
      .def("arm_ik", &HeapKinematics::armIk, py::arg("target_in_base"), py::arg("gripper_world_yaw_rad") = 0.0,
           py::arg("preferred_telescope_m") = 0.5)
      .def("arm_joints_within_limits", &HeapKinematics::armJointsWithinLimits, py::arg("joints"),
           py::arg("tolerance") = 1e-9)
      .def("arm_flow", &HeapKinematics::armFlow, py::arg("joints"), py::arg("qdot"))
      .def("retract_pose", &HeapKinematics::retractPose, "The retracted arm of the config (retract_*).")
      .def("arm_outline", &HeapKinematics::armOutline, py::arg("joints"),
           "The arm's links, gripper and open jaws seen from above with the cabin forward (ArmOutline).")
      .def("tyre_outline", &HeapKinematics::tyreOutline, py::arg("leg"), py::arg("flexion_rad"),
           py::arg("steering_rad") = 0.0,
           "The tyre seen from above (base frame): the rectangle of its diameter by its width about the wheel centre.");
  m.def("require_retracted_arm_in_footprint", &requireRetractedArmInFootprint, py::arg("model"),
        py::arg("kinematics"), py::arg("source") = "",
        "Raises ValueError unless the retracted arm (links, gripper, open jaws; cabin forward) lies inside the "
        "path footprint and reaches as far as arm_retracted_reach_m; the machine file loaders call it.");
  m.def("require_footprints_hold_tyres", &requireFootprintsHoldTyres, py::arg("model"), py::arg("kinematics"),
        py::arg("source") = "",
        "Raises ValueError unless both footprints of the MachineModel contain every tyre (wheels straight, neutral "
        "flexion), naming the footprint, the leg and the kinematics; the machine file loaders call it.");
}
