// Python bindings of sylva::mapping. Layers are returned as numpy views (no copy) of
// shape (cells_y, cells_x), row 0 at the smallest y.
#include "bind_common.hpp"
#include "sylva/mapping/grid_map.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::mapping;

// Parts of the mapping bindings, bindings/mapping/bind_mapping_*.cpp, are registered after this.

void bind_mapping(py::module_& /*root*/, py::module_& m) {
  m.doc() = "Layered 2.5D grid maps, elevation, traversability and occupancy.";

  py::class_<GridMap>(m, "GridMap", "Layered 2.5D grid; layers are float32 arrays (cells_y, cells_x), NaN = unknown.")
      .def(py::init<>())
      .def(py::init<const Eigen::Vector2d&, double, int, int>(), py::arg("min_corner_m"), py::arg("resolution_m"),
           py::arg("cells_x"), py::arg("cells_y"))
      .def_static("from_bounds", &GridMap::fromBounds, py::arg("min_m"), py::arg("max_m"), py::arg("resolution_m"))
      .def_property_readonly("resolution", &GridMap::resolution)
      .def_property_readonly("cells_x", &GridMap::cellsX)
      .def_property_readonly("cells_y", &GridMap::cellsY)
      .def_property_readonly("min_corner", &GridMap::minCorner)
      .def_property_readonly("max_corner", &GridMap::maxCorner)
      .def_property_readonly("layers", &GridMap::layerNames, "The layers' names, in insertion order.")
      .def_property("geo_origin", &GridMap::geoOrigin, &GridMap::setGeoOrigin)
      .def_property("crs_wkt", &GridMap::crsWkt, &GridMap::setCrsWkt)
      .def("index", [](const GridMap& g, const Eigen::Vector2d& p) -> py::object {
        CellIndex idx;
        if (!g.index(p, idx)) return py::none();
        return py::make_tuple(idx.x(), idx.y());
      }, py::arg("position"), "Cell (ix, iy) containing the position, or None outside.")
      .def("position", [](const GridMap& g, int ix, int iy) { return g.position(CellIndex(ix, iy)); },
           py::arg("ix"), py::arg("iy"), "Centre of cell (ix, iy).")
      .def("is_inside", &GridMap::isInside, py::arg("position"))
      .def("has", &GridMap::has, py::arg("layer"))
      .def("add", [](GridMap& g, const std::string& name, float fill) { g.add(name, fill); }, py::arg("layer"),
           py::arg("fill") = kUnknown)
      .def("set", [](GridMap& g, const std::string& name, const Layer& data) { g.add(name, data); },
           py::arg("layer"), py::arg("data"), "Adds or replaces a layer from an array of shape (cells_y, cells_x).")
      .def("erase", &GridMap::erase, py::arg("layer"))
      .def("__getitem__", [](GridMap& g, const std::string& name) -> Layer& { return g.get(name); },
           py::return_value_policy::reference_internal, "A writable view of a layer (no copy).")
      .def("__contains__", &GridMap::has)
      .def("at_position", &GridMap::atPosition, py::arg("layer"), py::arg("position"))
      .def("sub_map", &GridMap::subMap, py::arg("min_m"), py::arg("max_m"))
      .def("__repr__", [](const GridMap& g) {
        return "GridMap(" + std::to_string(g.cellsX()) + " x " + std::to_string(g.cellsY()) + " cells at " +
               std::to_string(g.resolution()) + " m, " + std::to_string(g.layerNames().size()) + " layers)";
      });
}
