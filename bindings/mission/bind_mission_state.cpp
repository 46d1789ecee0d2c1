// Python bindings of the state estimator (sylva.mission.StateEstimator, EstimatingMachine).
// Registered automatically after bind_mission().
#include "bind_common.hpp"
#include "sylva/mission/state_estimator.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::mission;

namespace {

py::dict estimateToDict(const EstimatedState& e) {
  py::dict d;
  d["time_s"] = e.time_s;
  d["pose"] = e.base_pose.toPose2();
  d["position"] = e.base_pose.translation;
  d["rpy"] = e.base_pose.rpy();
  d["covariance"] = e.covariance;
  d["position_sigma_m"] = e.positionSigmaM();
  d["forward_speed_mps"] = e.forward_speed_mps;
  d["yaw_rate_radps"] = e.yaw_rate_radps;
  d["cabin_yaw_rad"] = e.cabin_yaw_rad;
  d["sensor_position"] = e.sensor_pose.translation;
  py::dict arm;
  arm["boom_rad"] = e.arm.boom_rad;
  arm["dipper_rad"] = e.arm.dipper_rad;
  arm["telescope_m"] = e.arm.telescope_m;
  arm["gripper_yaw_rad"] = e.arm.gripper_yaw_rad;
  arm["gripper_opening"] = e.arm.gripper_opening;
  arm["gripper_holding"] = e.arm.gripper_holding;
  d["arm"] = arm;
  py::list legs;
  for (const auto& l : e.legs) {
    py::dict ld;
    ld["flexion_rad"] = l.flexion_rad;
    ld["steering_rad"] = l.steering_rad;
    ld["wheel_speed_radps"] = l.wheel_speed_radps;
    legs.append(ld);
  }
  d["legs"] = legs;
  d["localization"] = std::string(toString(e.localization));
  d["last_fix_s"] = e.last_fix_s;
  d["consecutive_rejections"] = e.consecutive_rejections;
  d["fixes_accepted"] = e.fixes_accepted;
  d["fixes_rejected"] = e.fixes_rejected;
  return d;
}

}  // namespace

