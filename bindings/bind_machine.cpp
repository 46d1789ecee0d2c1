// Python bindings of sylva::machine: the Machine interface every machine binding derives from
// (so mission code accepts the simulator and the CAN machine alike) and the model geometry.
#include "bind_common.hpp"
#include "machine_state_dict.hpp"
#include "sylva/machine/machine.hpp"
#include "sylva/machine/machine_model.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::machine;

// Kinematics and hydraulics bindings live in bindings/machine/ (another part of the module).

void bind_machine(py::module_& /*root*/, py::module_& m) {
  m.doc() = "The Machine interface and the harvester model: footprints, reach, turning radius, dimensions.";

  // Abstract: instances come from sylva.sim.SimulatedMachine, sylva.hardware.HeapCanMachine, ...
  py::class_<Machine>(m, "Machine", "The one interface between sylva and a machine, simulated or real.")
      .def("state", [](const Machine& mm) { return sylva::bindings::machineStateToDict(mm.state()); },
           "Latest state as a dict (time_s, pose, legs, arm, imu, mode, faults, ...).")
      .def("send_command", [](Machine& mm, const py::dict& c) {
             return static_cast<int>(mm.command(sylva::bindings::commandFromDict(c)));
           }, py::arg("command"),
           "Queues a command (dict of MachineCommand fields: steering_rad, wheel_speed_mps, flexion_force_n, "
           "hold_legs, cabin_yaw_rate_radps, arm_velocity, gripper_rate_radps, gripper, mode_request); "
           "0 accepted, 1 clamped, 2 rejected.")
      .def("advance", [](Machine& mm) {
        py::gil_scoped_release release;
        return mm.advance();
      }, "One control cycle; False on a fault or timeout.")
      .def_property_readonly("control_period_s", &Machine::controlPeriodS)
      .def("lidar_ids", &Machine::lidarIds)
      .def("operator_stop", &Machine::operatorStop, py::arg("engaged"), "Operator stop: wins over everything until released.");

  py::class_<MachineModel> cls(m, "MachineModel",
                               "HEAP geometry in the base frame (origin at the cabin's slewing axis).");
  cls.def(py::init<>())
      .def_static("heap_default", &MachineModel::heapDefault, "The HEAP defaults (config/machines/heap.yaml).")
      .def_static("from_yaml_file", &MachineModel::fromYaml, py::arg("path"), "Loads and validates a machine YAML file.")
      .def("path_footprint", &MachineModel::pathFootprint, "Path-planning footprint (Polygon2, base frame).")
      .def("approach_footprint", &MachineModel::approachFootprint,
           "Approach-pose footprint (Polygon2, base frame), wider for the cabin turn.")
      .def_readwrite("name", &MachineModel::name)
      .def_readwrite("path_footprint_xy", &MachineModel::path_footprint_xy)
      .def_readwrite("approach_footprint_xy", &MachineModel::approach_footprint_xy)
      .def_readwrite("arm_reach_m", &MachineModel::arm_reach_m)
      .def_readwrite("arm_min_reach_m", &MachineModel::arm_min_reach_m)
      .def_readwrite("arm_slab_width_m", &MachineModel::arm_slab_width_m)
      .def_readwrite("arm_height_m", &MachineModel::arm_height_m)
      .def_readwrite("arm_retracted_reach_m", &MachineModel::arm_retracted_reach_m)
      .def_readwrite("turning_radius_m", &MachineModel::turning_radius_m)
      .def_readwrite("length_m", &MachineModel::length_m)
      .def_readwrite("width_m", &MachineModel::width_m)
      .def_readwrite("height_m", &MachineModel::height_m)
      .def_readwrite("cabin_swing_radius_m", &MachineModel::cabin_swing_radius_m)
      .def_readwrite("cabin_bottom_height_m", &MachineModel::cabin_bottom_height_m)
      .def_readwrite("cabin_top_height_m", &MachineModel::cabin_top_height_m);
  sylva::bindings::addConfigYaml(cls);
}
