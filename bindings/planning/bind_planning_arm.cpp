// Python bindings of the arm planner (sylva::planning::ArmPlanner, paper Sec. 8.3): a part
// registered after bind_planning (see bindings/CMakeLists.txt).
#include <cmath>
#include <limits>
#include <optional>

#include "bind_common.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/arm_planner.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::planning;

void bind_planning_arm(py::module_& m) {
  py::enum_<ArmStage>(m, "ArmStage")
      .value("RETRACT", ArmStage::Retract)
      .value("TURN", ArmStage::Turn)
      .value("EXTEND", ArmStage::Extend);
  py::enum_<ArmPlanStatus>(m, "ArmPlanStatus")
      .value("OK", ArmPlanStatus::Ok)
      .value("OUT_OF_REACH", ArmPlanStatus::OutOfReach)
      .value("JOINT_LIMIT", ArmPlanStatus::JointLimit)
      .value("TRUNK_TOO_THICK", ArmPlanStatus::TrunkTooThick)
      .value("COLLISION", ArmPlanStatus::Collision);

  py::class_<ArmTrajectorySample>(m, "ArmTrajectorySample",
                                  "Joint positions/velocities [cabin yaw, boom, dipper, telescope, gripper yaw].")
      .def_readonly("time_s", &ArmTrajectorySample::time_s)
      .def_readonly("position", &ArmTrajectorySample::position)
      .def_readonly("velocity", &ArmTrajectorySample::velocity)
      .def_readonly("stage", &ArmTrajectorySample::stage);

  py::class_<ArmTrajectory>(m, "ArmTrajectory", "Cubic Hermite joint trajectory of the grab manoeuvre.")
      .def(py::init<>())
      .def(py::init([](std::vector<double> t, std::vector<ArmVector> p, std::vector<ArmVector> v, std::vector<ArmStage> s) {
             return ArmTrajectory(std::move(t), std::move(p), std::move(v), std::move(s));
           }),
           py::arg("times_s"), py::arg("positions"), py::arg("velocities"), py::arg("stages"))
      .def("empty", &ArmTrajectory::empty)
      .def("duration", &ArmTrajectory::duration)
      .def("sample", &ArmTrajectory::sample, py::arg("t_s"))
      .def("stage_start", &ArmTrajectory::stageStart, py::arg("stage"))
      .def("stage_duration", &ArmTrajectory::stageDuration, py::arg("stage"))
      .def_property_readonly("knot_times", &ArmTrajectory::knotTimes)
      .def_property_readonly("knot_positions", &ArmTrajectory::knotPositions)
      .def("final_position", &ArmTrajectory::finalPosition)
      .def("sample_array",
           [](const ArmTrajectory& t, double dt_s) {
             require(dt_s > 0.0, "ArmTrajectory.sample_array: dt_s must be > 0");
             const auto n = static_cast<Eigen::Index>(std::floor(t.duration() / dt_s)) + 1;
             Eigen::MatrixXd a(n, 12);
             for (Eigen::Index i = 0; i < n; ++i) {
               const auto s = t.sample(static_cast<double>(i) * dt_s);
               a(i, 0) = s.time_s;
               a.block<1, 5>(i, 1) = s.position.transpose();
               a.block<1, 5>(i, 6) = s.velocity.transpose();
               a(i, 11) = static_cast<double>(s.stage);
             }
             return a;
           },
           py::arg("dt_s") = 0.05, "(N, 12): time, 5 positions, 5 velocities, stage.");

  py::class_<ArmPlannerConfig> cfg(m, "ArmPlannerConfig", "Grab manoeuvre planning settings.");
  cfg.def(py::init<>())
      .def_readwrite("linear_speed_mps", &ArmPlannerConfig::linear_speed_mps)
      .def_readwrite("angular_speed_radps", &ArmPlannerConfig::angular_speed_radps)
      .def_readwrite("approach_speed_mps", &ArmPlannerConfig::approach_speed_mps)
      .def_readwrite("waypoint_spacing_m", &ArmPlannerConfig::waypoint_spacing_m)
      .def_readwrite("retract_boom_rad", &ArmPlannerConfig::retract_boom_rad)
      .def_readwrite("retract_dipper_rad", &ArmPlannerConfig::retract_dipper_rad)
      .def_readwrite("retract_telescope_m", &ArmPlannerConfig::retract_telescope_m)
      .def_readwrite("retract_tolerance", &ArmPlannerConfig::retract_tolerance)
      .def_readwrite("grasp_height_m", &ArmPlannerConfig::grasp_height_m)
      .def_readwrite("grasp_height_max_m", &ArmPlannerConfig::grasp_height_max_m)
      .def_readwrite("approach_clearance_m", &ArmPlannerConfig::approach_clearance_m)
      .def_readwrite("max_trunk_radius_m", &ArmPlannerConfig::max_trunk_radius_m)
      .def_readwrite("reach_tolerance_m", &ArmPlannerConfig::reach_tolerance_m)
      .def_readwrite("preferred_telescope_m", &ArmPlannerConfig::preferred_telescope_m)
      .def_readwrite("limit_fraction", &ArmPlannerConfig::limit_fraction)
      .def_readwrite("cabin_accel_max_radps2", &ArmPlannerConfig::cabin_accel_max_radps2)
      .def_readwrite("arm_accel_max", &ArmPlannerConfig::arm_accel_max)
      .def_readwrite("gripper_yaw_rate_max_radps", &ArmPlannerConfig::gripper_yaw_rate_max_radps)
      .def_readwrite("gripper_zone_m", &ArmPlannerConfig::gripper_zone_m)
      .def_readwrite("stem_clearance_m", &ArmPlannerConfig::stem_clearance_m)
      .def_readwrite("tipping_margin_rad", &ArmPlannerConfig::tipping_margin_rad);
  sylva::bindings::addConfigYaml(cfg);

  py::class_<ArmPlanResult>(m, "ArmPlanResult")
      .def_readonly("status", &ArmPlanResult::status)
      .def_readonly("trajectory", &ArmPlanResult::trajectory)
      .def_readonly("reason", &ArmPlanResult::reason)
      .def_readonly("grasp_pose", &ArmPlanResult::grasp_pose)
      .def_readonly("grasp_height_m", &ArmPlanResult::grasp_height_m)
      .def_readonly("grasp_offset_m", &ArmPlanResult::grasp_offset_m)
      .def_readonly("waypoints", &ArmPlanResult::waypoints)
      .def_readonly("stem_clearance_m", &ArmPlanResult::stem_clearance_m)
      .def_readonly("cabin_turn_rad", &ArmPlanResult::cabin_turn_rad)
      .def("ok", &ArmPlanResult::ok)
      .def_property_readonly(
          "status_name", [](const ArmPlanResult& r) { return std::string(armPlanStatusName(r.status)); },
          "The status as text: \"ok\", \"out_of_reach\", \"joint_limit\", \"trunk_too_thick\" or \"collision\".");

  py::class_<ArmPlanner>(m, "ArmPlanner", "Three-stage grab manoeuvre: retract, turn the cabin, extend.")
      .def(py::init<const machine::HeapKinematics&, const ArmPlannerConfig&>(),
           py::arg("kinematics") = machine::HeapKinematics{}, py::arg("config") = ArmPlannerConfig{})
      .def_property_readonly("config", &ArmPlanner::config)
      .def(
          "plan",
          [](const ArmPlanner& p, double cabin_yaw_rad, const machine::ArmJoints& current,
             const Eigen::Vector3d& trunk_base_in_base, double trunk_radius_m,
             std::shared_ptr<GrabManoeuvreChecker> checker, const Pose2& base_in_map,
             const Eigen::Vector3d& stem_axis_in_base, std::optional<Pose3> base_pose_in_map, double clearance_m,
             double target_radius_m) {
            ArmPlanObstacles obs{checker.get(), base_in_map, base_pose_in_map, clearance_m, target_radius_m};
            return p.plan(cabin_yaw_rad, current, trunk_base_in_base, trunk_radius_m, obs, stem_axis_in_base);
          },
          py::arg("cabin_yaw_rad"), py::arg("current"), py::arg("trunk_base_in_base"), py::arg("trunk_radius_m"),
          py::arg("checker") = nullptr, py::arg("base_in_map") = Pose2{},
          py::arg("stem_axis_in_base") = Eigen::Vector3d(Eigen::Vector3d::UnitZ()),
          py::arg("base_pose_in_map") = std::nullopt, py::arg("clearance_m") = 0.0,
          py::arg("target_radius_m") = std::numeric_limits<double>::quiet_NaN(),
          "Plans the grab; `checker` (GrabManoeuvreChecker in the map frame) + `base_in_map` add the FCL check "
          "(the cabin's turn on the arm's links at `base_pose_in_map`, a Pose3, or level at base_in_map; grown by "
          "`clearance_m`; the target matched with `target_radius_m`; taken the way round that is free), "
          "`stem_axis_in_base`: the stem's lean (the grasp on that axis, the arm behind the gripper kept off it).")
      .def("stem_clearance", &ArmPlanner::stemClearance, py::arg("cabin_yaw_rad"), py::arg("joints"),
           py::arg("stem_point_in_base"), py::arg("stem_axis_in_base"), py::arg("trunk_radius_m"),
           "Distance (m) of the arm's axis behind the gripper zone from the stem's surface.")
      .def("limit_ratio", &ArmPlanner::limitRatio, py::arg("trajectory"), py::arg("dt_s") = 0.01);
}
