// Python bindings of sylva::hardware: CAN frames, the virtual and SocketCAN buses, candump
// logs, the DBC codec, the HEAP protocol helpers and HeapCanMachine / HeapControllerNode.
// HeapCanMachine takes its state(), command() and advance() from sylva.machine.Machine.
#include "bind_common.hpp"
#include "machine_state_dict.hpp"
#include "sylva/core/error.hpp"
#include "sylva/hardware/can_error.hpp"
#include "sylva/hardware/candump_log.hpp"
#include "sylva/hardware/dbc.hpp"
#include "sylva/hardware/heap_can_machine.hpp"
#include "sylva/hardware/heap_controller_node.hpp"
#include "sylva/hardware/heap_protocol.hpp"
#include "sylva/hardware/socket_can_bus.hpp"
#include "sylva/hardware/virtual_can_bus.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::hardware;
using sylva::bindings::addConfigYaml;

namespace {

CanFrame makeFrame(std::uint32_t id, const py::bytes& data, bool extended, bool fd, bool bitrate_switch, bool remote,
                   double timestamp_s) {
  const std::string d = data;
  CanFrame f;
  f.id = id;
  f.extended = extended;
  f.fd = fd;
  f.bitrate_switch = bitrate_switch;
  f.remote = remote;
  f.timestamp_s = timestamp_s;
  if (d.size() > kCanFdMaxLength) throw InvalidArgument("CanFrame: at most 64 data bytes");
  f.length = static_cast<std::uint8_t>(d.size());
  std::copy(d.begin(), d.end(), f.data.begin());
  if (!f.valid()) throw InvalidArgument("CanFrame: invalid id/length/flags combination (id 0x" + [&] {
                                          char b[16];
                                          std::snprintf(b, sizeof(b), "%X", id);
                                          return std::string(b);
                                        }() + ")");
  return f;
}

py::dict diagnosticsToDict(const HeapCanDiagnostics& g) {
  py::dict d;
  d["frames_received"] = g.frames_received;
  d["checksum_errors"] = g.checksum_errors;
  d["counter_jumps"] = g.counter_jumps;
  d["frames_lost"] = g.frames_lost;
  d["out_of_order"] = g.out_of_order;
  d["late_frames"] = g.late_frames;
  d["short_frames"] = g.short_frames;
  d["unknown_frames"] = g.unknown_frames;
  d["error_frames"] = g.error_frames;
  d["commands_sent"] = g.commands_sent;
  d["send_failures"] = g.send_failures;
  d["safe_stops"] = g.safe_stops;
  d["bus_off_recoveries"] = g.bus_off_recoveries;
  d["cycles"] = g.cycles;
  d["safe_stop_active"] = g.safe_stop_active;
  d["stop_reasons"] = g.stop_reasons;
  return d;
}

}  // namespace

