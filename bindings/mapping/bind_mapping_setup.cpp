// Python bindings of the cloud profile and the parameters chosen from it: CloudProfile,
// profile_cloud, profile_cloud_file, MapSetupRequest, MapSetup, map_config_for,
// apply_config_yaml, diagnose_map, profile_and_map, profile_and_map_file.
#include "bind_common.hpp"
#include "sylva/mapping/cloud_profile.hpp"
#include "sylva/mapping/map_setup.hpp"
#include "sylva/mapping/profile_and_map.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::mapping;

void bind_mapping_setup(py::module_& m) {
  py::enum_<SensorGeometry>(m, "SensorGeometry", "Where the scanner was: above the canopy or on the ground.")
      .value("AIRBORNE", SensorGeometry::Airborne)
      .value("GROUND", SensorGeometry::Ground);

  using P = CloudProfile;
  py::class_<P>(m, "CloudProfile",
                "What a cloud is, measured from it (see sylva/mapping/cloud_profile.hpp for each field).")
      .def(py::init<>())
      .def_readonly("points", &P::points)
      .def_readonly("min_m", &P::min_m)
      .def_readonly("max_m", &P::max_m)
      .def_readonly("column_m", &P::column_m)
      .def_readonly("columns_occupied", &P::columns_occupied)
      .def_readonly("area_m2", &P::area_m2)
      .def_readonly("points_per_m2", &P::points_per_m2)
      .def_readonly("ground_points_per_m2", &P::ground_points_per_m2)
      .def_readonly("ground_fraction", &P::ground_fraction)
      .def_readonly("ground_spacing_m", &P::ground_spacing_m)
      .def_readonly("has_return_numbers", &P::has_return_numbers)
      .def_readonly("multiple_return_fraction", &P::multiple_return_fraction)
      .def_readonly("relief_m", &P::relief_m)
      .def_readonly("slope_p50", &P::slope_p50)
      .def_readonly("slope_p90", &P::slope_p90)
      .def_readonly("z_normalised", &P::z_normalised)
      .def_readonly("normalised_column_fraction", &P::normalised_column_fraction)
      .def_readonly("band_points", &P::band_points)
      .def_readonly("vertical_fraction", &P::vertical_fraction)
      .def_readonly("geometry", &P::geometry)
      .def_readonly("evidence", &P::evidence)
      .def("points_per_cell", &P::pointsPerCell, py::arg("resolution_m"))
      .def("ground_points_per_cell", &P::groundPointsPerCell, py::arg("resolution_m"))
      .def("to_dict", [](const P& p) {
        py::dict d;
        d["points"] = p.points;
        d["min_m"] = std::vector<double>{p.min_m.x(), p.min_m.y(), p.min_m.z()};
        d["max_m"] = std::vector<double>{p.max_m.x(), p.max_m.y(), p.max_m.z()};
        d["column_m"] = p.column_m;
        d["columns_occupied"] = p.columns_occupied;
        d["area_m2"] = p.area_m2;
        d["points_per_m2"] = p.points_per_m2;
        d["ground_points_per_m2"] = p.ground_points_per_m2;
        d["ground_fraction"] = p.ground_fraction;
        d["ground_spacing_m"] = p.ground_spacing_m;
        d["has_return_numbers"] = p.has_return_numbers;
        d["multiple_return_fraction"] = p.multiple_return_fraction;
        d["relief_m"] = p.relief_m;
        d["slope_p50"] = p.slope_p50;
        d["slope_p90"] = p.slope_p90;
        d["z_normalised"] = p.z_normalised;
        d["normalised_column_fraction"] = p.normalised_column_fraction;
        d["band_points"] = p.band_points;
        d["vertical_fraction"] = p.vertical_fraction;
        d["geometry"] = toString(p.geometry);
        d["evidence"] = p.evidence;
        return d;
      }, "Every figure of the profile as a dict (the profile of summary.json).")
      .def("__repr__", [](const P& p) {
        return "CloudProfile(points=" + std::to_string(p.points) + ", points_per_m2=" + std::to_string(p.points_per_m2) +
               ", geometry=" + toString(p.geometry) + ")";
      });

  py::class_<CloudProfileConfig> pc(m, "CloudProfileConfig", "Sampling limits of the cloud profile.");
  pc.def(py::init<>())
      .def_readwrite("max_sample_points", &CloudProfileConfig::max_sample_points)
      .def_readwrite("file_chunk_points", &CloudProfileConfig::file_chunk_points)
      .def_readwrite("read_threads", &CloudProfileConfig::read_threads,
                     "threads decoding the file (ReadOptions.threads; 0: every core)")
      .def("validate", &CloudProfileConfig::validate);

  m.def("profile_cloud", &profileCloud, py::arg("cloud"), py::arg("config") = CloudProfileConfig(),
        py::call_guard<py::gil_scoped_release>(), "Profile of an in-memory sylva.core.PointCloud.");
  m.def("profile_cloud_file", py::overload_cast<const std::string&, const CloudProfileConfig&>(&profileCloudFile), py::arg("path"), py::arg("config") = CloudProfileConfig(),
        py::call_guard<py::gil_scoped_release>(), "Profile of a point cloud file, streamed.");

  py::class_<MapSetupRequest>(m, "MapSetupRequest", "Sensor and resolution asked for (\"auto\" and 0 = from the data).")
      .def(py::init<>())
      .def(py::init([](const std::string& sensor, double resolution_m) {
             MapSetupRequest r;
             r.sensor = sensor;
             r.resolution_m = resolution_m;
             r.validate();
             return r;
           }),
           py::arg("sensor") = "auto", py::arg("resolution_m") = 0.0)
      .def_readwrite("sensor", &MapSetupRequest::sensor, "\"auto\", \"als\", \"mls\" or \"tls\"")
      .def_readwrite("resolution_m", &MapSetupRequest::resolution_m, "0 = the sensor's default")
      .def("validate", &MapSetupRequest::validate);

  py::class_<MapSetup>(m, "MapSetup", "Mapping parameters chosen from a cloud's profile, with the reasons.")
      .def_readonly("config", &MapSetup::config)
      .def_readonly("sensor", &MapSetup::sensor)
      .def_readonly("geometry", &MapSetup::geometry)
      .def_readonly("sensor_from_profile", &MapSetup::sensor_from_profile)
      .def_readonly("choices", &MapSetup::choices);

  m.def("map_config_for", &mapConfigFor, py::arg("profile"), py::arg("request") = MapSetupRequest(),
        "Mapping parameters for a cloud with this profile.");
  m.def("apply_config_yaml", &applyConfigYaml, py::arg("config"), py::arg("yaml_text"), py::arg("source") = "<yaml>",
        "Puts YAML over a MapPipelineConfig in place (the keys it names win) and validates.");
  m.def("diagnose_map", &diagnoseMap, py::arg("result"), py::arg("config"), py::arg("profile") = nullptr,
        "Why a map is empty or mostly unknown and what to do (a list of sentences).");

  py::class_<ProfileAndMapRequest>(m, "ProfileAndMapRequest", "What profile_and_map needs besides the cloud.")
      .def(py::init<>())
      .def_readwrite("setup", &ProfileAndMapRequest::setup)
      .def_readwrite("config_yaml", &ProfileAndMapRequest::config_yaml)
      .def_readwrite("config_source", &ProfileAndMapRequest::config_source)
      .def_readwrite("profile", &ProfileAndMapRequest::profile)
      .def_readwrite("single_pass_max_points", &ProfileAndMapRequest::single_pass_max_points,
                     "A LAZ of at most this many points is decoded once (the profile's pass keeps its "
                     "coordinates, 24 bytes per point); larger ones are streamed twice.");
  py::class_<ProfiledMap>(m, "ProfiledMap", "A map made with parameters from the data: profile, setup, result.")
      .def_readonly("profile", &ProfiledMap::profile)
      .def_readonly("setup", &ProfiledMap::setup)
      .def_readonly("result", &ProfiledMap::result);
  m.def("profile_and_map_file", &profileAndMapFile, py::arg("path"), py::arg("request") = ProfileAndMapRequest(),
        py::arg("corrections") = nullptr, py::arg("progress") = ProgressCallback(),
        py::call_guard<py::gil_scoped_release>(),
        "Profiles the file, chooses the parameters, applies request.config_yaml, maps and diagnoses.");
  m.def("profile_and_map", &profileAndMap, py::arg("cloud"), py::arg("request") = ProfileAndMapRequest(),
        py::arg("corrections") = nullptr, py::arg("progress") = ProgressCallback(),
        py::call_guard<py::gil_scoped_release>(), "profile_and_map_file for an in-memory cloud.");
}