void bind_mission_state(py::module_& m) {
  py::class_<StateEstimatorConfig> cfg(m, "StateEstimatorConfig",
                                       "Fusion of localization fixes, odometry, IMU roll/pitch and joints.");
  cfg.def(py::init<>())
      .def_readwrite("sensor_in_cabin", &StateEstimatorConfig::sensor_in_cabin)
      .def_readwrite("fix_position_sigma_m", &StateEstimatorConfig::fix_position_sigma_m)
      .def_readwrite("fix_yaw_sigma_rad", &StateEstimatorConfig::fix_yaw_sigma_rad)
      .def_readwrite("odometry_position_sigma_m_per_sqrt_s", &StateEstimatorConfig::odometry_position_sigma_m_per_sqrt_s)
      .def_readwrite("odometry_position_sigma_per_speed", &StateEstimatorConfig::odometry_position_sigma_per_speed)
      .def_readwrite("odometry_yaw_sigma_rad_per_sqrt_s", &StateEstimatorConfig::odometry_yaw_sigma_rad_per_sqrt_s)
      .def_readwrite("gate_chi2", &StateEstimatorConfig::gate_chi2)
      .def_readwrite("max_consecutive_rejections", &StateEstimatorConfig::max_consecutive_rejections)
      .def_readwrite("degraded_after_s", &StateEstimatorConfig::degraded_after_s)
      .def_readwrite("lost_after_s", &StateEstimatorConfig::lost_after_s)
      .def_readwrite("history_s", &StateEstimatorConfig::history_s)
      .def_readwrite("tilt_offset_gain", &StateEstimatorConfig::tilt_offset_gain)
      .def_readwrite("height_gain", &StateEstimatorConfig::height_gain)
      .def_readwrite("use_machine_pose_as_fix", &StateEstimatorConfig::use_machine_pose_as_fix)
      .def_readwrite("machine_fix_period_s", &StateEstimatorConfig::machine_fix_period_s);
  sylva::bindings::addConfigYaml(cfg);

  py::enum_<LocalizationStatus>(m, "LocalizationStatus")
      .value("UNINITIALIZED", LocalizationStatus::Uninitialized)
      .value("OK", LocalizationStatus::Ok)
      .value("DEGRADED", LocalizationStatus::Degraded)
      .value("LOST", LocalizationStatus::Lost);
  py::enum_<FixFrame>(m, "FixFrame").value("BASE", FixFrame::Base).value("SENSOR_MODULE", FixFrame::SensorModule);
  py::enum_<FixStatus>(m, "FixStatus")
      .value("ACCEPTED", FixStatus::Accepted)
      .value("INITIALIZED", FixStatus::Initialized)
      .value("REJECTED_JUMP", FixStatus::RejectedJump)
      .value("REJECTED_STALE", FixStatus::RejectedStale)
      .value("REJECTED_INVALID", FixStatus::RejectedInvalid);
  py::class_<FixResult>(m, "FixResult")
      .def_readonly("status", &FixResult::status)
      .def_readonly("mahalanobis2", &FixResult::mahalanobis2)
      .def_readonly("innovation", &FixResult::innovation);

  py::class_<StateEstimator>(m, "StateEstimator",
                             "EKF on (x, y, yaw) with odometry and delayed localization fixes, IMU roll/pitch, joints.")
      .def(py::init<StateEstimatorConfig>(), py::arg("config") = StateEstimatorConfig{})
      .def("reset", [](StateEstimator& e, const Pose2& pose, double z_m, double time_s) {
             e.reset(Pose3::fromPose2(pose, z_m), time_s);
           }, py::arg("pose"), py::arg("z_m") = 0.0, py::arg("time_s") = 0.0)
      .def("update", [](StateEstimator& e, const machine::Machine& mm) { return estimateToDict(e.update(mm.state())); },
           py::arg("machine"), "Reads the machine's state (odometry, IMU, joints, its pose as a fix); returns the estimate.")
      .def("add_fix",
           [](StateEstimator& e, double stamp_s, const Pose2& pose, double z_m, bool sensor_module, double sigma_m,
              const Eigen::Vector3d& unconstrained_direction) {
             LocalizationFix f;
             f.stamp_s = stamp_s;
             f.pose = Pose3::fromPose2(pose, z_m);
             f.frame = sensor_module ? FixFrame::SensorModule : FixFrame::Base;
             f.position_sigma_m = sigma_m;
             f.unconstrained_direction = unconstrained_direction;
             return e.addFix(f);
           },
           py::arg("stamp_s"), py::arg("pose"), py::arg("z_m") = 0.0, py::arg("sensor_module") = false,
           py::arg("sigma_m") = 0.0, py::arg("unconstrained_direction") = Eigen::Vector3d::Zero().eval(),
           "A localization fix (as LocalizationFix); unconstrained_direction (map frame, unit) makes it a partial fix "
           "that carries no information along that direction, zero a full fix.")
      .def("relocalize", &StateEstimator::relocalize)
      .def_property_readonly("estimate", [](const StateEstimator& e) { return estimateToDict(e.estimate()); })
      .def_property_readonly(
          "localization", [](const StateEstimator& e) { return e.estimate().localization; },
          "The localization's health (LocalizationStatus) of the current estimate.")
      .def_property_readonly("config", &StateEstimator::config);

  py::class_<ScanLocalizationConfig> slc(m, "ScanLocalizationConfig",
                                         "Scan-to-map localization fixes: sensor, period, IcpLocalizer settings.");
  slc.def(py::init<>())
      .def_readwrite("sensor", &ScanLocalizationConfig::sensor)
      .def_readwrite("period_s", &ScanLocalizationConfig::period_s)
      .def_readwrite("icp", &ScanLocalizationConfig::icp)
      .def_readwrite("relocalize_at_start", &ScanLocalizationConfig::relocalize_at_start)
      .def_readwrite("start_attempts", &ScanLocalizationConfig::start_attempts)
      .def_readwrite("relocalizer", &ScanLocalizationConfig::relocalizer);
  sylva::bindings::addConfigYaml(slc);

  auto define = [](auto& cls) {
    cls.def(py::init([](machine::Machine& inner, const StateEstimatorConfig& c, bool stop_when_lost) {
             // Non-owning: keep_alive below keeps the Python object of `inner` alive.
             return std::make_unique<EstimatingMachine>(std::shared_ptr<machine::Machine>(&inner, [](machine::Machine*) {}),
                                                        c, stop_when_lost);
           }),
           py::arg("machine"), py::arg("config") = StateEstimatorConfig{}, py::arg("stop_when_lost") = true,
           py::keep_alive<1, 2>())
        .def_property_readonly(
            "estimate", [](const EstimatingMachine& e) { return estimateToDict(e.estimator().estimate()); },
            "The estimator's current estimate as a dict (as StateEstimator.estimate).")
        .def_property_readonly(
            "localization", [](const EstimatingMachine& e) { return e.estimator().estimate().localization; },
            "The localization's health (LocalizationStatus).")
        .def_property_readonly("stopped_for_localization", &EstimatingMachine::stoppedForLocalization)
        .def(
            "relocalize", [](EstimatingMachine& e) { e.estimator().relocalize(); },
            "Accepts the next fix whatever the gate says (an operator confirmed the pose).")
        .def(
            "enable_scan_localization",
            [](EstimatingMachine& e, std::shared_ptr<localization::VoxelMap> map, const Pose3& initial_base_pose,
               const ScanLocalizationConfig& c) {
              e.setScanLocalization(std::make_shared<ScanLocalization>(std::move(map), c), initial_base_pose);
            },
            py::arg("prior_map"), py::arg("initial_base_pose"), py::arg("config") = ScanLocalizationConfig{},
            "Localize with the sensor module's scans against prior_map (sylva.localization.VoxelMap) instead of the "
            "machine's own pose; the estimator restarts at initial_base_pose (Pose3), the operator's pose, around which the "
            "first scans are re-localized (config.relocalize_at_start) before the machine may move.")
        .def_property_readonly("scan_localization_stats", [](const EstimatingMachine& e) -> py::object {
          const ScanLocalization* l = e.scanLocalization();
          if (l == nullptr) return py::none();
          py::dict d;
          d["scans"] = l->stats().scans;
          d["fixes_accepted"] = l->stats().fixes_accepted;
          d["fixes_rejected"] = l->stats().fixes_rejected;
          d["icp_not_ok"] = l->stats().icp_not_ok;
          d["partial_fixes"] = l->stats().partial_fixes;
          d["cpu_s"] = l->stats().cpu_s;
          const StartLocalization& st = l->start();
          py::dict start;
          start["localized"] = st.localized;
          start["failed"] = st.failed;
          start["attempts"] = st.attempts;
          start["offset_m"] = st.offset_m;
          start["offset_yaw_rad"] = st.offset_yaw_rad;
          start["time_s"] = st.time_s;
          start["message"] = st.message;
          d["start"] = start;
          return d;
        },
        "The scan localization's counts and cost (scans, fixes_accepted, fixes_rejected, icp_not_ok, partial_fixes "
        "(of fixes_accepted: scans that left one direction unconstrained), cpu_s) and "
        "how its first fix was found (start: localized, failed, attempts, offset_m, offset_yaw_rad, time_s, "
        "message); None when the machine's own pose is the fix.");
  };
  const char* doc =
      "A Machine forwarding to another whose state carries the estimated pose (and kFaultLocalizationLost when "
      "lost); stops the machine safely when the localization is lost.";
  if (py::detail::get_type_info(typeid(machine::Machine)) != nullptr) {
    py::class_<EstimatingMachine, machine::Machine> cls(m, "EstimatingMachine", doc);
    define(cls);
  } else {  // the Machine interface is not bound: the machine calls are bound here
    py::class_<EstimatingMachine> cls(m, "EstimatingMachine", doc);
    define(cls);
    cls.def("advance", &EstimatingMachine::advance);
  }
}
