// Python bindings of the harvesting mission's planning problem: the planning layers
// (add_planning_layers), HarvestPlanner, the start pose checks and the source / map frames.
#include <limits>

#include "bind_common.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/harvest_planner.hpp"
#include "sylva/planning/planning_layers.hpp"
#include "sylva/planning/source_frame.hpp"
#include "sylva/planning/start_pose.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::planning;

namespace {

std::vector<mapping::KnownStem> stemsFromArray(const Eigen::MatrixXd& stems, const char* what) {
  require(stems.rows() == 0 || stems.cols() == 3,
          std::string(what) + ": stems must be an (N, 3) array of x, y, diameter_m");
  std::vector<mapping::KnownStem> v(static_cast<std::size_t>(stems.rows()));
  for (Eigen::Index i = 0; i < stems.rows(); ++i) {
    v[static_cast<std::size_t>(i)].position_m = stems.row(i).head<2>().transpose();
    v[static_cast<std::size_t>(i)].diameter_m = stems(i, 2);
  }
  return v;
}

py::dict startCheckToDict(const StartPoseCheck& c) {
  py::dict d;
  d["ok"] = c.ok;
  d["reason"] = c.reason;
  d["detail"] = c.detail;
  d["obstacle_cells"] = c.obstacle_cells;
  d["in_margin"] = c.in_margin;
  d["escape_m"] = c.escape_m;
  return d;
}

}  // namespace

