// Python bindings of sylva::planning: footprint checks, approach poses (Algorithm 1), the
// base planner (Algorithm 2), the grab-manoeuvre check and the mission planner. Planning
// calls release the GIL (heuristics written in Python re-acquire it; they run on the
// calling thread).
#include "bind_common.hpp"
#include "sylva/planning/approach_pose_generator.hpp"
#include "sylva/planning/base_planner.hpp"
#include "sylva/planning/footprint_checker.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"
#include "sylva/planning/mission_planner.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::planning;

namespace {
Eigen::MatrixXd posesToArray(const std::vector<Pose2>& poses) {
  Eigen::MatrixXd out(static_cast<Eigen::Index>(poses.size()), 3);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    out(static_cast<Eigen::Index>(i), 0) = poses[i].x;
    out(static_cast<Eigen::Index>(i), 1) = poses[i].y;
    out(static_cast<Eigen::Index>(i), 2) = poses[i].yaw_rad;
  }
  return out;
}
/// Rows [x, y, yaw, direction] of a plan's path (cusp duplicates removed).
Eigen::MatrixXd pathToArray(const PlanResult& r) {
  std::vector<Eigen::Vector4d> rows;
  for (const PathSegment& s : r.path) {
    for (std::size_t i = 0; i < s.poses.size(); ++i) {
      if (i == 0 && !rows.empty() && std::hypot(rows.back()[0] - s.poses[0].x, rows.back()[1] - s.poses[0].y) < 1e-9) {
        rows.back()[3] = s.direction;  // the cusp pose starts the new direction
        continue;
      }
      rows.emplace_back(s.poses[i].x, s.poses[i].y, s.poses[i].yaw_rad, s.direction);
    }
  }
  Eigen::MatrixXd out(static_cast<Eigen::Index>(rows.size()), 4);
  for (std::size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = rows[i].transpose();
  return out;
}
}  // namespace

