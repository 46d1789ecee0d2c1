// Python bindings of sylva::machine (the model geometry part).
#include "bind_common.hpp"
#include "sylva/machine/machine_model.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::machine;

// Kinematics and hydraulics bindings live in bindings/machine/ (another part of the module).

void bind_machine(py::module_& /*root*/, py::module_& m) {
  m.doc() = "The harvester model: footprints, reach, turning radius, dimensions.";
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