void bind_planning_harvest(py::module_& m) {
  py::class_<PlanningLayersConfig> plc(m, "PlanningLayersConfig",
                                       "Names and margins of the drive and arm layers (add_planning_layers).");
  plc.def(py::init<>())
      .def_readwrite("occupancy_layer", &PlanningLayersConfig::occupancy_layer)
      .def_readwrite("stem_layer", &PlanningLayersConfig::stem_layer)
      .def_readwrite("drive_layer", &PlanningLayersConfig::drive_layer)
      .def_readwrite("drive_stem_margin_m", &PlanningLayersConfig::drive_stem_margin_m)
      .def_readwrite("arm_layer", &PlanningLayersConfig::arm_layer)
      .def_readwrite("arm_stem_margin_m", &PlanningLayersConfig::arm_stem_margin_m)
      .def_readwrite("traversability", &PlanningLayersConfig::traversability,
                     "The parameters the map's traversability was computed with (the contact layer's erosion).");
  bindings::addConfigYaml(plc);

  m.def(
      "add_planning_layers",
      [](mapping::GridMap& map, py::object stems, const PlanningLayersConfig& config) {
        const std::vector<mapping::KnownStem> known =
            stems.is_none() ? std::vector<mapping::KnownStem>{}
                            : stemsFromArray(stems.cast<Eigen::MatrixXd>(), "add_planning_layers");
        const PlanningLayersReport r = addPlanningLayers(map, known, config);
        py::dict d;
        d["stems_given"] = r.stems_given;
        d["stem_cells_marked"] = r.stem_cells_marked;
        d["stem_cells"] = r.stem_cells;
        d["drive_cells_from_stems"] = r.drive_cells_from_stems;
        d["arm_obstacle_cells"] = r.arm_obstacle_cells;
        return d;
      },
      py::arg("map"), py::arg("stems") = py::none(), py::arg("config") = PlanningLayersConfig{},
      "What the mission adds to a map before it plans: the known stems ((N, 3) x, y, diameter_m, e.g. the stand "
      "detection) marked in the stem layer, the drive layer (occupancy OR grown stems) and the arm layer (grown "
      "stems). Returns the counts (dict).");

  py::class_<ApproachSwingConfig> asc(m, "ApproachSwingConfig",
                                      "What the approach poses' swing test checks: the scan stations' yaws about "
                                      "the tree's bearing, the arm's retract pose, the clearance, the elevation layer.");
  asc.def(py::init<>())
      .def_readwrite("check", &ApproachSwingConfig::check)
      .def_readwrite("station_offsets_rad", &ApproachSwingConfig::station_offsets_rad)
      .def_readwrite("arm_boom_rad", &ApproachSwingConfig::arm_boom_rad)
      .def_readwrite("arm_dipper_rad", &ApproachSwingConfig::arm_dipper_rad)
      .def_readwrite("arm_telescope_m", &ApproachSwingConfig::arm_telescope_m)
      .def_readwrite("clearance_m", &ApproachSwingConfig::clearance_m)
      .def_readwrite("stop_position_tolerance_m", &ApproachSwingConfig::stop_position_tolerance_m)
      .def_readwrite("elevation_layer", &ApproachSwingConfig::elevation_layer);
  bindings::addConfigYaml(asc);

  py::class_<DriveBodyConfig> dbc(m, "DriveBodyConfig",
                                  "The drive's body test: the cabin and the retracted arm (with its open jaws), tilted "
                                  "as the map's ground tilts the chassis, kept clearance_m (m) from the trunks.");
  dbc.def(py::init<>())
      .def_readwrite("check", &DriveBodyConfig::check)
      .def_readwrite("clearance_m", &DriveBodyConfig::clearance_m);
  bindings::addConfigYaml(dbc);

  py::class_<HarvestPlannerConfig> hpc(m, "HarvestPlannerConfig",
                                       "The mission's planning: layers, base planner, arm layer, grab check.");
  hpc.def(py::init<>())
      .def_readwrite("build_layers", &HarvestPlannerConfig::build_layers)
      .def_readwrite("layers", &HarvestPlannerConfig::layers)
      .def_readwrite("planner", &HarvestPlannerConfig::planner)
      .def_readwrite("reach_occupancy", &HarvestPlannerConfig::reach_occupancy)
      .def_readwrite("check_manoeuvre", &HarvestPlannerConfig::check_manoeuvre)
      .def_readwrite("grab_check", &HarvestPlannerConfig::grab_check)
      .def_readwrite("approach_swings", &HarvestPlannerConfig::approach_swings,
                     "The mission's swings (scan stations, the grab's turn) tested at every approach pose.")
      .def_readwrite("drive_body", &HarvestPlannerConfig::drive_body,
                     "The driving machine's cabin and retracted arm, tilted by the map's ground, tested at every "
                     "planned pose against the stem layer's trunks (DriveBodyConfig).")
      .def_static("default_planner", &HarvestPlannerConfig::defaultPlanner)
      .def_static("default_reach_occupancy", &HarvestPlannerConfig::defaultReachOccupancy);
  bindings::addConfigYaml(hpc);

  py::class_<StartPoseConfig> spc(m, "StartPoseConfig", "The start pose check: path out, search rings.");
  spc.def(py::init<>())
      .def_readwrite("path_out_distance_m", &StartPoseConfig::path_out_distance_m)
      .def_readwrite("min_path_out_distance_m", &StartPoseConfig::min_path_out_distance_m)
      .def_readwrite("path_out_directions", &StartPoseConfig::path_out_directions)
      .def_readwrite("path_out_headings", &StartPoseConfig::path_out_headings)
      .def_readwrite("time_budget_s", &StartPoseConfig::time_budget_s)
      .def_readwrite("search_radius_m", &StartPoseConfig::search_radius_m)
      .def_readwrite("search_step_m", &StartPoseConfig::search_step_m)
      .def_readwrite("search_headings", &StartPoseConfig::search_headings)
      .def_readwrite("max_path_out_checks", &StartPoseConfig::max_path_out_checks)
      .def_readwrite("placement_tolerance_m", &StartPoseConfig::placement_tolerance_m)
      .def_readwrite("placement_tolerance_rad", &StartPoseConfig::placement_tolerance_rad);
  bindings::addConfigYaml(spc);

  py::class_<StartPoseCheck>(m, "StartPoseCheck", "The start pose's verdict (check_start).")
      .def_readonly("ok", &StartPoseCheck::ok)
      .def_readonly("reason", &StartPoseCheck::reason)
      .def_readonly("detail", &StartPoseCheck::detail)
      .def_readonly("obstacle_cells", &StartPoseCheck::obstacle_cells)
      .def_readonly("in_margin", &StartPoseCheck::in_margin,
                    "The footprint lies in the drive layer's margin around an obstacle, clear of the obstacle.")
      .def_readonly("escape_m", &StartPoseCheck::escape_m,
                    "Length (m) of the drive out of the margin every plan from the start begins with (0: free).")
      .def("to_dict", &startCheckToDict,
           "The verdict as a dict: ok, reason, detail, obstacle_cells, in_margin, escape_m.");

  m.def("source_to_map", py::overload_cast<const mapping::GridMap&, const Pose2&>(&sourceToMap), py::arg("map"),
        py::arg("pose"), "A Pose2 of the source coordinates (the cloud's, as `sylva detect` writes) in the map frame: "
                         "x, y minus the map's geo_origin, yaw kept.");
  m.def("source_to_map",
        py::overload_cast<const mapping::GridMap&, const Eigen::Vector2d&>(&sourceToMap), py::arg("map"),
        py::arg("xy"), "A point x, y (m) of the source coordinates in the map frame (minus the map's geo_origin).");
  m.def("map_to_source", py::overload_cast<const mapping::GridMap&, const Pose2&>(&mapToSource), py::arg("map"),
        py::arg("pose"), "A Pose2 of the map frame in source coordinates (plus the map's geo_origin, yaw kept).");
  m.def("map_to_source",
        py::overload_cast<const mapping::GridMap&, const Eigen::Vector2d&>(&mapToSource), py::arg("map"),
        py::arg("xy"), "A point x, y (m) of the map frame in source coordinates (plus the map's geo_origin).");
  m.def("targets_in_map", &targetsInMap, py::arg("map"), py::arg("source_xy"), py::arg("what"),
        "Tree positions [x, y] (m, source coordinates) as map-frame targets; ValueError naming `what` (the input), "
        "the tree's index and its coordinates when one is not finite or lies outside the map.");

  py::class_<HarvestPlanner>(m, "HarvestPlanner",
                             "The mission's planning problem on a map: approach poses and paths on the drive layer, "
                             "the arm layer for the slab test, the FCL grab check against the map's trunks and the "
                             "mission's swings at each approach pose. model: a MachineModel, kinematics: a "
                             "HeapKinematicsConfig (HEAP's when None; the mission's own).")
      .def(py::init([](const mapping::GridMap& map, const HarvestPlannerConfig& config, py::object model,
                       py::object kinematics) {
             const machine::MachineModel mm = model.is_none() ? machine::MachineModel{} : model.cast<machine::MachineModel>();
             const machine::HeapKinematics kin =
                 kinematics.is_none() ? machine::HeapKinematics()
                                  : machine::HeapKinematics(kinematics.cast<machine::HeapKinematicsConfig>());
             return std::make_unique<HarvestPlanner>(mm, map, config, kin);
           }),
           py::arg("map"), py::arg("config") = HarvestPlannerConfig{}, py::arg("model") = py::none(),
           py::arg("kinematics") = py::none())
      .def("plan",
           py::overload_cast<const Pose2&, const Eigen::Vector2d&, std::optional<double>>(&HarvestPlanner::plan,
                                                                                          py::const_),
           py::arg("start"), py::arg("tree"), py::arg("reference_yaw_rad") = py::none(),
           py::call_guard<py::gil_scoped_release>(),
           "An approach pose and a path from `start` to the tree; `reference_yaw_rad`: the heading the tree was found "
           "reachable from (the mission's start heading for a later tree), whose candidates are planned to first.")
      .def("plan_with",
           py::overload_cast<const Pose2&, const Eigen::Vector2d&, const BasePlannerConfig&, std::optional<double>>(
               &HarvestPlanner::plan, py::const_),
           py::arg("start"), py::arg("tree"), py::arg("planner"), py::arg("reference_yaw_rad") = py::none(),
           py::call_guard<py::gil_scoped_release>(),
           "plan() with another planner or budget (same approach-pose tests).")
      .def(
          "body_clearance",
          [](const HarvestPlanner& h, const Pose2& p) {
            return h.bodyCheck() ? h.bodyCheck()->clearance(p) : std::numeric_limits<double>::infinity();
          },
          py::arg("pose"),
          "The least horizontal distance (m) of the driving machine's cabin and retracted arm, tilted as the map's "
          "ground tilts the chassis, to the map's trunks at `pose` (negative: they overlap; +inf without the body "
          "check or with no trunk near).")
      .def(
          "body_free",
          [](const HarvestPlanner& h, const Pose2& p) { return !h.bodyCheck() || h.bodyCheck()->isFree(p); },
          py::arg("pose"), "Whether the body keeps drive_body.clearance_m from every trunk at `pose`.")
      .def("plan_mission", &HarvestPlanner::planMission, py::arg("start"), py::arg("trees"), py::arg("config"),
           py::call_guard<py::gil_scoped_release>())
      .def("check_start",
           [](const HarvestPlanner& p, const Pose2& start, const StartPoseConfig& c) {
             StartPoseCheck r;
             {
               py::gil_scoped_release release;
               r = checkStartPose(p, start, c);
             }
             return startCheckToDict(r);
           },
           py::arg("start"), py::arg("config") = StartPoseConfig{},
           "The start pose's verdict: dict ok, reason ('', not_finite, off_map, in_collision, boxed_in), detail, "
           "obstacle_cells, in_margin, escape_m (a start inside a trunk's margin is valid when the plans' escape "
           "leaves it).")
      .def("find_start",
           [](const HarvestPlanner& p, const Pose2& preferred, const StartPoseConfig& c) {
             StartPoseSearch s;
             {
               py::gil_scoped_release release;
               s = findStartPose(p, preferred, c);
             }
             py::dict d;
             d["found"] = s.found;
             d["pose"] = s.found ? py::object(py::cast(s.pose)) : py::object(py::none());
             d["check"] = startCheckToDict(s.check);
             d["poses_tried"] = s.poses_tried;
             d["path_out_checks"] = s.path_out_checks;
             d["distance_m"] = s.distance_m;
             return d;
           },
           py::arg("preferred"), py::arg("config") = StartPoseConfig{},
           "The valid start nearest to `preferred`: dict found, pose (Pose2 or None), check, poses_tried, "
           "path_out_checks, distance_m.")
      .def_property_readonly("drive_checker", &HarvestPlanner::driveChecker, py::return_value_policy::reference_internal)
      .def_property_readonly("base_planner", py::overload_cast<>(&HarvestPlanner::basePlanner),
                             py::return_value_policy::reference_internal)
      .def_property_readonly("trunk_count", &HarvestPlanner::trunkCount)
      .def_property_readonly(
          "has_reach_layer", [](const HarvestPlanner& p) { return p.reachChecker() != nullptr; },
          "Whether the map has the arm layer (else the arm slab is tested on the drive layer).")
      .def_property_readonly(
          "contact_checker", [](const HarvestPlanner& p) { return p.contactChecker(); },
          py::return_value_policy::reference_internal,
          "The obstacles without the drive layer's margin (a start inside the margin is driven out without coming "
          "nearer to them); None when the map has no occupancy layer.")
      .def_property_readonly("config", &HarvestPlanner::config);
}