void bind_hardware(py::module_& /*root*/, py::module_& m) {
  m.doc() = "CAN buses (virtual, SocketCAN), candump logs, the DBC codec and the HEAP CAN machine.";

  py::class_<CanFrame>(m, "CanFrame", "A classic or FD CAN frame (fixed size, copied by value).")
      .def(py::init(&makeFrame), py::arg("id") = 0, py::arg("data") = py::bytes(), py::arg("extended") = false,
           py::arg("fd") = false, py::arg("bitrate_switch") = false, py::arg("remote") = false, py::arg("timestamp_s") = 0.0)
      .def_readwrite("id", &CanFrame::id)
      .def_readwrite("extended", &CanFrame::extended)
      .def_readwrite("fd", &CanFrame::fd)
      .def_readwrite("bitrate_switch", &CanFrame::bitrate_switch)
      .def_readwrite("error_state", &CanFrame::error_state)
      .def_readwrite("remote", &CanFrame::remote)
      .def_readwrite("error", &CanFrame::error)
      .def_readwrite("timestamp_s", &CanFrame::timestamp_s)
      .def_property_readonly("length", [](const CanFrame& f) { return f.length; })
      .def_property(
          "data", [](const CanFrame& f) { return py::bytes(reinterpret_cast<const char*>(f.data.data()), f.length); },
          [](CanFrame& f, const py::bytes& b) {
            const std::string d = b;
            if (d.size() > (f.fd ? kCanFdMaxLength : kCanMaxLength)) throw InvalidArgument("CanFrame.data: too many bytes");
            f.length = static_cast<std::uint8_t>(d.size());
            std::copy(d.begin(), d.end(), f.data.begin());
          })
      .def("valid", &CanFrame::valid)
      .def("same_content", &CanFrame::sameContent, py::arg("other"))
      .def("__eq__", &CanFrame::sameContent)
      .def("__repr__", [](const CanFrame& f) {
        if (!f.valid()) return std::string("CanFrame(<invalid>)");
        return "CanFrame(" + formatCandumpLine(f, "-").substr(20) + ")";
      });

  py::enum_<CanBusState>(m, "CanBusState")
      .value("ERROR_ACTIVE", CanBusState::ErrorActive)
      .value("ERROR_WARNING", CanBusState::ErrorWarning)
      .value("ERROR_PASSIVE", CanBusState::ErrorPassive)
      .value("BUS_OFF", CanBusState::BusOff);
  py::enum_<CanIoStatus>(m, "CanIoStatus")
      .value("OK", CanIoStatus::Ok)
      .value("TIMEOUT", CanIoStatus::Timeout)
      .value("BUS_OFF", CanIoStatus::BusOff)
      .value("CLOSED", CanIoStatus::Closed)
      .value("INVALID_FRAME", CanIoStatus::InvalidFrame)
      .value("ERROR", CanIoStatus::Error);

  py::class_<CanFilter>(m, "CanFilter", "Receive filter: passes when (frame.id & mask) == (id & mask).")
      .def(py::init([](std::uint32_t id, std::uint32_t mask, bool invert) { return CanFilter{id, mask, false, false, invert}; }),
           py::arg("id"), py::arg("mask") = kCanStandardIdMask, py::arg("invert") = false)
      .def_static("exact", &CanFilter::exact, py::arg("id"), py::arg("extended") = false)
      .def("matches", &CanFilter::matches, py::arg("frame"));

  py::class_<CanBus, std::shared_ptr<CanBus>>(m, "CanBus", "A CAN bus: send, receive with timeout, filters, error state.")
      .def("send", &CanBus::send, py::arg("frame"))
      .def("receive", [](CanBus& b, double timeout_s) -> py::object {
        CanFrame f;
        CanIoStatus st;
        {
          py::gil_scoped_release release;
          st = b.receive(f, timeout_s);
        }
        if (st == CanIoStatus::Ok) return py::cast(f);
        return py::none();
      }, py::arg("timeout_s") = 0.0, "The next frame, or None after the timeout.")
      .def("set_filters", &CanBus::setFilters, py::arg("filters"))
      .def("receive_error_frames", &CanBus::receiveErrorFrames, py::arg("enabled"))
      .def_property_readonly("bus_state", &CanBus::busState)
      .def("recover", &CanBus::recover)
      .def("statistics", [](const CanBus& b) {
        const CanBusStatistics s = b.statistics();
        py::dict d;
        d["frames_sent"] = s.frames_sent;
        d["frames_received"] = s.frames_received;
        d["error_frames"] = s.error_frames;
        d["frames_dropped"] = s.frames_dropped;
        d["tx_error_counter"] = s.tx_error_counter;
        d["rx_error_counter"] = s.rx_error_counter;
        return d;
      })
      .def("now", &CanBus::now)
      .def_property_readonly("name", &CanBus::name);

  py::class_<VirtualCanBusConfig> vcfg(m, "VirtualCanBusConfig");
  vcfg.def(py::init<>())
      .def_readwrite("latency_s", &VirtualCanBusConfig::latency_s)
      .def_readwrite("latency_jitter_s", &VirtualCanBusConfig::latency_jitter_s)
      .def_readwrite("loss_probability", &VirtualCanBusConfig::loss_probability)
      .def_readwrite("corruption_probability", &VirtualCanBusConfig::corruption_probability)
      .def_readwrite("seed", &VirtualCanBusConfig::seed)
      .def_readwrite("queue_capacity", &VirtualCanBusConfig::queue_capacity)
      .def_readwrite("manual_clock", &VirtualCanBusConfig::manual_clock);
  addConfigYaml(vcfg);

  py::class_<VirtualCanNode, CanBus, std::shared_ptr<VirtualCanNode>>(m, "VirtualCanNode")
      .def("inject_bus_state", &VirtualCanNode::injectBusState, py::arg("state"))
      .def("set_recoverable", &VirtualCanNode::setRecoverable, py::arg("recoverable"))
      .def_property_readonly("pending", &VirtualCanNode::pending)
      .def("close", &VirtualCanNode::close);

  py::class_<VirtualCanBus, std::shared_ptr<VirtualCanBus>>(m, "VirtualCanBus",
                                                              "In-process CAN bus with seeded latency/loss/corruption injection.")
      .def(py::init([](const VirtualCanBusConfig& c) { return VirtualCanBus::create(c); }), py::arg("config") = VirtualCanBusConfig{})
      .def("create_node", &VirtualCanBus::createNode, py::arg("name"), py::arg("receive_own") = false)
      .def("now", &VirtualCanBus::now)
      .def("set_time", &VirtualCanBus::setTime, py::arg("time_s"))
      .def("advance_time", &VirtualCanBus::advanceTime, py::arg("dt_s"))
      .def("set_faults", &VirtualCanBus::setFaults, py::arg("latency_s"), py::arg("loss_probability"),
           py::arg("corruption_probability"))
      .def_property_readonly("frames_on_bus", &VirtualCanBus::framesOnBus);

  py::class_<SocketCanBusConfig> scfg(m, "SocketCanBusConfig");
  scfg.def(py::init<>())
      .def_readwrite("interface", &SocketCanBusConfig::interface)
      .def_readwrite("fd_frames", &SocketCanBusConfig::fd_frames)
      .def_readwrite("receive_own_messages", &SocketCanBusConfig::receive_own_messages)
      .def_readwrite("loopback", &SocketCanBusConfig::loopback)
      .def_readwrite("send_timeout_s", &SocketCanBusConfig::send_timeout_s)
      .def_readwrite("receive_buffer_bytes", &SocketCanBusConfig::receive_buffer_bytes);
  addConfigYaml(scfg);
  py::class_<SocketCanBus, CanBus, std::shared_ptr<SocketCanBus>>(m, "SocketCanBus", "Linux SocketCAN raw socket.")
      .def(py::init([](const SocketCanBusConfig& c) { return std::make_shared<SocketCanBus>(c); }), py::arg("config"))
      .def(py::init([](const std::string& ifname) {
             SocketCanBusConfig c;
             c.interface = ifname;
             return std::make_shared<SocketCanBus>(c);
           }), py::arg("interface"))
      .def_static("available", &SocketCanBus::available);

  // Logs.
  py::class_<CandumpRecord>(m, "CandumpRecord")
      .def(py::init([](const CanFrame& f, const std::string& i) { return CandumpRecord{f, i}; }), py::arg("frame"),
           py::arg("interface") = "can0")
      .def_readwrite("frame", &CandumpRecord::frame)
      .def_readwrite("interface", &CandumpRecord::interface);
  m.def("read_candump_log", &readCandumpLog, py::arg("path"), "Reads a candump -l log (OSError names file, offset, line).");
  m.def("write_candump_log", &writeCandumpLog, py::arg("path"), py::arg("records"));
  m.def("format_candump_line", py::overload_cast<const CanFrame&, const std::string&>(&formatCandumpLine), py::arg("frame"),
        py::arg("interface"));
  m.def("parse_candump_line", [](const std::string& line) {
    CandumpRecord r;
    std::string err;
    if (!parseCandumpLine(line, r, &err)) throw InvalidArgument("candump line '" + line + "': " + err);
    return r;
  }, py::arg("line"));
  py::class_<CandumpLogWriter>(m, "CandumpLogWriter")
      .def(py::init<const std::string&, const std::string&>(), py::arg("path"), py::arg("interface") = "can0")
      .def("write", [](CandumpLogWriter& w, const CanFrame& f) { return w.write(f); }, py::arg("frame"))
      .def("flush", &CandumpLogWriter::flush)
      .def("close", &CandumpLogWriter::close)
      .def_property_readonly("frames_written", &CandumpLogWriter::framesWritten)
      .def("__enter__", [](CandumpLogWriter& w) -> CandumpLogWriter& { return w; }, py::return_value_policy::reference)
      .def("__exit__", [](CandumpLogWriter& w, py::args) { w.close(); });
  m.def("replay_candump_log", [](const std::vector<CandumpRecord>& r, CanBus& bus, bool real_time, double speed,
                                 const std::string& iface) {
    ReplayResult res;
    {
      py::gil_scoped_release release;
      res = replayCandumpLog(r, bus, real_time, speed, iface);
    }
    return py::make_tuple(res.frames_sent, res.frames_failed);
  }, py::arg("records"), py::arg("bus"), py::arg("real_time") = false, py::arg("speed") = 1.0, py::arg("interface") = "",
        "Sends the records on the bus; returns (frames_sent, frames_failed).");

  // DBC.
  py::enum_<ByteOrder>(m, "ByteOrder").value("LITTLE_ENDIAN", ByteOrder::LittleEndian).value("BIG_ENDIAN", ByteOrder::BigEndian);
  py::class_<DbcSignal>(m, "DbcSignal")
      .def_readonly("name", &DbcSignal::name)
      .def_readonly("start_bit", &DbcSignal::start_bit)
      .def_readonly("length", &DbcSignal::length)
      .def_readonly("byte_order", &DbcSignal::byte_order)
      .def_readonly("is_signed", &DbcSignal::is_signed)
      .def_readonly("factor", &DbcSignal::factor)
      .def_readonly("offset", &DbcSignal::offset)
      .def_readonly("minimum", &DbcSignal::minimum)
      .def_readonly("maximum", &DbcSignal::maximum)
      .def_readonly("unit", &DbcSignal::unit)
      .def_readonly("receivers", &DbcSignal::receivers)
      .def_readonly("values", &DbcSignal::values)
      .def_readonly("comment", &DbcSignal::comment)
      .def_property_readonly("multiplexer", [](const DbcSignal& s) -> py::object {
        if (s.mux == MuxRole::Multiplexor) return py::str("M");
        if (s.mux == MuxRole::Multiplexed) return py::int_(s.mux_value);
        return py::none();
      }, "\"M\" for the multiplexor, the selecting value for a multiplexed signal, else None.");
  py::class_<DbcMessage>(m, "DbcMessage")
      .def_readonly("id", &DbcMessage::id)
      .def_readonly("extended", &DbcMessage::extended)
      .def_readonly("name", &DbcMessage::name)
      .def_readonly("length", &DbcMessage::length)
      .def_readonly("transmitter", &DbcMessage::transmitter)
      .def_readonly("signals", &DbcMessage::signals)
      .def_readonly("comment", &DbcMessage::comment)
      .def_readonly("cycle_time_s", &DbcMessage::cycle_time_s)
      .def_readonly("attributes", &DbcMessage::attributes)
      .def("signal", &DbcMessage::signal, py::arg("name"), py::return_value_policy::reference_internal);
  py::class_<DecodedMessage>(m, "DecodedMessage")
      .def_property_readonly("name", [](const DecodedMessage& d) { return d.message->name; }, "The message name.")
      .def_property_readonly("id", [](const DecodedMessage& d) { return d.message->id; },
                             "The message identifier (without the extended flag).")
      .def_property_readonly("signals", [](const DecodedMessage& d) {
        py::dict out;
        for (const auto& s : d.signals) out[py::str(s.name)] = s.value;
        return out;
      }, "Physical values by signal name.")
      .def_property_readonly("raw", [](const DecodedMessage& d) {
        py::dict out;
        for (const auto& s : d.signals) out[py::str(s.name)] = s.raw;
        return out;
      }, "Raw values (sign applied) by signal name.")
      .def_property_readonly("labels", [](const DecodedMessage& d) {
        py::dict out;
        for (const auto& s : d.signals)
          if (!s.label.empty()) out[py::str(s.name)] = s.label;
        return out;
      }, "VAL_ labels of the signals that have one.")
      .def_property_readonly("units", [](const DecodedMessage& d) {
        py::dict out;
        for (const auto& s : d.signals) out[py::str(s.name)] = s.unit;
        return out;
      }, "Physical units by signal name.")
      .def("__getitem__", [](const DecodedMessage& d, const std::string& n) {
        const DecodedSignal* s = d.find(n);
        if (!s) throw py::key_error(n);
        return s->value;
      });
  py::class_<DbcDatabase>(m, "DbcDatabase", "A DBC file: messages, signals, value tables; encode and decode frames.")
      .def_static("load", &DbcDatabase::load, py::arg("path"))
      .def_static("parse", &DbcDatabase::parse, py::arg("text"), py::arg("source") = "<dbc>")
      .def_property_readonly("messages", &DbcDatabase::messages, py::return_value_policy::reference_internal)
      .def_property_readonly("nodes", &DbcDatabase::nodes)
      .def_property_readonly("version", &DbcDatabase::version)
      .def("message", &DbcDatabase::message, py::arg("id"), py::arg("extended") = false,
           py::return_value_policy::reference_internal)
      .def("message_by_name", &DbcDatabase::messageByName, py::arg("name"), py::return_value_policy::reference_internal)
      .def("decode", &DbcDatabase::decode, py::arg("frame"), py::keep_alive<0, 1>())
      .def("encode", &DbcDatabase::encode, py::arg("message"), py::arg("values") = std::map<std::string, double>{});

  // HEAP protocol.
  m.def("crc8_sae_j1850", [](const py::bytes& b) {
    const std::string s = b;
    return crc8SaeJ1850(reinterpret_cast<const std::uint8_t*>(s.data()), s.size());
  }, py::arg("data"));
  m.def("seal_heap_frame", [](const DbcMessage& msg, CanFrame f, int counter) {
    if (!sealHeapFrame(msg, f, static_cast<std::uint8_t>(counter & 0xF)))
      throw InvalidArgument("message " + msg.name + " has no Counter / byte-aligned Checksum signal");
    return f;
  }, py::arg("message"), py::arg("frame"), py::arg("counter"), "The frame with counter and checksum written.");
  m.def("check_heap_frame", &checkHeapFrame, py::arg("message"), py::arg("frame"));
  m.def("heap_dbc_text", &heapDbcText, "The text of config/can/heap.dbc, compiled into the library.");
  m.def("default_heap_dbc_path", &defaultHeapDbcPath);
  m.def("load_heap_dbc", &loadHeapDbc);

  py::class_<HeapCanLimits> lim(m, "HeapCanLimits");
  lim.def(py::init<>())
      .def_readwrite("max_steering_rad", &HeapCanLimits::max_steering_rad)
      .def_readwrite("max_wheel_speed_mps", &HeapCanLimits::max_wheel_speed_mps)
      .def_readwrite("max_flexion_force_n", &HeapCanLimits::max_flexion_force_n)
      .def_readwrite("max_cabin_yaw_rate_radps", &HeapCanLimits::max_cabin_yaw_rate_radps)
      .def_readwrite("max_boom_rate_radps", &HeapCanLimits::max_boom_rate_radps)
      .def_readwrite("max_dipper_rate_radps", &HeapCanLimits::max_dipper_rate_radps)
      .def_readwrite("max_telescope_rate_mps", &HeapCanLimits::max_telescope_rate_mps)
      .def_readwrite("max_gripper_rate_radps", &HeapCanLimits::max_gripper_rate_radps)
      .def_static("from_kinematics", &HeapCanLimits::fromKinematics, py::arg("kinematics"),
                  "The limits of a machine description (steering, speed, flexion force, slewing rate, "
                  "the fastest rate of each arm cylinder), capped to what the DBC signals carry.");
  addConfigYaml(lim);
  py::class_<HeapCanMachineConfig> mcfg(m, "HeapCanMachineConfig");
  mcfg.def(py::init<>())
      .def_readwrite("control_period_s", &HeapCanMachineConfig::control_period_s)
      .def_readwrite("stale_timeout_s", &HeapCanMachineConfig::stale_timeout_s)
      .def_readwrite("stale_cycles", &HeapCanMachineConfig::stale_cycles)
      .def_readwrite("heartbeat_timeout_s", &HeapCanMachineConfig::heartbeat_timeout_s)
      .def_readwrite("max_frame_age_s", &HeapCanMachineConfig::max_frame_age_s)
      .def_readwrite("command_timeout_s", &HeapCanMachineConfig::command_timeout_s)
      .def_readwrite("fault_hold_s", &HeapCanMachineConfig::fault_hold_s)
      .def_readwrite("recovery_hold_s", &HeapCanMachineConfig::recovery_hold_s)
      .def_readwrite("bus_off_retry_s", &HeapCanMachineConfig::bus_off_retry_s)
      .def_readwrite("heartbeat_period_s", &HeapCanMachineConfig::heartbeat_period_s)
      .def_readwrite("limits", &HeapCanMachineConfig::limits);
  addConfigYaml(mcfg);

  py::class_<HeapCanMachine, machine::Machine>(
      m, "HeapCanMachine",
      "sylva's Machine interface over the HEAP CAN bus (state, command, advance, operator_stop inherited from "
      "sylva.machine.Machine).")
      .def(py::init<std::shared_ptr<CanBus>, const DbcDatabase&, const HeapCanMachineConfig&>(), py::arg("bus"),
           py::arg("dbc"), py::arg("config") = HeapCanMachineConfig{},
           py::keep_alive<1, 3>())  // the bus loop points into the DBC
      .def("cycle", &HeapCanMachine::cycle)
      .def("diagnostics", [](const HeapCanMachine& mm) { return diagnosticsToDict(mm.diagnostics()); })
      .def("set_recorder", &HeapCanMachine::setRecorder, py::arg("writer"), py::keep_alive<1, 2>());

  py::class_<HeapControllerNodeConfig> ccfg(m, "HeapControllerNodeConfig");
  ccfg.def(py::init<>())
      .def_readwrite("autonomy_enabled", &HeapControllerNodeConfig::autonomy_enabled)
      .def_readwrite("command_timeout_s", &HeapControllerNodeConfig::command_timeout_s)
      .def_readwrite("heartbeat_timeout_s", &HeapControllerNodeConfig::heartbeat_timeout_s)
      .def_readwrite("heartbeat_period_s", &HeapControllerNodeConfig::heartbeat_period_s);
  addConfigYaml(ccfg);
  py::class_<HeapControllerNode>(m, "HeapControllerNode", "Simulated HEAP controller (kinematic plant) on a CanBus.")
      .def(py::init([](std::shared_ptr<CanBus> bus, const DbcDatabase& db, const HeapControllerNodeConfig& c) {
             return std::make_unique<HeapControllerNode>(std::move(bus), db, nullptr, c);
           }), py::arg("bus"), py::arg("dbc"), py::arg("config") = HeapControllerNodeConfig{},
           py::keep_alive<1, 3>())  // the node points into the DBC
      .def("step", &HeapControllerNode::step, py::arg("now_s"), py::arg("dt_s"))
      .def("start", &HeapControllerNode::start, py::arg("period_s") = 0.01, py::arg("realtime_priority") = 0)
      .def("stop", [](HeapControllerNode& n) {
        py::gil_scoped_release release;
        n.stop();
      })
      .def("set_send_state", &HeapControllerNode::setSendState, py::arg("enabled"))
      .def("set_send_heartbeat", &HeapControllerNode::setSendHeartbeat, py::arg("enabled"))
      .def("set_operator_stop", &HeapControllerNode::setOperatorStop, py::arg("engaged"))
      .def("set_autonomy_enabled", &HeapControllerNode::setAutonomyEnabled, py::arg("enabled"))
      .def("plant_state", [](const HeapControllerNode& n) { return sylva::bindings::machineStateToDict(n.plantState()); })
      .def_property_readonly("mode", [](const HeapControllerNode& n) { return static_cast<int>(n.mode()); });
}
