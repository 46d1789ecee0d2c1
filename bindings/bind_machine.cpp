// Python bindings of sylva::machine: the Machine interface every machine binding derives from
// (so mission code and scripts drive the simulator and the CAN machine alike, through the
// one command() defined here), the command and its status, and the model geometry.
#include <cctype>
#include <functional>
#include <string>
#include <vector>

#include "bind_common.hpp"
#include "machine_state_dict.hpp"
#include "sylva/core/error.hpp"
#include "sylva/machine/machine.hpp"
#include "sylva/machine/machine_model.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::machine;

// Kinematics and hydraulics bindings live in bindings/machine/ (another part of the module).

namespace {

std::string typeName(py::handle v) { return py::str(py::type::of(v).attr("__name__")); }

double numberField(py::handle v, const std::string& field) {
  // bool is an int in Python and str converts with float(): neither is a number here.
  if (v.is_none() || py::isinstance<py::bool_>(v) || py::isinstance<py::str>(v) || py::isinstance<py::bytes>(v))
    throw InvalidArgument("MachineCommand." + field + " must be a number, got " + typeName(v));
  try {
    return v.cast<double>();
  } catch (const py::cast_error&) {
    throw InvalidArgument("MachineCommand." + field + " must be a number, got " + typeName(v));
  }
}

template <std::size_t N>
std::array<double, N> arrayField(py::handle v, const std::string& field, const char* order) {
  const std::string need = "MachineCommand." + field + " needs " + std::to_string(N) + " numbers (" + order + ")";
  // Lists, tuples and numpy arrays; a string is a sequence too, but of characters.
  if (py::isinstance<py::str>(v) || py::isinstance<py::bytes>(v) || !py::hasattr(v, "__len__") ||
      !py::hasattr(v, "__getitem__"))
    throw InvalidArgument(need + ", got " + typeName(v));
  const std::size_t n = py::len(v);
  if (n != N) throw InvalidArgument(need + ", got " + std::to_string(n));
  std::array<double, N> out{};
  for (std::size_t i = 0; i < N; ++i) out[i] = numberField(v[py::int_(i)], field + "[" + std::to_string(i) + "]");
  return out;
}

template <std::size_t N>
py::tuple arrayTuple(const std::array<double, N>& a) {
  py::tuple t(N);
  for (std::size_t i = 0; i < N; ++i) t[i] = a[i];
  return t;
}

// An enum field: the bound enum or its name ("close", "CLOSE").
template <class E>
E enumField(py::handle v, const std::string& field) {
  const py::object type = py::type::of<E>();
  if (py::isinstance(v, type)) return v.cast<E>();
  const std::string type_name = py::str(type.attr("__name__"));
  const py::dict members = type.attr("__members__");
  if (py::isinstance<py::str>(v)) {
    std::string name = v.cast<std::string>();
    for (auto& ch : name) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
    if (members.contains(name)) return members[py::str(name)].cast<E>();
  }
  std::string names;
  for (auto item : members) names += (names.empty() ? "" : ", ") + std::string(py::str(item.first));
  throw InvalidArgument("MachineCommand." + field + " must be a " + type_name + " (" + names + ") or its name, got " +
                        (py::isinstance<py::str>(v) ? "'" + v.cast<std::string>() + "'" : typeName(v)));
}

// One field of MachineCommand as Python sees it: its name, how a value is checked and stored,
// how it is read back and what it means. The keyword arguments of MachineCommand(...), its
// properties and the dict form of Machine.command all go through this table, so they name
// and check a field the same way.
struct CommandField {
  const char* name;
  std::function<void(MachineCommand&, py::handle)> set;
  std::function<py::object(const MachineCommand&)> get;
  const char* doc;
};

const std::vector<CommandField>& commandFields() {
  static const std::vector<CommandField> fields = {
      {"steering_rad",
       [](MachineCommand& c, py::handle v) { c.steering_rad = arrayField<kLegCount>(v, "steering_rad", "LF, RF, LR, RR"); },
       [](const MachineCommand& c) -> py::object { return arrayTuple(c.steering_rad); },
       "Steering angle per leg (rad, + left), in Leg order LF, RF, LR, RR."},
      {"wheel_speed_mps",
       [](MachineCommand& c, py::handle v) { c.wheel_speed_mps = numberField(v, "wheel_speed_mps"); },
       [](const MachineCommand& c) -> py::object { return py::float_(c.wheel_speed_mps); },
       "Signed ground speed (m/s, + forward)."},
      {"flexion_force_n",
       [](MachineCommand& c, py::handle v) {
         c.flexion_force_n = arrayField<kLegCount>(v, "flexion_force_n", "LF, RF, LR, RR");
       },
       [](const MachineCommand& c) -> py::object { return arrayTuple(c.flexion_force_n); },
       "Hip flexion cylinder force per leg (N, Leg order LF, RF, LR, RR), the chassis balancing output; "
       "ignored while hold_legs is True."},
      {"hold_legs",
       [](MachineCommand& c, py::handle v) {
         if (!py::isinstance<py::bool_>(v))
           throw InvalidArgument("MachineCommand.hold_legs must be True or False, got " + typeName(v));
         c.hold_legs = v.cast<bool>();
       },
       [](const MachineCommand& c) -> py::object { return py::bool_(c.hold_legs); },
       "True (the default): the legs hold their position and flexion_force_n is ignored."},
      {"cabin_yaw_rate_radps",
       [](MachineCommand& c, py::handle v) { c.cabin_yaw_rate_radps = numberField(v, "cabin_yaw_rate_radps"); },
       [](const MachineCommand& c) -> py::object { return py::float_(c.cabin_yaw_rate_radps); },
       "Cabin slewing rate (rad/s, + counter-clockwise)."},
      {"arm_velocity",
       [](MachineCommand& c, py::handle v) {
         c.arm_velocity = arrayField<3>(v, "arm_velocity", "boom rad/s, dipper rad/s, telescope m/s");
       },
       [](const MachineCommand& c) -> py::object { return arrayTuple(c.arm_velocity); },
       "Arm joint velocities: boom (rad/s), dipper (rad/s), telescope (m/s)."},
      {"gripper_rate_radps",
       [](MachineCommand& c, py::handle v) {
         c.gripper_rate_radps = arrayField<3>(v, "gripper_rate_radps", "roll, pitch, yaw rad/s");
       },
       [](const MachineCommand& c) -> py::object { return arrayTuple(c.gripper_rate_radps); },
       "Gripper rates: roll, pitch, yaw (rad/s)."},
      {"gripper",
       [](MachineCommand& c, py::handle v) { c.gripper = enumField<GripperCommand>(v, "gripper"); },
       [](const MachineCommand& c) -> py::object { return py::cast(c.gripper); },
       "What the gripper's jaws do (GripperCommand HOLD, OPEN, CLOSE, or the name)."},
      {"mode_request",
       [](MachineCommand& c, py::handle v) { c.mode_request = enumField<MachineMode>(v, "mode_request"); },
       [](const MachineCommand& c) -> py::object { return py::cast(c.mode_request); },
       "The mode the command asks for (MachineMode, or the name; default AUTONOMOUS)."},
  };
  return fields;
}

const CommandField& commandField(const std::string& name) {
  for (const auto& f : commandFields())
    if (name == f.name) return f;
  std::string names;
  for (const auto& f : commandFields()) names += (names.empty() ? "" : ", ") + std::string(f.name);
  throw InvalidArgument("unknown MachineCommand field '" + name + "' (fields: " + names + ")");
}

MachineCommand commandFromDict(const py::dict& d) {
  MachineCommand c;
  for (auto item : d) {
    if (!py::isinstance<py::str>(item.first))
      throw InvalidArgument("MachineCommand dict keys are field names, got a key of type " + typeName(item.first));
    commandField(item.first.cast<std::string>()).set(c, item.second);
  }
  return c;
}

py::dict commandToDict(const MachineCommand& c) {
  py::dict d;
  for (const auto& f : commandFields()) d[f.name] = f.get(c);
  return d;
}

}  // namespace

