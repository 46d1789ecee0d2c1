// Python bindings of sylva::mission::HarvestMission: the grab sequence as a behavior tree on
// a machine (sylva.sim.SimulatedMachine or sylva.hardware.HeapCanMachine).
#include "bind_common.hpp"
#include "sylva/mission/harvest_mission.hpp"
#include "sylva/sim/simulated_machine.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::mission;

namespace {

py::dict outcomeToDict(const TreeOutcome& o) {
  py::dict d;
  d["tree_id"] = o.tree_id;
  d["x_m"] = o.position_m.x();
  d["y_m"] = o.position_m.y();
  d["status"] = toString(o.status);
  d["reason"] = o.reason;
  d["detail"] = o.detail;
  d["machine_time_s"] = o.machine_time_s;
  d["compute_time_s"] = o.compute_time_s;
  d["compute_cpu_s"] = o.compute_cpu_s;
  d["machine_step_time_s"] = o.machine_step_time_s;
  d["sensor_time_s"] = o.sensor_time_s;
  d["plan_attempts"] = o.plan_attempts;
  d["drive_attempts"] = o.drive_attempts;
  d["arm_attempts"] = o.arm_attempts;
  d["detected"] = o.detected;
  d["grasp_target_m"] = py::make_tuple(o.grasp_target_m.x(), o.grasp_target_m.y());
  d["grasp_error_m"] = o.grasp_error_m;
  d["gripper_at_grasp"] = py::make_tuple(o.gripper_at_grasp.x, o.gripper_at_grasp.y, o.gripper_at_grasp.yaw_rad);
  d["gripper_at_grasp_m"] = py::make_tuple(o.gripper_at_grasp_m.x(), o.gripper_at_grasp_m.y(), o.gripper_at_grasp_m.z());
  return d;
}

py::dict plannedPathToDict(const PlannedPath& p) {
  py::dict d;
  d["tree_id"] = p.tree_id;
  d["attempt"] = p.attempt;
  d["time_s"] = p.time_s;
  d["start"] = py::make_tuple(p.start.x, p.start.y, p.start.yaw_rad);
  d["approach_pose"] = py::make_tuple(p.approach_pose.x, p.approach_pose.y, p.approach_pose.yaw_rad);
  d["candidates_yaw_rad"] = p.candidates_yaw_rad;
  std::size_t n = 0;
  for (const auto& s : p.path.segments) n += s.poses.size();
  Eigen::MatrixXd poses(static_cast<Eigen::Index>(n), 4);
  Eigen::Index r = 0;
  for (const auto& s : p.path.segments)
    for (const auto& q : s.poses) {
      poses.row(r++) << q.x, q.y, q.yaw_rad, s.direction == control::DriveDirection::Backward ? -1.0 : 1.0;
    }
  d["poses"] = poses;  // columns x, y, yaw, direction (+1 forward, -1 backward)
  return d;
}

/// The mission together with the Python objects it refers to (machine, callbacks), so they
/// live as long as the mission.
struct PyHarvestMission {
  py::object machine_ref;
  std::unique_ptr<HarvestMission> mission;
};

}  // namespace

