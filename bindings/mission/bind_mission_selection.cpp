// Python bindings of the target selection (sylva.mission.select_reachable_targets): the
// trees the machine can reach from its start, as the CLI, the evaluations and the operator
// console choose them, and the start found with them (sylva.mission.find_start_and_targets).
#include "bind_common.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mission/start_search.hpp"
#include "sylva/mission/target_selection.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::mission;

namespace {

py::dict treeToDict(const TargetTree& t) {
  py::dict d;
  d["id"] = t.id;
  d["x"] = t.position_m.x();
  d["y"] = t.position_m.y();
  d["dbh_m"] = t.dbh_m;
  d["snag"] = t.snag;
  return d;
}

py::dict selectionToDict(const TargetSelection& s) {
  py::dict d;
  py::list selected, candidates;
  for (const TargetTree& t : s.selected) selected.append(treeToDict(t));
  for (const CandidateVerdict& v : s.candidates) {
    py::dict c = treeToDict(v.tree);
    c["verdict"] = v.verdict;
    c["detail"] = v.detail;
    c["plan_status"] = std::string(planning::toString(v.plan_status));
    c["path_length_m"] = v.path_length_m;
    c["approach_pose"] = v.selected() ? py::object(py::make_tuple(v.approach_pose.x, v.approach_pose.y,
                                                                  v.approach_pose.yaw_rad))
                                      : py::object(py::none());
    c["check_time_s"] = v.check_time_s;
    c["plan"] = v.verdict == "selected" || v.verdict == "unreachable" ? py::cast(v.plan) : py::object(py::none());
    candidates.append(c);
  }
  d["selected"] = selected;
  d["candidates"] = candidates;
  d["requested"] = s.requested;
  d["complete"] = s.complete();
  d["start"] = py::cast(s.start).attr("to_dict")();  // planning.StartPoseCheck
  d["checked"] = s.checked;
  d["message"] = s.message;
  d["time_s"] = s.time_s;
  return d;
}

std::vector<TargetTree> treesFrom(py::iterable candidates) {
  std::vector<TargetTree> out;
  std::size_t k = 0;
  for (py::handle h : candidates) {
    if (py::isinstance<TargetTree>(h)) {
      out.push_back(h.cast<TargetTree>());
    } else if (py::isinstance<py::dict>(h)) {
      const py::dict d = h.cast<py::dict>();
      TargetTree t;
      if (!d.contains("x") || !d.contains("y")) {
        throw InvalidArgument("select_reachable_targets: candidate " + std::to_string(k) + " needs 'x' and 'y'");
      }
      t.id = d.contains("id") ? py::str(d["id"]).cast<std::string>() : "t" + std::to_string(k + 1);
      t.position_m = {d["x"].cast<double>(), d["y"].cast<double>()};
      if (d.contains("dbh_m") && !d["dbh_m"].is_none()) t.dbh_m = d["dbh_m"].cast<double>();
      if (d.contains("snag") && !d["snag"].is_none()) t.snag = d["snag"].cast<bool>();
      out.push_back(t);
    } else {
      throw InvalidArgument("select_reachable_targets: candidate " + std::to_string(k) +
                            " must be a TargetTree or a dict with x, y (and id, dbh_m, snag)");
    }
    ++k;
  }
  return out;
}

}  // namespace

