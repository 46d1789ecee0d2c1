// Python bindings of the whole mapping step (MapPipeline).
#include "bind_common.hpp"
#include "sylva/mapping/map_pipeline.hpp"
#include "sylva/mapping/tile_halo.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::mapping;

void bind_mapping_pipeline(py::module_& m) {
  py::class_<HoleFillingConfig> holes(m, "HoleFillingConfig", "Filling of small elevation holes (occlusion shadows).");
  holes.def(py::init<>())
      .def_readwrite("max_distance_m", &HoleFillingConfig::max_distance_m)
      .def_readwrite("min_known_neighbours", &HoleFillingConfig::min_known_neighbours);
  bindings::addConfigYaml(holes);
  m.def("fill_holes", &fillHoles, py::arg("map"), py::arg("layer") = "elevation", py::arg("config") = HoleFillingConfig(),
        py::arg("mask_layer") = "elevation_filled", "Fills NaN cells near known ones; returns the count.");

  py::class_<MapPipelineConfig> cfg(m, "MapPipelineConfig",
                                    "Elevation, traversability and occupancy settings in one config "
                                    "(YAML sections 'elevation', 'traversability', 'occupancy').");
  cfg.def(py::init<>())
      .def_readwrite("elevation", &MapPipelineConfig::elevation)
      .def_readwrite("hole_filling", &MapPipelineConfig::hole_filling)
      .def_readwrite("traversability", &MapPipelineConfig::traversability)
      .def_readwrite("occupancy", &MapPipelineConfig::occupancy);
  bindings::addConfigYaml(cfg);

  py::class_<StageReach>(m, "StageReach", "How far one mapping stage reads around a cell (tile_halo.hpp).")
      .def_readonly("stage", &StageReach::stage)
      .def_readonly("reach_m", &StageReach::reach_m, "around the output of the stages before it")
      .def_readonly("total_m", &StageReach::total_m, "of everything up to this stage, in the input points")
      .def_readonly("why", &StageReach::why)
      .def("__repr__", [](const StageReach& s) {
        return "StageReach(" + s.stage + ", reach_m=" + std::to_string(s.reach_m) + ", total_m=" +
               std::to_string(s.total_m) + ")";
      });
  m.def("stage_reaches", &stageReaches, py::arg("config"),
        "The reach of every stage of the pipeline, in order (ValueError for a stage of unbounded support).");
  m.def("required_halo_m", &requiredHaloM, py::arg("config"),
        "The smallest halo (m) with which a tile's core equals the map of the whole region, when every tile "
        "computes with the same elevation.frame_origin_m.");

  py::class_<MapPipelineResult>(m, "MapPipelineResult")
      .def_readonly("map", &MapPipelineResult::map)
      .def_readonly("elevation", &MapPipelineResult::elevation)
      .def_readonly("traversability", &MapPipelineResult::traversability)
      .def_readonly("occupancy", &MapPipelineResult::occupancy)
      .def_readonly("filled_cells", &MapPipelineResult::filled_cells)
      .def_readonly("total_s", &MapPipelineResult::total_s)
      .def_readonly("warnings", &MapPipelineResult::warnings,
                    "why the map is empty or mostly unknown and what to do (empty when it is not)");

  py::class_<MapPipeline>(m, "MapPipeline", "Point cloud -> elevation -> traversability -> occupancy.")
      .def(py::init<MapPipelineConfig>(), py::arg("config") = MapPipelineConfig())
      .def_property_readonly("config", &MapPipeline::config)
      .def("run", &MapPipeline::run, py::arg("cloud"), py::arg("corrections") = nullptr,
           py::arg("progress") = ProgressCallback(), py::call_guard<py::gil_scoped_release>())
      .def("run_from_file", &MapPipeline::runFromFile, py::arg("path"), py::arg("corrections") = nullptr,
           py::arg("progress") = ProgressCallback(), py::call_guard<py::gil_scoped_release>())
      .def("recompute", &MapPipeline::recompute, py::arg("result"), py::arg("corrections") = nullptr)
      .def(
          "recompute_map",
          [](const MapPipeline& p, GridMap& map, const MapCorrections* corrections) {
            // MapPipeline::recompute on a map loaded from a file (no pipeline result): the
            // map is changed only when the recomputation succeeded.
            MapPipelineResult r;
            r.map = map;
            {
              py::gil_scoped_release release;
              p.recompute(r, corrections);
            }
            map = std::move(r.map);
            py::dict d;
            d["filled_cells"] = r.filled_cells;
            d["corrected_cells"] = r.traversability.corrected_cells;
            d["obstacle_cells"] = r.occupancy.obstacle_cells;
            d["free_cells"] = r.occupancy.free_cells;
            d["unknown_cells"] = r.occupancy.unknown_cells;
            return d;
          },
          py::arg("map"), py::arg("corrections") = nullptr,
          "Fills elevation holes, then recomputes traversability (with the corrections) and occupancy of "
          "a map in place, as the pipeline does; returns the cell counts.");
}
