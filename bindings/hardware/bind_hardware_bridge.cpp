// Python bindings of the CAN bridge (a binding part of sylva.hardware): any sylva.machine.Machine,
// typically sylva.sim.SimulatedMachine, driven through the HEAP CAN protocol in lockstep.
#include "bind_common.hpp"
#include "sylva/hardware/can_bridged_machine.hpp"
#include "sylva/hardware/heap_protocol.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::hardware;

void bind_hardware_bridge(py::module_& m) {
  py::class_<CanBridgeConfig> cfg(m, "CanBridgeConfig", "Settings of the simulator-behind-CAN bridge.");
  cfg.def(py::init<>())
      .def_readwrite("machine", &CanBridgeConfig::machine)
      .def_readwrite("controller", &CanBridgeConfig::controller)
      .def_readwrite("latency_s", &CanBridgeConfig::latency_s)
      .def_readwrite("loss_probability", &CanBridgeConfig::loss_probability)
      .def_readwrite("seed", &CanBridgeConfig::seed)
      .def_readwrite("record_path", &CanBridgeConfig::record_path);
  sylva::bindings::addConfigYaml(cfg);

  py::class_<CanBridgedMachine, machine::Machine>(
      m, "CanBridgedMachine",
      "A Machine whose commands and joint state cross the HEAP CAN bus to a controller node that drives "
      "`plant` (e.g. sylva.sim.SimulatedMachine). LiDAR scans and the base pose come from the plant "
      "(side channels, as on the real machine). The plant must stay alive and must not be advanced "
      "directly while bridged.")
      .def(py::init([](machine::Machine& plant, const CanBridgeConfig& c) {
             // The Python object owns the plant; keep_alive below ties its lifetime to the bridge.
             std::shared_ptr<machine::Machine> borrowed(&plant, [](machine::Machine*) {});
             return std::make_unique<CanBridgedMachine>(borrowed, loadHeapDbc(), c);
           }),
           py::arg("plant"), py::arg("config") = CanBridgeConfig{}, py::keep_alive<1, 2>())
      .def_property_readonly("can_machine", &CanBridgedMachine::canMachine, py::return_value_policy::reference_internal,
                             "sylva's side of the bus (HeapCanMachine: diagnostics(), ...).")
      .def_property_readonly("frames_recorded", &CanBridgedMachine::framesRecorded)
      .def("set_controller_heartbeat", [](CanBridgedMachine& b, bool on) { b.controller().setSendHeartbeat(on); },
           py::arg("enabled"), "Fault injection: the controller stops (False) or resumes sending its heartbeat.")
      .def("set_controller_state", [](CanBridgedMachine& b, bool on) { b.controller().setSendState(on); },
           py::arg("enabled"), "Fault injection: the controller stops (False) or resumes sending state messages.")
      .def("set_controller_operator_stop", [](CanBridgedMachine& b, bool on) { b.controller().setOperatorStop(on); },
           py::arg("engaged"),
           "The stop button on the machine (the controller's side of the bus) pressed (True) or released; "
           "sylva's side learns of it from the controller's MachineStatus.");
}
