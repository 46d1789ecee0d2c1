// Python bindings of the machine-side sweep (sylva/perception/machine_sweep.hpp): the scanning
// manoeuvre on the simulated machine, the self-filter shapes from the machine model.
#include "bind_common.hpp"
#include "sylva/perception/machine_sweep.hpp"
#include "sylva/sim/simulated_machine.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::perception;

namespace {
py::dict reportDict(const LocalMapReport& rep) {
  py::dict d;
  d["scans"] = rep.scans;
  d["scans_by_icp"] = rep.scans_by_icp;
  d["points_in"] = rep.points_in;
  d["points_out"] = rep.points_out;
  return d;
}
}  // namespace

void bind_perception_machine(py::module_& m) {
  py::class_<MachineBodyConfig> body(m, "MachineBodyConfig", "Body volumes of the self-filter (chassis, cabin, legs, wheels, arm).");
  body.def(py::init<>())
      .def_readwrite("chassis_centre_m", &MachineBodyConfig::chassis_centre_m)
      .def_readwrite("chassis_half_extents_m", &MachineBodyConfig::chassis_half_extents_m)
      .def_readwrite("cabin_centre_m", &MachineBodyConfig::cabin_centre_m)
      .def_readwrite("cabin_half_extents_m", &MachineBodyConfig::cabin_half_extents_m)
      .def_readwrite("leg_radius_m", &MachineBodyConfig::leg_radius_m)
      .def_readwrite("wheel_shape_width_m", &MachineBodyConfig::wheel_shape_width_m)
      .def_readwrite("boom_radius_m", &MachineBodyConfig::boom_radius_m)
      .def_readwrite("dipper_radius_m", &MachineBodyConfig::dipper_radius_m)
      .def_readwrite("gripper_radius_m", &MachineBodyConfig::gripper_radius_m);
  bindings::addConfigYaml(body);

  py::class_<MachineSweepConfig> cfg(m, "MachineSweepConfig", "The scanning manoeuvre (paper Sec. 6: +-30 deg cabin sweep).");
  cfg.def(py::init<>())
      .def_readwrite("sensors", &MachineSweepConfig::sensors)
      .def_readwrite("sweep_half_angle_rad", &MachineSweepConfig::sweep_half_angle_rad)
      .def_readwrite("sweep_rate_radps", &MachineSweepConfig::sweep_rate_radps)
      .def_readwrite("slew_rate_radps", &MachineSweepConfig::slew_rate_radps)
      .def_readwrite("slew_gain_per_s", &MachineSweepConfig::slew_gain_per_s)
      .def_readwrite("slew_tolerance_rad", &MachineSweepConfig::slew_tolerance_rad)
      .def_readwrite("yaw_integral_gain_per_s2", &MachineSweepConfig::yaw_integral_gain_per_s2)
      .def_readwrite("max_cabin_rate_radps", &MachineSweepConfig::max_cabin_rate_radps)
      .def_readwrite("slew_accept_rad", &MachineSweepConfig::slew_accept_rad)
      .def_readwrite("slew_stall_rate_radps", &MachineSweepConfig::slew_stall_rate_radps)
      .def_readwrite("slew_stall_s", &MachineSweepConfig::slew_stall_s)
      .def_readwrite("max_phase_s", &MachineSweepConfig::max_phase_s)
      .def_readwrite("tuck_arm", &MachineSweepConfig::tuck_arm)
      .def_readwrite("tuck_boom_rad", &MachineSweepConfig::tuck_boom_rad)
      .def_readwrite("tuck_dipper_rad", &MachineSweepConfig::tuck_dipper_rad)
      .def_readwrite("tuck_gain_per_s", &MachineSweepConfig::tuck_gain_per_s)
      .def_readwrite("tuck_rate_radps", &MachineSweepConfig::tuck_rate_radps)
      .def_readwrite("tuck_tolerance_rad", &MachineSweepConfig::tuck_tolerance_rad)
      .def_readwrite("patch_half_size_m", &MachineSweepConfig::patch_half_size_m)
      .def_readwrite("assembler", &MachineSweepConfig::assembler)
      .def_readwrite("self_filter", &MachineSweepConfig::self_filter)
      .def_readwrite("body", &MachineSweepConfig::body)
      .def_readwrite("detector", &MachineSweepConfig::detector);
  bindings::addConfigYaml(cfg);

  py::class_<SweepDetectionResult>(m, "SweepDetectionResult", "Result of the scanning manoeuvre and the detection.")
      .def_property_readonly("sweep_status", [](const SweepDetectionResult& r) { return sweepStatusName(r.sweep_status); })
      .def_readonly("message", &SweepDetectionResult::message)
      .def_readonly("detection", &SweepDetectionResult::detection)
      .def_readonly("trees_in_map", &SweepDetectionResult::trees_in_map)
      .def_property_readonly("target_in_map", [](const SweepDetectionResult& r) -> py::object {
        return r.targetInMap() ? py::cast(*r.targetInMap()) : py::none();
      })
      .def_readonly("local_map", &SweepDetectionResult::local_map)
      .def_property_readonly("map_T_local", [](const SweepDetectionResult& r) { return Eigen::Matrix4d(r.map_T_local.matrix()); })
      .def_readonly("expected_in_local", &SweepDetectionResult::expected_in_local)
      .def_property_readonly("assembly", [](const SweepDetectionResult& r) { return reportDict(r.assembly); })
      .def_readonly("self_filtered_points", &SweepDetectionResult::self_filtered_points)
      .def_readonly("sweep_duration_s", &SweepDetectionResult::sweep_duration_s)
      .def_readonly("slew_error_rad", &SweepDetectionResult::slew_error_rad)
      .def_readonly("detect_time_s", &SweepDetectionResult::detect_time_s)
      .def_readonly("detect_cpu_s", &SweepDetectionResult::detect_cpu_s);

  m.def("scan_and_detect",
        [](sim::SimulatedMachine& machine, const Eigen::Vector2d& expected_xy, const MachineSweepConfig& config) {
          py::gil_scoped_release release;
          return scanAndDetect(machine, machine.kinematics(), expected_xy, config);
        },
        py::arg("machine"), py::arg("expected_xy"), py::arg("config") = MachineSweepConfig{},
        "Runs the +-30 deg cabin sweep on a sylva.sim.SimulatedMachine towards expected_xy (map frame), "
        "stitches the cabin LiDAR scans from the joint state, self-filters and detects the trees of the patch.");
  m.def("machine_body_shapes",
        [](const sim::SimulatedMachine& machine, const MachineBodyConfig& body) {
          return machineBodyShapes(machine.kinematics(), machine.state(), body);
        },
        py::arg("machine"), py::arg("body") = MachineBodyConfig{},
        "Self-filter shapes (base frame) for the machine's current joint state.");
}
