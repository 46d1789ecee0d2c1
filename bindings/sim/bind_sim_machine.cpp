// Python bindings of sim::SimulatedMachine (the MuJoCo harvester). Called from bind_sim.cpp:
// bind_sim_machine(m). States come back as dicts; commands are keyword arguments.
#include "bind_common.hpp"
#include "machine_state_dict.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/simulated_machine.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::sim;


void bind_sim_machine(py::module_& m) {
  py::class_<SimulatedMachineConfig> cfg(m, "SimulatedMachineConfig", "MuJoCo harvester simulation settings.");
  cfg.def(py::init<>())
      .def_readwrite("friction", &SimulatedMachineConfig::friction)
      .def_readwrite("friction_dry", &SimulatedMachineConfig::friction_dry)
      .def_readwrite("friction_wet", &SimulatedMachineConfig::friction_wet)
      .def_readwrite("timestep_s", &SimulatedMachineConfig::timestep_s)
      .def_readwrite("slope_deg", &SimulatedMachineConfig::slope_deg)
      .def_readwrite("slope_azimuth_rad", &SimulatedMachineConfig::slope_azimuth_rad)
      .def_readwrite("terrain_size_m", &SimulatedMachineConfig::terrain_size_m)
      .def_readwrite("terrain_resolution_m", &SimulatedMachineConfig::terrain_resolution_m)
      .def_readwrite("start_x_m", &SimulatedMachineConfig::start_x_m)
      .def_readwrite("start_y_m", &SimulatedMachineConfig::start_y_m)
      .def_readwrite("start_yaw_rad", &SimulatedMachineConfig::start_yaw_rad)
      .def_readwrite("start_autonomous", &SimulatedMachineConfig::start_autonomous)
      .def_readwrite("trunk_obstacles", &SimulatedMachineConfig::trunk_obstacles)
      .def_readwrite("seed", &SimulatedMachineConfig::seed)
      .def_readwrite("extra_cylinders", &SimulatedMachineConfig::extra_cylinders);
  sylva::bindings::addConfigYaml(cfg);

  py::class_<SimulatedMachine, machine::Machine>(m, "SimulatedMachine", "HEAP on MuJoCo implementing the Machine interface.")
      .def(py::init([](const SimulatedMachineConfig& c, py::object world) {
             std::shared_ptr<const ForestWorld> w;
             if (!world.is_none()) w = std::make_shared<const ForestWorld>(world.cast<const ForestWorld&>());
             return std::make_unique<SimulatedMachine>(c, machine::HeapKinematicsConfig{}, w);
           }),
           py::arg("config") = SimulatedMachineConfig{}, py::arg("world") = py::none())
      .def("state", [](const SimulatedMachine& s) { return sylva::bindings::machineStateToDict(s.state()); })
      .def("command", [](SimulatedMachine& s, std::array<double, 4> steering_rad, double wheel_speed_mps,
                         double cabin_yaw_rate_radps, std::array<double, 3> arm_velocity) {
             machine::MachineCommand c;
             c.steering_rad = steering_rad;
             c.wheel_speed_mps = wheel_speed_mps;
             c.cabin_yaw_rate_radps = cabin_yaw_rate_radps;
             c.arm_velocity = arm_velocity;
             const auto st = s.command(c);
             return st == machine::CommandStatus::Accepted ? "accepted"
                    : st == machine::CommandStatus::Clamped ? "clamped" : "rejected";
           },
           py::arg("steering_rad") = std::array<double, 4>{0, 0, 0, 0}, py::arg("wheel_speed_mps") = 0.0,
           py::arg("cabin_yaw_rate_radps") = 0.0, py::arg("arm_velocity") = std::array<double, 3>{0, 0, 0})
      .def("advance", &SimulatedMachine::advance)
      .def("run", &SimulatedMachine::run, py::arg("cycles"), py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("control_period_s", &SimulatedMachine::controlPeriodS)
      .def("lidar_ids", &SimulatedMachine::lidarIds)
      .def("latest_scan", [](SimulatedMachine& s, const std::string& id, double after_s) -> py::object {
             machine::LidarScan scan;
             if (!s.latestScan(id, after_s, scan)) return py::none();
             return py::make_tuple(scan.stamp_s, scan.points.xyz());
           }, py::arg("sensor_id"), py::arg("after_s") = -1.0, "(stamp_s, Nx3 points in the sensor frame) or None")
      .def("operator_stop", &SimulatedMachine::operatorStop, py::arg("engaged"))
      .def("true_pose", &SimulatedMachine::truePose)
      .def("terrain_height", &SimulatedMachine::terrainHeight, py::arg("x"), py::arg("y"))
      .def("mjcf", &SimulatedMachine::mjcf);
}
