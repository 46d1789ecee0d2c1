// Python bindings of the mapping module's obstacle layers (stems for driving, the arm-height
// band for the arm slab test).
#include "bind_common.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mapping/obstacle_layers.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::mapping;

void bind_mapping_obstacles(py::module_& m) {
  py::class_<StemObstacleConfig> sc(m, "StemObstacleConfig", "Drive occupancy = occupancy OR grown stem cells.");
  sc.def(py::init<>())
      .def_readwrite("occupancy_layer", &StemObstacleConfig::occupancy_layer)
      .def_readwrite("stem_layer", &StemObstacleConfig::stem_layer)
      .def_readwrite("output_layer", &StemObstacleConfig::output_layer)
      .def_readwrite("dilation_m", &StemObstacleConfig::dilation_m);
  bindings::addConfigYaml(sc);
  m.def("add_stem_obstacles", &addStemObstacles, py::arg("map"), py::arg("config") = StemObstacleConfig{},
        "Writes config.output_layer (occupancy OR grown stem cells); returns the cells stems added.");
  m.def(
      "mark_stems",
      [](GridMap& map, const Eigen::MatrixXd& stems, const std::string& layer) {
        require(stems.rows() == 0 || stems.cols() == 3, "mark_stems: stems must be an (N, 3) array of x, y, diameter_m");
        std::vector<KnownStem> v(static_cast<std::size_t>(stems.rows()));
        for (Eigen::Index i = 0; i < stems.rows(); ++i) {
          v[static_cast<std::size_t>(i)].position_m = stems.row(i).head<2>().transpose();
          v[static_cast<std::size_t>(i)].diameter_m = stems(i, 2);
        }
        return markStems(map, v, layer);
      },
      py::arg("map"), py::arg("stems"), py::arg("stem_layer") = "stem",
      "Marks the cells inside known stems ((N, 3): x, y, diameter_m; e.g. a stand detection) in stem_layer; "
      "returns the cells newly marked.");

  py::class_<HeightBandObstacleConfig> hc(m, "HeightBandObstacleConfig",
                                          "Arm-height obstacles: returns in a height band above the ground, plus stems.");
  hc.def(py::init<>())
      .def_readwrite("elevation_layer", &HeightBandObstacleConfig::elevation_layer)
      .def_readwrite("stem_layer", &HeightBandObstacleConfig::stem_layer)
      .def_readwrite("output_layer", &HeightBandObstacleConfig::output_layer)
      .def_readwrite("min_height_m", &HeightBandObstacleConfig::min_height_m)
      .def_readwrite("max_height_m", &HeightBandObstacleConfig::max_height_m)
      .def_readwrite("min_points", &HeightBandObstacleConfig::min_points)
      .def_readwrite("dilation_m", &HeightBandObstacleConfig::dilation_m)
      .def_readwrite("unknown_ground_is_obstacle", &HeightBandObstacleConfig::unknown_ground_is_obstacle);
  bindings::addConfigYaml(hc);
  py::class_<HeightBandReport>(m, "HeightBandReport")
      .def_readonly("band_points", &HeightBandReport::band_points)
      .def_readonly("band_cells", &HeightBandReport::band_cells)
      .def_readonly("stem_cells", &HeightBandReport::stem_cells)
      .def_readonly("obstacle_cells", &HeightBandReport::obstacle_cells);
  py::class_<HeightBandObstacles>(m, "HeightBandObstacles")
      .def(py::init<const HeightBandObstacleConfig&>(), py::arg("config") = HeightBandObstacleConfig{})
      .def_property_readonly("config", &HeightBandObstacles::config)
      .def("compute", &HeightBandObstacles::compute, py::arg("cloud"), py::arg("map"),
           "Adds config.output_layer to the map from the cloud's returns in the height band.");
}