void bind_mission_harvest(py::module_& m) {
  py::class_<ScanConfig> sc(m, "ScanConfig", "The stop-and-scan cabin sweep around the expected tree (paper Sec. 6).");
  sc.def(py::init<>())
      .def_readwrite("sensors", &ScanConfig::sensors)
      .def_readwrite("sweep_half_angle_rad", &ScanConfig::sweep_half_angle_rad)
      .def_readwrite("stations", &ScanConfig::stations)
      .def_readwrite("interleave_rad", &ScanConfig::interleave_rad)
      .def_readwrite("slew_gain_per_s", &ScanConfig::slew_gain_per_s)
      .def_readwrite("slew_tolerance_rad", &ScanConfig::slew_tolerance_rad)
      .def_readwrite("settle_s", &ScanConfig::settle_s)
      .def_readwrite("scans_per_station", &ScanConfig::scans_per_station)
      .def_readwrite("max_station_s", &ScanConfig::max_station_s)
      .def_readwrite("patch_half_size_m", &ScanConfig::patch_half_size_m)
      .def("sensor_list", &ScanConfig::sensorList);
  bindings::addConfigYaml(sc);

  py::class_<GrabConfig> gc(m, "GrabConfig", "What the mission adds to the arm planner and controller: release, manoeuvre check.");
  gc.def(py::init<>())
      .def_readwrite("gripper_open_s", &GrabConfig::gripper_open_s)
      .def_readwrite("release_after_grab", &GrabConfig::release_after_grab)
      .def_readwrite("check_manoeuvre", &GrabConfig::check_manoeuvre)
      .def_readwrite("diameter_tolerance_m", &GrabConfig::diameter_tolerance_m)
      .def_readwrite("diameter_tolerance_fraction", &GrabConfig::diameter_tolerance_fraction);
  bindings::addConfigYaml(gc);

  py::class_<HarvestMissionConfig> hc(m, "HarvestMissionConfig", "Everything the harvesting mission is tuned by.");
  hc.def(py::init<>())
      .def_readwrite("tree_file", &HarvestMissionConfig::tree_file)
      .def_readwrite("order", &HarvestMissionConfig::order)
      .def_readwrite("log_path", &HarvestMissionConfig::log_path)
      .def_readwrite("resume_log", &HarvestMissionConfig::resume_log)
      .def_readwrite("build_layers", &HarvestMissionConfig::build_layers)
      .def_readwrite("layers", &HarvestMissionConfig::layers)
      .def_readwrite("planner", &HarvestMissionConfig::planner)
      .def_readwrite("reach_occupancy", &HarvestMissionConfig::reach_occupancy)
      .def_readwrite("start_localization_timeout_s", &HarvestMissionConfig::start_localization_timeout_s)
      .def_readwrite("release_hold_max_s", &HarvestMissionConfig::release_hold_max_s)
      .def_readwrite("swing_clearance_m", &HarvestMissionConfig::swing_clearance_m)
      .def_readwrite("mission_planner", &HarvestMissionConfig::mission_planner)
      .def_readwrite("follower", &HarvestMissionConfig::follower)
      .def_readwrite("scan", &HarvestMissionConfig::scan)
      .def_readwrite("local_map", &HarvestMissionConfig::local_map)
      .def_readwrite("detector", &HarvestMissionConfig::detector)
      .def_readwrite("use_known_diameter", &HarvestMissionConfig::use_known_diameter)
      .def_readwrite("known_diameter_stem", &HarvestMissionConfig::known_diameter_stem)
      .def_readwrite("grab", &HarvestMissionConfig::grab)
      .def_readwrite("arm_planner", &HarvestMissionConfig::arm_planner)
      .def_readwrite("arm_controller", &HarvestMissionConfig::arm_controller)
      .def("harvest_planner", &HarvestMissionConfig::harvestPlanner,
           "The planning part (sylva.planning.HarvestPlannerConfig) the mission plans with.");
  bindings::addConfigYaml(hc);
  m.def("default_grab_sequence_yaml", &defaultGrabSequenceYaml, "The compiled-in default behavior tree (YAML).");

  py::enum_<MissionStatus>(m, "MissionStatus")
      .value("IDLE", MissionStatus::Idle)
      .value("RUNNING", MissionStatus::Running)
      .value("FINISHED", MissionStatus::Finished)
      .value("STOPPED", MissionStatus::Stopped)
      .value("FAILED", MissionStatus::Failed);

  py::class_<PyHarvestMission>(m, "HarvestMission",
                               "The grab sequence (paper Sec. 4) as a behavior tree on a Machine, one tree at a time.")
      .def(py::init([](py::object machine, const mapping::GridMap& prior_map, std::vector<TargetTree> trees,
                       const HarvestMissionConfig& config, py::object kinematics, py::object model) {
             auto& mach = machine.cast<machine::Machine&>();
             machine::HeapKinematicsConfig kc;
             if (!kinematics.is_none()) {
               kc = kinematics.cast<machine::HeapKinematicsConfig>();
             } else if (py::isinstance<sim::SimulatedMachine>(machine)) {
               kc = machine.cast<sim::SimulatedMachine&>().kinematics().config();
             }
             const machine::MachineModel mm = model.is_none() ? machine::MachineModel{} : model.cast<machine::MachineModel>();
             auto p = std::make_unique<PyHarvestMission>();
             p->machine_ref = machine;
             p->mission = std::make_unique<HarvestMission>(mach, machine::HeapKinematics(kc), mm, prior_map,
                                                           std::move(trees), config);
             return p;
           }),
           py::arg("machine"), py::arg("prior_map"), py::arg("trees"), py::arg("config") = HarvestMissionConfig{},
           py::arg("kinematics") = py::none(), py::arg("model") = py::none(),
           "machine: a sylva Machine (SimulatedMachine, HeapCanMachine); prior_map: GridMap with the planner's "
           "occupancy layer; trees: list of TargetTree in map coordinates. kinematics (HeapKinematicsConfig) "
           "defaults to the simulated machine's; model (MachineModel) to HEAP's.")
      .def("tick", [](PyHarvestMission& p) { return p.mission->tick(); }, "One control cycle.")
      .def("step_task", [](PyHarvestMission& p, double t) { return p.mission->stepTask(t); },
           py::arg("max_machine_time_s") = 3600.0, "Ticks until the next task finishes or the mission ends.")
      .def("run", [](PyHarvestMission& p, double t) { return p.mission->run(t); }, py::arg("max_machine_time_s") = 1.0e9,
           "Ticks until the mission ends (finished, stopped, failed) or the time is up.")
      .def("operator_stop", [](PyHarvestMission& p, bool engaged) { p.mission->operatorStop(engaged); },
           py::arg("engaged") = true)
      .def_property_readonly("operator_stop_engaged", [](const PyHarvestMission& p) { return p.mission->operatorStopEngaged(); })
      .def("subscribe",
           [](PyHarvestMission& p, py::function callback) {
             p.mission->subscribe([callback](const MissionEvent& e) {
               py::gil_scoped_acquire gil;
               callback(e);
             });
           },
           py::arg("callback"), "callback(MissionEvent) for every logged event.")
      .def("set_pose_source",
           [](PyHarvestMission& p, py::function source) {
             p.mission->setPoseSource([source](const machine::MachineState& s) {
               py::gil_scoped_acquire gil;
               py::object r = source(s.time_s, s.base_pose);
               return r.cast<Pose3>();
             });
           },
           py::arg("source"), "source(time_s, machine_pose: Pose3) -> Pose3: the base pose the mission uses.")
      .def_property_readonly("status", [](const PyHarvestMission& p) { return p.mission->status(); })
      .def("outcomes",
           [](const PyHarvestMission& p) {
             py::list l;
             for (const auto& o : p.mission->outcomes()) l.append(outcomeToDict(o));
             return l;
           },
           "Per tree: status (pending/grabbed/grabbed_blind/skipped), reason, timings, attempts, grasp error.")
      .def("current_tree",
           [](const PyHarvestMission& p) -> py::object {
             const TreeOutcome* t = p.mission->currentTree();
             return t == nullptr ? py::object(py::none()) : py::object(outcomeToDict(*t));
           })
      .def("events", [](const PyHarvestMission& p) { return p.mission->log().events(); }, "Every logged event so far.")
      .def("planned_paths",
           [](const PyHarvestMission& p) {
             py::list l;
             for (const auto& x : p.mission->plannedPaths()) l.append(plannedPathToDict(x));
             return l;
           },
           "Every path planned so far: dicts tree_id, attempt, time_s, start, approach_pose, candidates_yaw_rad (the "
           "heading its candidates were spaced from), poses (N x 4: x, y, yaw, direction).")
      .def("local_map", [](const PyHarvestMission& p) { return p.mission->localMap(); },
           "The current tree's local map (PointCloud, local frame; empty before its scan).")
      .def("local_map_pose",
           [](const PyHarvestMission& p) { return Pose3(p.mission->localMapPose()); },
           "Pose3 of the local map's frame in the map frame.")
      .def_property_readonly(
          "log_path", [](const PyHarvestMission& p) { return p.mission->log().path(); },
          "The JSON-lines log file the mission appends to; empty when the log is in memory only.")
      .def("describe", [](const PyHarvestMission& p) { return p.mission->behaviorTree().describe(); },
           "The behavior tree with the node statuses.")
      .def_property_readonly("machine_time_s", [](const PyHarvestMission& p) { return p.mission->machineTimeS(); })
      .def_property_readonly("config", [](const PyHarvestMission& p) { return p.mission->config(); })
      .def_static("task_types", &HarvestMission::taskTypes, "Leaf types a mission tree file may use.");
}