void bind_machine(py::module_& /*root*/, py::module_& m) {
  m.doc() = "The Machine interface (state, command, advance), its command and status, and the harvester "
            "model: footprints, reach, turning radius, dimensions.";

  // A state's "mode" is this enum's number (MachineMode(state["mode"]) is the enum).
  py::enum_<MachineMode>(m, "MachineMode", "Operating mode; autonomous commands only take effect in AUTONOMOUS.")
      .value("MANUAL", MachineMode::Manual, "The operator drives; commands are rejected.")
      .value("AUTONOMOUS", MachineMode::Autonomous, "sylva's commands drive the machine.")
      .value("SAFE_STOP", MachineMode::SafeStop, "Stopped and held until released (operator stop, watchdog).")
      .value("FAULT", MachineMode::Fault, "A fault stopped the machine (see the state's faults).");
  py::enum_<GripperCommand>(m, "GripperCommand", "What the gripper's jaws do (the gripper is open loop).")
      .value("HOLD", GripperCommand::Hold, "Keep the jaws where they are.")
      .value("OPEN", GripperCommand::Open, "Open the jaws.")
      .value("CLOSE", GripperCommand::Close, "Close the jaws (grab).");
  py::enum_<CommandStatus>(m, "CommandStatus", "What Machine.command did with a command.")
      .value("ACCEPTED", CommandStatus::Accepted, "Sent as given.")
      .value("CLAMPED", CommandStatus::Clamped, "Sent after clamping to the machine's limits.")
      .value("REJECTED", CommandStatus::Rejected,
             "Not sent: the machine is not in autonomous mode, a safe stop is active, a fault, or a value is not "
             "finite.");

  py::class_<MachineCommand> cmd(
      m, "MachineCommand",
      "One control cycle's command to a machine (sylva::machine::MachineCommand). Every field is a keyword "
      "argument and a property; a value of the wrong type or length is a ValueError naming the field. What a "
      "machine does with values beyond its limits is Machine.command's (its CommandStatus), as in C++.");
  {
    const MachineCommand d;  // the C++ defaults are the keyword defaults
    cmd.def(py::init([](py::object steering_rad, py::object wheel_speed_mps, py::object flexion_force_n,
                        py::object hold_legs, py::object cabin_yaw_rate_radps, py::object arm_velocity,
                        py::object gripper_rate_radps, py::object gripper, py::object mode_request) {
              MachineCommand c;
              // In commandFields()' order, which is the struct's and the keyword arguments'.
              const py::object values[] = {steering_rad,  wheel_speed_mps,    flexion_force_n,
                                           hold_legs,     cabin_yaw_rate_radps, arm_velocity,
                                           gripper_rate_radps, gripper,       mode_request};
              std::size_t i = 0;
              for (const auto& f : commandFields()) f.set(c, values[i++]);
              return c;
            }),
            py::kw_only(), py::arg("steering_rad") = arrayTuple(d.steering_rad),
            py::arg("wheel_speed_mps") = d.wheel_speed_mps, py::arg("flexion_force_n") = arrayTuple(d.flexion_force_n),
            py::arg("hold_legs") = d.hold_legs, py::arg("cabin_yaw_rate_radps") = d.cabin_yaw_rate_radps,
            py::arg("arm_velocity") = arrayTuple(d.arm_velocity),
            py::arg("gripper_rate_radps") = arrayTuple(d.gripper_rate_radps), py::arg("gripper") = d.gripper,
            py::arg("mode_request") = d.mode_request,
            "A command; every field defaults to the C++ default (no motion, legs held, gripper held, "
            "autonomous mode requested).");
  }
  for (const auto& f : commandFields()) {
    const CommandField* field = &f;  // the table is static: the pointer outlives the module
    cmd.def_property(
        f.name, py::cpp_function([field](const MachineCommand& c) { return field->get(c); }),
        py::cpp_function([field](MachineCommand& c, py::object v) { field->set(c, v); }), f.doc);
  }
  cmd.def_static("safe_stop", &MachineCommand::safeStop,
                 "The command that stops everything: zero speed and rates, legs held, gripper held, SAFE_STOP "
                 "requested.")
      .def_static("from_dict", &commandFromDict, py::arg("fields"),
                  "A command from a dict of field names to values (the fields left out keep their defaults); "
                  "ValueError naming an unknown field or a bad value.")
      .def("to_dict", &commandToDict, "Every field as a dict (field name to value).")
      .def("__repr__", [](const MachineCommand& c) {
        std::string out = "MachineCommand(";
        bool first = true;
        for (const auto& f : commandFields()) {
          out += (first ? "" : ", ") + std::string(f.name) + "=" + std::string(py::repr(f.get(c)));
          first = false;
        }
        return out + ")";
      });

  // Abstract: instances come from sylva.sim.SimulatedMachine, sylva.hardware.HeapCanMachine, ...
  // Every method is defined here once; the machines add only what is their own (fault
  // injection, CAN diagnostics), so a script written for one machine runs on another.
  py::class_<Machine>(m, "Machine", "The one interface between sylva and a machine, simulated or real.")
      .def("state", [](const Machine& mm) { return sylva::bindings::machineStateToDict(mm.state()); },
           "Latest state as a dict (time_s, pose, legs, arm, imu, mode: the number of a MachineMode, faults: "
           "the C++ MachineFault bits, ...).")
      .def("command", [](Machine& mm, const MachineCommand& c) { return mm.command(c); }, py::arg("command"),
           "Queues a MachineCommand for the next control cycle; returns the CommandStatus (ACCEPTED, CLAMPED "
           "to the machine's limits, or REJECTED).")
      .def("command", [](Machine& mm, const py::dict& c) { return mm.command(commandFromDict(c)); },
           py::arg("command"),
           "Queues a command given as a dict of MachineCommand fields (MachineCommand.from_dict: an unknown "
           "field is a ValueError naming it); returns the CommandStatus.")
      .def("advance", [](Machine& mm) {
        py::gil_scoped_release release;
        return mm.advance();
      }, "One control cycle; False on a fault or timeout.")
      .def_property_readonly("control_period_s", &Machine::controlPeriodS, "Control period (s; 0.01 at 100 Hz).")
      .def("lidar_ids", &Machine::lidarIds, "Identifiers of the machine's LiDARs (empty for a machine without).")
      .def("latest_scan", [](Machine& mm, const std::string& id, double after_s) -> py::object {
             LidarScan scan;
             if (!mm.latestScan(id, after_s, scan)) return py::none();
             return py::make_tuple(scan.stamp_s, scan.points.xyz());
           }, py::arg("sensor_id"), py::arg("after_s") = -1.0,
           "Newest sweep of a LiDAR newer than after_s (machine time, s): (stamp_s, Nx3 points in the sensor "
           "frame), or None.")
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