void bind_mission_selection(py::module_& m) {
  py::class_<TargetSelectionConfig> tsc(m, "TargetSelectionConfig",
                                        "How many trees, the DBH rule, their spacing, the reachability budget.");
  tsc.def(py::init<>())
      .def_readwrite("count", &TargetSelectionConfig::count)
      .def_readwrite("min_dbh_m", &TargetSelectionConfig::min_dbh_m)
      .def_readwrite("max_dbh_m", &TargetSelectionConfig::max_dbh_m)
      .def_readwrite("min_spacing_m", &TargetSelectionConfig::min_spacing_m)
      .def_readwrite("keep_snags", &TargetSelectionConfig::keep_snags,
                     "Snags are candidates too (default False: a harvest operator leaves snags; see the C++ header).")
      .def_readwrite("planner", &TargetSelectionConfig::planner)
      .def_readwrite("time_budget_s", &TargetSelectionConfig::time_budget_s)
      .def_readwrite("first_solution_only", &TargetSelectionConfig::first_solution_only,
                     "The check from the start stops at its first path (default True); False: it is the full plan "
                     "(candidates' 'plan'), for a caller that would plan the selected trees again.")
      .def_readwrite("max_checks", &TargetSelectionConfig::max_checks)
      .def_readwrite("start", &TargetSelectionConfig::start);
  bindings::addConfigYaml(tsc);

  m.def(
      "select_reachable_targets",
      [](py::object map_or_planner, const Pose2& start, py::iterable candidates, const TargetSelectionConfig& config,
         const planning::HarvestPlannerConfig& planning, py::object model, py::object kinematics) {
        const std::vector<TargetTree> trees = treesFrom(candidates);
        TargetSelection s;
        if (py::isinstance<planning::HarvestPlanner>(map_or_planner)) {
          const auto& p = map_or_planner.cast<const planning::HarvestPlanner&>();
          py::gil_scoped_release release;
          s = selectReachableTargets(p, start, trees, config);
        } else {
          const auto& map = map_or_planner.cast<const mapping::GridMap&>();
          const machine::MachineModel mm = model.is_none() ? machine::MachineModel{} : model.cast<machine::MachineModel>();
          const machine::HeapKinematics kin =
              kinematics.is_none() ? machine::HeapKinematics()
                                  : machine::HeapKinematics(kinematics.cast<machine::HeapKinematicsConfig>());
          py::gil_scoped_release release;
          s = selectReachableTargets(map, start, trees, config, planning, mm, kin);
        }
        return selectionToDict(s);
      },
      py::arg("map"), py::arg("start"), py::arg("candidates"), py::arg("config") = TargetSelectionConfig{},
      py::arg("planning") = planning::HarvestPlannerConfig{}, py::arg("model") = py::none(),
      py::arg("kinematics") = py::none(),
      "The trees the machine can reach from `start` (Pose2), as the operator chooses them: of `candidates` (in "
      "the order of preference; TargetTree or dicts x, y, id, dbh_m, snag), the first config.count that are no "
      "snag (unless config.keep_snags), pass the DBH rule, keep config.min_spacing_m from the chosen ones, and "
      "have an approach pose and a path within the generous budget. `map`: a GridMap (the planning layers are "
      "built as the mission builds them, with `planning`, `model` (MachineModel) and `kinematics` (HeapKinematicsConfig), HEAP's when None) or a "
      "sylva.planning.HarvestPlanner. Returns a dict: "
      "selected (id, x, y, dbh_m, snag), candidates (each with verdict selected / snag / dbh_outside_rule / "
      "too_close / unreachable / not_checked and detail, and plan: the PlanResult of its check from the start when "
      "checked, else None), "
      "requested, complete, start (the start pose's check), checked, message (one sentence saying what fell "
      "short and why), time_s.");

  py::class_<StartSearchConfig> ssc(m, "StartSearchConfig",
                                    "The start search beyond the preferred pose: the stand's edges and corners.");
  ssc.def(py::init<>())
      .def_readwrite("search_stand_edges", &StartSearchConfig::search_stand_edges,
                     "Try the stand's edges and corners when the preferred pose gives no valid start or no "
                     "reachable tree (default True).")
      .def_readwrite("edge_margin_m", &StartSearchConfig::edge_margin_m,
                     "How far inside the map the edge and corner poses lie (default 4 m).")
      .def_readwrite("min_separation_m", &StartSearchConfig::min_separation_m,
                     "A start within this distance of one tried already is not tried again (default 1 m).");
  bindings::addConfigYaml(ssc);

  m.def(
      "find_start_and_targets",
      [](const planning::HarvestPlanner& planner, const Pose2& preferred, py::object candidates,
         const TargetSelectionConfig& config, const StartSearchConfig& search) {
        StartAndTargets r;
        if (PyCallable_Check(candidates.ptr())) {
          const CandidatesForStart order = [candidates](const Pose2& start) {
            py::gil_scoped_acquire acquire;
            return treesFrom(candidates(start));
          };
          py::gil_scoped_release release;
          r = findStartAndTargets(planner, preferred, order, config, search);
        } else {
          const std::vector<TargetTree> trees = treesFrom(candidates);
          py::gil_scoped_release release;
          r = findStartAndTargets(planner, preferred, trees, config, search);
        }
        py::dict start;
        start["found"] = r.start.found;
        start["pose"] = r.start.found ? py::object(py::cast(r.start.pose)) : py::object(py::none());
        start["check"] = py::cast(r.start.check).attr("to_dict")();
        start["poses_tried"] = r.start.poses_tried;
        start["path_out_checks"] = r.start.path_out_checks;
        start["distance_m"] = r.start.distance_m;
        start["preferred"] = py::make_tuple(r.preferred.x, r.preferred.y, r.preferred.yaw_rad);
        start["from_stand_edge"] = r.from_stand_edge;
        start["searched"] = r.edge_poses_searched;
        start["edge_starts_tried"] = r.edge_starts_tried;
        py::dict d;
        d["start"] = start;
        d["selection"] = r.has_selection ? py::object(selectionToDict(r.selection)) : py::object(py::none());
        return d;
      },
      py::arg("planner"), py::arg("preferred"), py::arg("candidates"), py::arg("config") = TargetSelectionConfig{},
      py::arg("search") = StartSearchConfig{},
      "The mission's start and its targets (C++ mission::findStartAndTargets): the valid start nearest `preferred` "
      "(Pose2, map frame; HarvestPlanner.find_start with config.start) and the trees reachable from it "
      "(select_reachable_targets with `config`); when there is none, or it reaches no tree, the valid starts nearest "
      "the stand's edges and corners are tried (`search`) and the one whose selection holds the most trees is kept. "
      "`candidates`: TargetTree or dicts as for select_reachable_targets, or a callable taking the start (Pose2) and "
      "returning them in the order of preference from there. Returns a dict: start (found, pose, check, "
      "poses_tried, path_out_checks, distance_m, preferred: the pose it was found from, from_stand_edge, searched: "
      "edge and corner poses searched from, edge_starts_tried) and selection (as select_reachable_targets', None "
      "without a valid start).");
}
