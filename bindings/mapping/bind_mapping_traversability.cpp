// Python bindings of the mapping module's traversability part: iterators (as functions
// returning (N, 2) int arrays of (ix, iy)), Traversability, Occupancy, MapCorrections.
#include "bind_common.hpp"
#include "sylva/mapping/grid_iterators.hpp"
#include "sylva/mapping/map_corrections.hpp"
#include "sylva/mapping/occupancy.hpp"
#include "sylva/mapping/traversability.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::mapping;

namespace {

using IndexArray = Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor>;

IndexArray toArray(const std::vector<CellIndex>& cells) {
  IndexArray out(static_cast<Eigen::Index>(cells.size()), 2);
  for (std::size_t i = 0; i < cells.size(); ++i) {
    out(static_cast<Eigen::Index>(i), 0) = cells[i].x();
    out(static_cast<Eigen::Index>(i), 1) = cells[i].y();
  }
  return out;
}

Polygon2 polygonFromArray(const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>& v) {
  std::vector<Eigen::Vector2d> vertices;
  for (Eigen::Index i = 0; i < v.rows(); ++i) vertices.emplace_back(v(i, 0), v(i, 1));
  return Polygon2(std::move(vertices));
}

}  // namespace

void bind_mapping_traversability(py::module_& m) {
  using bindings::addConfigYaml;
  using VertexArray = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

  // ---- iterators
  m.def("polygon_cells", [](const GridMap& g, const Polygon2& p) { return toArray(PolygonCells(g, p).toVector()); },
        py::arg("map"), py::arg("polygon"),
        "Cells (ix, iy) whose centres lie in the polygon (map coordinates), as an (N, 2) int array.");
  m.def("polygon_cells",
        [](const GridMap& g, const VertexArray& v) { return toArray(PolygonCells(g, polygonFromArray(v)).toVector()); },
        py::arg("map"), py::arg("polygon"), "Same, with the polygon as an (N, 2) array of vertices.");
  m.def("circle_cells",
        [](const GridMap& g, const Eigen::Vector2d& c, double r) { return toArray(CircleCells(g, c, r).toVector()); },
        py::arg("map"), py::arg("centre"), py::arg("radius_m"), "Cells whose centres are within radius_m of centre.");
  m.def("line_cells",
        [](const GridMap& g, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
          return toArray(LineCells(g, a, b).toVector());
        },
        py::arg("map"), py::arg("start"), py::arg("end"), "Every cell the segment touches, from start to end.");
  m.def("submap_cells",
        [](const GridMap& g, const Eigen::Vector2i& start, const Eigen::Vector2i& size) {
          return toArray(SubmapCells(g, CellIndex(start.x(), start.y()), CellIndex(size.x(), size.y())).toVector());
        },
        py::arg("map"), py::arg("start"), py::arg("size"), "Cells of the index box [start, start + size), clipped.");

  m.attr("LAYER_SLOPE") = layers::kSlope;
  m.attr("LAYER_ROUGHNESS") = layers::kRoughness;
  m.attr("LAYER_STEP_HEIGHT") = layers::kStepHeight;
  m.attr("LAYER_TRAVERSABILITY") = layers::kTraversability;
  m.attr("LAYER_OCCUPANCY") = layers::kOccupancy;

  // ---- corrections
  py::enum_<CorrectionMode>(m, "CorrectionMode")
      .value("TRAVERSABLE", CorrectionMode::Traversable)
      .value("NOT_TRAVERSABLE", CorrectionMode::NotTraversable)
      .value("UNKNOWN", CorrectionMode::Unknown);
  py::class_<MapCorrection>(m, "MapCorrection")
      .def_readonly("polygon", &MapCorrection::polygon)
      .def_readonly("mode", &MapCorrection::mode)
      .def_readonly("note", &MapCorrection::note)
      .def_property_readonly("mode_name", [](const MapCorrection& c) { return toString(c.mode); },
                             "The mode as text: \"traversable\", \"not_traversable\" or \"unknown\".");
  py::class_<MapCorrections>(m, "MapCorrections",
                             "Operator corrections: polygons in source coordinates, each traversable / "
                             "not_traversable / unknown; stored as GeoJSON.")
      .def(py::init<>())
      .def("add", &MapCorrections::add, py::arg("polygon"), py::arg("mode"), py::arg("note") = "")
      .def("add",
           [](MapCorrections& c, const Polygon2& p, const std::string& mode, const std::string& note) {
             c.add(p, correctionModeFromString(mode), note);
           },
           py::arg("polygon"), py::arg("mode"), py::arg("note") = "",
           "mode: 'traversable', 'not_traversable' or 'unknown'.")
      .def("add",
           [](MapCorrections& c, const VertexArray& v, const std::string& mode, const std::string& note) {
             c.add(polygonFromArray(v), correctionModeFromString(mode), note);
           },
           py::arg("polygon"), py::arg("mode"), py::arg("note") = "")
      .def_property_readonly("corrections", &MapCorrections::corrections)
      .def("__len__", &MapCorrections::size)
      .def("clear", &MapCorrections::clear)
      .def("apply", &MapCorrections::apply, py::arg("map"), py::arg("layer") = "traversability",
           "Writes the corrections into a layer; returns the number of cell writes.")
      .def("to_geojson", &MapCorrections::toGeoJson, "The corrections as GeoJSON text (a FeatureCollection).")
      .def_static("from_geojson", &MapCorrections::fromGeoJson, py::arg("text"), py::arg("source") = "<geojson>",
                  "Parses GeoJSON text; `source` names the input in errors (OSError for malformed JSON, "
                  "ValueError for a bad mode or polygon).")
      .def("save", &MapCorrections::save, py::arg("path"))
      .def_static("load", &MapCorrections::load, py::arg("path"));

  // ---- traversability
  py::class_<TraversabilityConfig> tc(m, "TraversabilityConfig",
                                      "Slope / roughness / step criteria (Wermelinger 2016) and their weights.");
  tc.def(py::init<>())
      .def_readwrite("elevation_layer", &TraversabilityConfig::elevation_layer)
      .def_readwrite("patch_radius_m", &TraversabilityConfig::patch_radius_m)
      .def_readwrite("step_first_radius_m", &TraversabilityConfig::step_first_radius_m)
      .def_readwrite("critical_slope_deg", &TraversabilityConfig::critical_slope_deg)
      .def_readwrite("critical_step_m", &TraversabilityConfig::critical_step_m)
      .def_readwrite("critical_roughness_m", &TraversabilityConfig::critical_roughness_m)
      .def_readwrite("step_critical_cells", &TraversabilityConfig::step_critical_cells)
      .def_readwrite("step_relative_to_plane", &TraversabilityConfig::step_relative_to_plane,
                     "first-window step from the window plane (coarse cells)")
      .def_readwrite("weight_slope", &TraversabilityConfig::weight_slope)
      .def_readwrite("weight_step", &TraversabilityConfig::weight_step)
      .def_readwrite("weight_roughness", &TraversabilityConfig::weight_roughness)
      .def_readwrite("unknown_policy", &TraversabilityConfig::unknown_policy)
      .def_readwrite("min_known_fraction", &TraversabilityConfig::min_known_fraction);
  addConfigYaml(tc);
  py::class_<TraversabilityResult>(m, "TraversabilityResult")
      .def_readonly("cells", &TraversabilityResult::cells)
      .def_readonly("cells_known", &TraversabilityResult::cells_known)
      .def_readonly("corrected_cells", &TraversabilityResult::corrected_cells)
      .def_readonly("time_s", &TraversabilityResult::time_s);
  py::class_<Traversability>(m, "Traversability")
      .def(py::init<TraversabilityConfig>(), py::arg("config") = TraversabilityConfig())
      .def_property_readonly("config", &Traversability::config)
      .def("compute",
           [](const Traversability& t, GridMap& g, const MapCorrections* corrections) {
             py::gil_scoped_release release;
             return t.compute(g, corrections);
           },
           py::arg("map"), py::arg("corrections") = nullptr,
           "Writes layers slope [rad], roughness [m], step_height [m] and traversability [0, 1], then applies "
           "the corrections.");

  // ---- occupancy
  py::class_<OccupancyConfig> oc(m, "OccupancyConfig", "traversability < obstacle_below is an obstacle.");
  oc.def(py::init<>())
      .def_readwrite("traversability_layer", &OccupancyConfig::traversability_layer)
      .def_readwrite("obstacle_below", &OccupancyConfig::obstacle_below)
      .def_readwrite("unknown_as", &OccupancyConfig::unknown_as)
      .def_readwrite("obstacle_layer", &OccupancyConfig::obstacle_layer, "cells >= 0.5 there are obstacles (\"\" = none)");
  addConfigYaml(oc);
  py::class_<OccupancyResult>(m, "OccupancyResult")
      .def_readonly("obstacle_cells", &OccupancyResult::obstacle_cells)
      .def_readonly("free_cells", &OccupancyResult::free_cells)
      .def_readonly("unknown_cells", &OccupancyResult::unknown_cells)
      .def_readonly("unknown_input_cells", &OccupancyResult::unknown_input_cells)
      .def_readonly("forced_obstacle_cells", &OccupancyResult::forced_obstacle_cells)
      .def_readonly("corrected_cells", &OccupancyResult::corrected_cells);
  py::class_<Occupancy>(m, "Occupancy")
      .def(py::init<OccupancyConfig>(), py::arg("config") = OccupancyConfig())
      .def_property_readonly("config", &Occupancy::config)
      .def("compute", &Occupancy::compute, py::arg("map"), py::arg("corrections") = nullptr,
           "Writes layer occupancy: 1 obstacle, 0 free, NaN unknown (unknown_as='unknown'). An operator's "
           "corrections win over the obstacle layer: 'traversable' cells free, 'not_traversable' obstacles.");
}