void bind_planning(py::module_& /*root*/, py::module_& m) {
  m.doc() = "Approach-pose and base path planning (OMPL RRT* over Reeds-Shepp), mission order.";

  py::class_<OccupancyConfig> occ(m, "OccupancyConfig", "How the occupancy layer is read.");
  occ.def(py::init<>())
      .def_readwrite("layer", &OccupancyConfig::layer)
      .def_readwrite("obstacle_threshold", &OccupancyConfig::obstacle_threshold)
      .def_readwrite("unknown_is_obstacle", &OccupancyConfig::unknown_is_obstacle);
  bindings::addConfigYaml(occ);

  py::class_<FootprintShape>(m, "FootprintShape", "A footprint polygon with its quick-test circles.")
      .def(py::init<const Polygon2&>(), py::arg("polygon"))
      .def_readonly("polygon", &FootprintShape::polygon)
      .def_readonly("centre", &FootprintShape::centre)
      .def_readonly("inscribed_radius_m", &FootprintShape::inscribed_radius_m)
      .def_readonly("circum_radius_m", &FootprintShape::circum_radius_m);

  // Shared holder: an ApproachPoseGenerator keeps its reachability checker (set_reachability_checker).
  py::class_<FootprintChecker, std::shared_ptr<FootprintChecker>>(m, "FootprintChecker",
                                                                  "Exact footprint collision checks on an occupancy map.")
      .def(py::init<const mapping::GridMap&, const OccupancyConfig&>(), py::arg("map"),
           py::arg("config") = OccupancyConfig{})
      .def("is_free", py::overload_cast<const FootprintShape&, const Pose2&>(&FootprintChecker::isFree, py::const_),
           py::arg("shape"), py::arg("pose"))
      .def("is_polygon_free", py::overload_cast<const Polygon2&>(&FootprintChecker::isFree, py::const_),
           py::arg("polygon_in_map"),
           "True if the polygon (map frame, m) lies inside the map and covers no obstacle cell centre.")
      .def("count_obstacle_cells", &FootprintChecker::countObstacleCells, py::arg("polygon_in_map"))
      .def("clearance", &FootprintChecker::clearance, py::arg("position"))
      .def("footprint_clearance", &FootprintChecker::footprintClearance, py::arg("polygon_in_map"), py::arg("max_m"),
           "Distance (m) from the polygon to the nearest obstacle cell centre (0 when one is inside), at most max_m.")
      .def("is_obstacle_at", &FootprintChecker::isObstacleAt, py::arg("position"))
      .def_property_readonly("resolution", &FootprintChecker::resolution)
      .def_property_readonly("min_corner", &FootprintChecker::minCorner)
      .def_property_readonly("max_corner", &FootprintChecker::maxCorner);

  py::class_<ApproachPoseConfig> apc(m, "ApproachPoseConfig", "Algorithm 1's candidate grid and tests.");
  apc.def(py::init<>())
      .def_readwrite("distances_m", &ApproachPoseConfig::distances_m)
      .def_readwrite("num_polar_angles", &ApproachPoseConfig::num_polar_angles)
      .def_readwrite("num_headings", &ApproachPoseConfig::num_headings)
      .def_readwrite("headings_from_start", &ApproachPoseConfig::headings_from_start)
      .def_readwrite("target_clearance_m", &ApproachPoseConfig::target_clearance_m)
      .def_readwrite("target_obstacle_radius_m", &ApproachPoseConfig::target_obstacle_radius_m)
      .def_readwrite("target_position_tolerance_m", &ApproachPoseConfig::target_position_tolerance_m)
      .def_readwrite("use_heuristics", &ApproachPoseConfig::use_heuristics)
      .def_readwrite("use_heading_change_heuristic", &ApproachPoseConfig::use_heading_change_heuristic)
      .def_readwrite("max_heading_change_rad", &ApproachPoseConfig::max_heading_change_rad)
      .def_readwrite("check_grab_manoeuvre", &ApproachPoseConfig::check_grab_manoeuvre)
      .def_readwrite("approach_footprint_on_reach_layer", &ApproachPoseConfig::approach_footprint_on_reach_layer);
  bindings::addConfigYaml(apc);

  py::class_<ApproachPoseResult>(m, "ApproachPoseResult", "Survivors of Algorithm 1 and what each test removed.")
      .def_readonly("poses", &ApproachPoseResult::poses)
      .def_property_readonly(
          "pose_array", [](const ApproachPoseResult& r) { return posesToArray(r.poses); },
          "The surviving poses as an (n, 3) array of x (m), y (m), yaw (rad) in the map frame.")
      .def_readonly("num_candidates", &ApproachPoseResult::num_candidates)
      .def_readonly("removed_unreachable", &ApproachPoseResult::removed_unreachable)
      .def_readonly("removed_in_collision", &ApproachPoseResult::removed_in_collision)
      .def_readonly("removed_by_heuristics", &ApproachPoseResult::removed_by_heuristics)
      .def_readonly("removed_by_grab_check", &ApproachPoseResult::removed_by_grab_check)
      .def_readonly("removed_by_swing_check", &ApproachPoseResult::removed_by_swing_check)
      .def_readonly("removed_excluded", &ApproachPoseResult::removed_excluded)
      .def_readonly("part_scan_poses", &ApproachPoseResult::part_scan_poses,
                    "Poses the mission scans from with part of its stations, set aside for others with the whole "
                    "sweep (planned to when no path reaches one of those).")
      .def_readonly("heuristic_names", &ApproachPoseResult::heuristic_names)
      .def_readonly("removed_per_heuristic", &ApproachPoseResult::removed_per_heuristic)
      .def_readonly("time_s", &ApproachPoseResult::time_s);

  py::class_<Trunk>(m, "Trunk", "A trunk cylinder for the grab-manoeuvre check.")
      .def(py::init([](const Eigen::Vector2d& p, double r, double h, double z) { return Trunk{p, r, h, z}; }),
           py::arg("position"), py::arg("radius_m"), py::arg("height_m") = 15.0, py::arg("base_z_m") = 0.0)
      .def_readwrite("position", &Trunk::position)
      .def_readwrite("radius_m", &Trunk::radius_m)
      .def_readwrite("height_m", &Trunk::height_m)
      .def_readwrite("base_z_m", &Trunk::base_z_m);

  py::class_<TargetStem>(m, "TargetStem",
                         "The tree a manoeuvre is for (left out of the swing check): its expected position and, "
                         "when known, its radius; built from a position alone where a position is passed.")
      .def(py::init([](const Eigen::Vector2d& p, double r) { return TargetStem(p, r); }), py::arg("position"),
           py::arg("radius_m") = std::numeric_limits<double>::quiet_NaN())
      .def_readwrite("position", &TargetStem::position)
      .def_readwrite("radius_m", &TargetStem::radius_m);
  py::implicitly_convertible<Eigen::Vector2d, TargetStem>();

  py::class_<GrabCheckConfig> gcc(m, "GrabCheckConfig");
  gcc.def(py::init<>())
      .def_readwrite("turn_step_rad", &GrabCheckConfig::turn_step_rad)
      .def_readwrite("terrain_cell_m", &GrabCheckConfig::terrain_cell_m)
      .def_readwrite("terrain_margin_m", &GrabCheckConfig::terrain_margin_m)
      .def_readwrite("arm_thickness_m", &GrabCheckConfig::arm_thickness_m)
      .def_readwrite("target_match_radius_m", &GrabCheckConfig::target_match_radius_m)
      .def_readwrite("elevation_layer", &GrabCheckConfig::elevation_layer)
      .def_readwrite("boom_radius_m", &GrabCheckConfig::boom_radius_m)
      .def_readwrite("dipper_radius_m", &GrabCheckConfig::dipper_radius_m)
      .def_readwrite("gripper_radius_m", &GrabCheckConfig::gripper_radius_m);
  bindings::addConfigYaml(gcc);

  py::class_<SwingCheck>(m, "SwingCheck", "The outcome of a swing check: free, or the first pose that touches a trunk.")
      .def(py::init<>())
      .def_readonly("free", &SwingCheck::free)
      .def_readonly("blocked_yaw_rad", &SwingCheck::blocked_yaw_rad)
      .def_readonly("part", &SwingCheck::part)
      .def_readonly("trunk", &SwingCheck::trunk)
      .def_readonly("trunk_distance_m", &SwingCheck::trunk_distance_m)
      .def_readonly("poses", &SwingCheck::poses)
      .def("describe", &SwingCheck::describe, "One line: free, or the part, the cabin yaw and the trunk that blocks it.")
      .def("__bool__", [](const SwingCheck& c) { return c.free; });

  py::class_<GrabManoeuvreChecker, std::shared_ptr<GrabManoeuvreChecker>>(
      m, "GrabManoeuvreChecker", "FCL check of cabin turn + arm extension against trunks and terrain.")
      .def(py::init([](const machine::MachineModel& model, std::vector<Trunk> trunks, const mapping::GridMap* terrain,
                       const GrabCheckConfig& cfg) {
             return std::make_shared<GrabManoeuvreChecker>(model, std::move(trunks), terrain, cfg);
           }),
           py::arg("model"), py::arg("trunks"), py::arg("terrain") = nullptr, py::arg("config") = GrabCheckConfig{},
           py::keep_alive<1, 4>())
      .def("is_free", &GrabManoeuvreChecker::isFree, py::arg("base"), py::arg("target"))
      .def("check_swing", &GrabManoeuvreChecker::checkSwing, py::arg("kinematics"), py::arg("base_in_map"),
           py::arg("arm"), py::arg("from_yaw_rad"), py::arg("turn_rad"), py::arg("target"), py::arg("clearance_m") = 0.0,
           "The cabin's swing from the chassis-relative yaw `from_yaw_rad` through the signed `turn_rad` (rad) with the "
           "arm at `arm` (ArmJoints) and the base at `base_in_map` (Pose3: its roll, pitch and height count): the "
           "cabin body and the arm's links grown by `clearance_m` (m) against the trunk cylinders (a trunk they touch "
           "at the start must not come closer); the target's trunk (`target`: a TargetStem or a position; NaN: none) "
           "is left out. A SwingCheck. ValueError for a non-finite input or a negative clearance.")
      .def(
          "free_swing",
          [](const GrabManoeuvreChecker& c, const machine::HeapKinematics& kin, const Pose3& base,
             const machine::ArmJoints& arm, double from, double to, const TargetStem& target, double clearance) {
            SwingCheck blocked;
            const double turn = c.freeSwing(kin, base, arm, from, to, target, clearance, &blocked);
            return py::make_tuple(turn, blocked);
          },
          py::arg("kinematics"), py::arg("base_in_map"), py::arg("arm"), py::arg("from_yaw_rad"), py::arg("to_yaw_rad"),
          py::arg("target"), py::arg("clearance_m") = 0.0,
          "(turn, blocked): the signed turn to `to_yaw_rad` (mod 2 pi) the short way when check_swing passes it, "
          "else the long way round when that passes, else NaN with `blocked` the short way's SwingCheck. "
          "ValueError as check_swing.")
      .def_property_readonly("trunk_count", &GrabManoeuvreChecker::trunkCount);

  py::class_<ApproachPoseGenerator>(m, "ApproachPoseGenerator", "Candidate approach poses (paper Algorithm 1).")
      .def(py::init<const machine::MachineModel&, const ApproachPoseConfig&>(), py::arg("model"),
           py::arg("config") = ApproachPoseConfig{})
      .def("add_heuristic", &ApproachPoseGenerator::addHeuristic, py::arg("name"), py::arg("predicate"),
           "predicate(candidate: Pose2, target: array(2), start: Pose2) -> bool, True keeps the candidate.")
      .def("clear_heuristics", &ApproachPoseGenerator::clearHeuristics)
      .def("set_grab_checker", &ApproachPoseGenerator::setGrabChecker, py::arg("checker"))
      .def("set_reachability_checker", &ApproachPoseGenerator::setReachabilityChecker, py::arg("checker"),
           "Obstacles of the arm-slab test (e.g. an arm-height layer); None: the planning checker.")
      .def("candidates_around", &ApproachPoseGenerator::candidatesAround, py::arg("target"), py::arg("start_yaw_rad") = 0.0)
      .def("generate", &ApproachPoseGenerator::generate, py::arg("checker"), py::arg("target"), py::arg("start"))
      .def("is_reachable", &ApproachPoseGenerator::isReachable, py::arg("checker"), py::arg("pose"), py::arg("target"))
      .def("target_clearance", &ApproachPoseGenerator::targetClearance, py::arg("checker"), py::arg("target"),
           "How far before the tree centre the arm slab ends (the edge of the target trunk's own obstacle).")
      .def("arm_slab", &ApproachPoseGenerator::armSlab, py::arg("pose"), py::arg("target"), py::arg("clearance_m") = -1.0)
      .def_property_readonly("config", &ApproachPoseGenerator::config);

  py::enum_<PlanStatus>(m, "PlanStatus")
      .value("SUCCESS", PlanStatus::Success)
      .value("NO_APPROACH_POSE", PlanStatus::NoApproachPose)
      .value("NO_PATH", PlanStatus::NoPath)
      .value("INVALID_START", PlanStatus::InvalidStart);
  m.def("status_name", [](PlanStatus s) { return std::string(toString(s)); }, py::arg("status"),
        "\"success\", \"no_approach_pose\", \"no_path\" or \"invalid_start\".");

  py::class_<PathSegment>(m, "PathSegment", "Poses driven in one direction (+1 forward, -1 backward).")
      .def_readonly("direction", &PathSegment::direction)
      .def_readonly("poses", &PathSegment::poses)
      .def_property_readonly(
          "pose_array", [](const PathSegment& s) { return posesToArray(s.poses); },
          "The segment's poses as an (n, 3) array of x (m), y (m), yaw (rad) in the map frame.");

  py::class_<PlanResult>(m, "PlanResult", "Status, dense path split at cusps, approach pose, timings, lengths.")
      .def_readonly("status", &PlanResult::status)
      .def_property_readonly(
          "status_name", [](const PlanResult& r) { return std::string(toString(r.status)); },
          "The status as text (status_name(status)).")
      .def_readonly("message", &PlanResult::message)
      .def_readonly("path", &PlanResult::path)
      .def_readonly("approach_pose", &PlanResult::approach_pose)
      .def_readonly("t_approach_s", &PlanResult::t_approach_s)
      .def_readonly("t_init_s", &PlanResult::t_init_s)
      .def_readonly("t_total_s", &PlanResult::t_total_s)
      .def_readonly("t_init_cpu_s", &PlanResult::t_init_cpu_s)
      .def_readonly("t_plan_cpu_s", &PlanResult::t_plan_cpu_s)
      .def_readonly("t_plan_s", &PlanResult::t_plan_s)
      .def_readonly("d_init_m", &PlanResult::d_init_m)
      .def_readonly("d_final_m", &PlanResult::d_final_m)
      .def_readonly("d_lb_m", &PlanResult::d_lb_m)
      .def_readonly("approach", &PlanResult::approach)
      .def_readonly("direct_connection", &PlanResult::direct_connection)
      .def_readonly("body_repairs", &PlanResult::body_repairs)
      .def_readonly("body_searches", &PlanResult::body_searches)
      .def_readonly("body_search_all", &PlanResult::body_search_all)
      .def_readonly("d_rs_lb_m", &PlanResult::d_rs_lb_m)
      .def_readonly("d_ratio_floor", &PlanResult::d_ratio_floor)
      .def_readonly("proven_unreachable", &PlanResult::proven_unreachable)
      .def_readonly("candidates_yaw_rad", &PlanResult::candidates_yaw_rad)
      .def_readonly("attempts", &PlanResult::attempts)
      .def_readonly("start_escape_m", &PlanResult::start_escape_m,
                    "Length (m) of the drive out of the drive layer's margin the path starts with (0: free start).")
      .def("success", &PlanResult::success)
      .def("dense_path", &PlanResult::densePath)
      .def("path_array", &pathToArray, "Array (n, 4) of [x, y, yaw, direction].");

  py::class_<BasePlannerConfig> bpc(m, "BasePlannerConfig", "Planner choice, time budget and post-processing.");
  bpc.def(py::init<>())
      .def_readwrite("planner", &BasePlannerConfig::planner)
      .def_readwrite("time_budget_s", &BasePlannerConfig::time_budget_s)
      .def_readwrite("time_budget_clock", &BasePlannerConfig::time_budget_clock)
      .def_readwrite("wall_time_limit_s", &BasePlannerConfig::wall_time_limit_s)
      .def_readwrite("stop_at_first_solution", &BasePlannerConfig::stop_at_first_solution)
      .def_readwrite("stop_cost_ratio", &BasePlannerConfig::stop_cost_ratio)
      .def_readwrite("simplify_path", &BasePlannerConfig::simplify_path)
      .def_readwrite("interpolation_step_m", &BasePlannerConfig::interpolation_step_m)
      .def_readwrite("collision_check_step_m", &BasePlannerConfig::collision_check_step_m)
      .def_readwrite("range_m", &BasePlannerConfig::range_m)
      .def_readwrite("goal_bias", &BasePlannerConfig::goal_bias)
      .def_readwrite("direct_connection", &BasePlannerConfig::direct_connection)
      .def_readwrite("improve_direct_connection", &BasePlannerConfig::improve_direct_connection)
      .def_readwrite("reachability_check", &BasePlannerConfig::reachability_check)
      .def_readwrite("lattice_cell_m", &BasePlannerConfig::lattice_cell_m)
      .def_readwrite("lattice_headings", &BasePlannerConfig::lattice_headings)
      .def_readwrite("cusp_cost_m", &BasePlannerConfig::cusp_cost_m)
      .def_readwrite("lattice_heuristic_weight", &BasePlannerConfig::lattice_heuristic_weight)
      .def_readwrite("lattice_improve_expansions", &BasePlannerConfig::lattice_improve_expansions)
      .def_readwrite("start_escape_max_m", &BasePlannerConfig::start_escape_max_m)
      .def_readwrite("start_escape_step_m", &BasePlannerConfig::start_escape_step_m)
      .def_readwrite("lattice_heading_cost_after", &BasePlannerConfig::lattice_heading_cost_after)
      .def_readwrite("body_repair_expansions", &BasePlannerConfig::body_repair_expansions)
      .def_readwrite("seed", &BasePlannerConfig::seed)
      .def_readwrite("approach", &BasePlannerConfig::approach)
      .def_readwrite("occupancy", &BasePlannerConfig::occupancy);
  bindings::addConfigYaml(bpc);

  py::class_<BasePlanner>(m, "BasePlanner", "Joint approach-pose and path planning (paper Algorithm 2).")
      .def(py::init<const machine::MachineModel&, const BasePlannerConfig&>(), py::arg("model"),
           py::arg("config") = BasePlannerConfig{})
      .def("plan",
           py::overload_cast<const mapping::GridMap&, const Pose2&, const Eigen::Vector2d&, std::optional<double>>(
               &BasePlanner::plan, py::const_),
           py::arg("map"), py::arg("start"), py::arg("tree"), py::arg("reference_yaw_rad") = py::none(),
           py::call_guard<py::gil_scoped_release>(),
           "Plans from `start` to an approach pose of the tree; with `reference_yaw_rad` (the heading the tree was "
           "found reachable from) its candidates first, then those around the start's heading.")
      .def("plan_with_checker",
           py::overload_cast<const FootprintChecker&, const Pose2&, const Eigen::Vector2d&, std::optional<double>>(
               &BasePlanner::plan, py::const_),
           py::arg("checker"), py::arg("start"), py::arg("tree"), py::arg("reference_yaw_rad") = py::none(),
           py::call_guard<py::gil_scoped_release>(),
           "plan() with a prebuilt FootprintChecker (reuse it across many trees on one map).")
      .def("plan_to_poses", &BasePlanner::planToPoses, py::arg("checker"), py::arg("start"), py::arg("goals"),
           py::call_guard<py::gil_scoped_release>())
      .def("is_pose_free", &BasePlanner::isPoseFree, py::arg("checker"), py::arg("pose"))
      .def("set_contact_checker", &BasePlanner::setContactChecker, py::arg("checker"),
           "The obstacles without the drive layer's margin: a start inside the margin but clear of these is driven "
           "out of it first, never nearer to them (config.start_escape_max_m); None: such a start is INVALID_START.")
      .def_property_readonly("approach_pose_generator",
                             py::overload_cast<>(&BasePlanner::approachPoseGenerator),
                             py::return_value_policy::reference_internal)
      .def_property_readonly("config", &BasePlanner::config);

  py::class_<MissionPlannerConfig> mpc(m, "MissionPlannerConfig", "Tree order: operator or optimised.");
  mpc.def(py::init<>())
      .def_readwrite("order", &MissionPlannerConfig::order)
      .def_readwrite("exact_max_trees", &MissionPlannerConfig::exact_max_trees)
      .def_readwrite("cost_time_budget_s", &MissionPlannerConfig::cost_time_budget_s)
      .def_readwrite("cost_planner", &MissionPlannerConfig::cost_planner)
      .def_readwrite("planner", &MissionPlannerConfig::planner);
  bindings::addConfigYaml(mpc);

  py::class_<SkippedTree>(m, "SkippedTree")
      .def_readonly("index", &SkippedTree::index)
      .def_readonly("position", &SkippedTree::position)
      .def_readonly("reason", &SkippedTree::reason);

  py::class_<MissionPlan>(m, "MissionPlan")
      .def_readonly("order", &MissionPlan::order)
      .def_readonly("legs", &MissionPlan::legs)
      .def_readonly("skipped", &MissionPlan::skipped)
      .def_readonly("method", &MissionPlan::method)
      .def_readonly("total_length_m", &MissionPlan::total_length_m)
      .def_readonly("estimated_operator_length_m", &MissionPlan::estimated_operator_length_m)
      .def_readonly("estimated_length_m", &MissionPlan::estimated_length_m)
      .def_readonly("time_s", &MissionPlan::time_s);

  py::class_<MissionPlanner>(m, "MissionPlanner", "Orders the trees of a mission and plans every leg.")
      .def(py::init<const machine::MachineModel&, const MissionPlannerConfig&>(), py::arg("model"),
           py::arg("config") = MissionPlannerConfig{})
      .def("plan",
           py::overload_cast<const mapping::GridMap&, const Pose2&, const std::vector<Eigen::Vector2d>&>(
               &MissionPlanner::plan, py::const_),
           py::arg("map"), py::arg("start"), py::arg("trees"), py::call_guard<py::gil_scoped_release>())
      .def("solve_order",
           [](const MissionPlanner& p, const std::vector<std::vector<double>>& cost) {
             std::string method;
             auto order = p.solveOrder(cost, method);
             return py::make_tuple(order, method);
           },
           py::arg("cost"))
      .def_property_readonly("approach_pose_generator",
                             py::overload_cast<>(&MissionPlanner::approachPoseGenerator),
                             py::return_value_policy::reference_internal,
                             "The approach-pose tests of the cost matrix and the legs (checkers, heuristics).")
      .def_property_readonly("config", &MissionPlanner::config);
}
