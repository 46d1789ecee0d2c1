// Python bindings of the mapping module's elevation part: ElevationMapperConfig,
// ElevationReport, ElevationMapper (compute_map, compute_from_file).
#include "bind_common.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mapping/elevation_mapper.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::mapping;

namespace {

PointCloud cloudFromNumpy(const py::array_t<double, py::array::c_style | py::array::forcecast>& xyz) {
  if (xyz.ndim() != 2 || xyz.shape(1) != 3)
    throw InvalidArgument("ElevationMapper.compute_map: xyz must have shape (N, 3)");
  PointMatrix m(xyz.shape(0), 3);
  std::copy(xyz.data(), xyz.data() + xyz.size(), m.data());
  return PointCloud(std::move(m));
}

}  // namespace

void bind_mapping_elevation(py::module_& m) {
  using C = ElevationMapperConfig;
  py::class_<C> cfg(m, "ElevationMapperConfig",
                    "Parameters of the point cloud -> elevation map conversion (defaults: paper, grid_map_pcl; "
                    "see docs/mapping_elevation.md).");
  cfg.def(py::init<>())
      .def_readwrite("resolution_m", &C::resolution_m)
      .def_readwrite("bounds_m", &C::bounds_m, "[] or [min_x, min_y, max_x, max_y] in source coordinates")
      .def_readwrite("needed_box_m", &C::needed_box_m,
                     "[] or [min_x, min_y, max_x, max_y] in source coordinates: the cells whose layers are needed "
                     "(the others unknown); those equal the map made without it")
      .def_readwrite("frame_origin_m", &C::frame_origin_m,
                     "[] or [x, y, z] in source coordinates: origin of the cell lattice and the float frame, the "
                     "same for every tile of a region")
      .def_readwrite("min_points_per_cell", &C::min_points_per_cell)
      .def_readwrite("downsample_voxel_m", &C::downsample_voxel_m, "voxel edge, 0 = off")
      .def_readwrite("outlier_removal", &C::outlier_removal, "\"radius\", \"statistical\" (PCL) or \"none\"")
      .def_readwrite("outlier_radius_m", &C::outlier_radius_m)
      .def_readwrite("outlier_min_neighbors", &C::outlier_min_neighbors)
      .def_readwrite("outlier_mean_k", &C::outlier_mean_k)
      .def_readwrite("outlier_stddev_mul", &C::outlier_stddev_mul)
      .def_readwrite("cluster_tolerance_m", &C::cluster_tolerance_m)
      .def_readwrite("min_cluster_size", &C::min_cluster_size)
      .def_readwrite("max_cluster_size", &C::max_cluster_size)
      .def_readwrite("ground_cluster", &C::ground_cluster, "\"lowest\", \"largest\" or \"highest\"")
      .def_readwrite("ground_estimate", &C::ground_estimate, "\"adaptive\", \"centroid\" or \"low_band\"")
      .def_readwrite("low_band_m", &C::low_band_m)
      .def_readwrite("column_min_height_m", &C::column_min_height_m)
      .def_readwrite("column_max_gap_m", &C::column_max_gap_m)
      .def_readwrite("fill_column_holes", &C::fill_column_holes)
      .def_readwrite("stem_fit", &C::stem_fit, "decide stem vs ground cells from circle fits to the bark")
      .def_readwrite("stem_fit_min_height_m", &C::stem_fit_min_height_m)
      .def_readwrite("stem_fit_max_height_m", &C::stem_fit_max_height_m)
      .def_readwrite("stem_fit_tolerance_m", &C::stem_fit_tolerance_m)
      .def_readwrite("stem_min_radius_m", &C::stem_min_radius_m)
      .def_readwrite("stem_max_radius_m", &C::stem_max_radius_m)
      .def_readwrite("stem_fit_min_inliers", &C::stem_fit_min_inliers)
      .def_readwrite("stem_fit_min_arc_deg", &C::stem_fit_min_arc_deg)
      .def_readwrite("stem_fit_max_interior_fraction", &C::stem_fit_max_interior_fraction)
      .def_readwrite("walls", &C::walls, "layer 'wall': walls of returns from the ground and what they enclose")
      .def_readwrite("wall_min_own_height_m", &C::wall_min_own_height_m)
      .def_readwrite("wall_max_lean_deg", &C::wall_max_lean_deg, "0 = no walls along leaning stems")
      .def_readwrite("ground_filter", &C::ground_filter, "\"envelope\" (ground-based scans) or \"smrf\" (airborne)")
      .def_readwrite("smrf_window_m", &C::smrf_window_m)
      .def_readwrite("smrf_slope", &C::smrf_slope)
      .def_readwrite("smrf_threshold_m", &C::smrf_threshold_m)
      .def_readwrite("smrf_scalar", &C::smrf_scalar)
      .def_readwrite("repair", &C::repair, "\"interpolate\", \"mark\" or \"none\"")
      .def_readwrite("repair_max_slope", &C::repair_max_slope)
      .def_readwrite("repair_gap_m", &C::repair_gap_m)
      .def_readwrite("repair_support_tolerance_m", &C::repair_support_tolerance_m)
      .def_readwrite("repair_envelope_radius_m", &C::repair_envelope_radius_m)
      .def_readwrite("repair_support_max_m", &C::repair_support_max_m)
      .def_readwrite("repair_fill_max_m", &C::repair_fill_max_m)
      .def_readwrite("sparse_ground", &C::sparse_ground)
      .def_readwrite("num_threads", &C::num_threads, "0 = all cores; results do not depend on it")
      .def_readwrite("file_chunk_points", &C::file_chunk_points);
  sylva::bindings::addConfigYaml(cfg);

  py::class_<StemFootprint>(m, "StemFootprint", "A stem cross-section fitted to the bark just above the ground (map frame).")
      .def(py::init<>())
      .def_readonly("center_m", &StemFootprint::center_m)
      .def_readonly("radius_m", &StemFootprint::radius_m)
      .def_readonly("base_z_m", &StemFootprint::base_z_m)
      .def_readonly("inliers", &StemFootprint::inliers)
      .def_readonly("rms_m", &StemFootprint::rms_m)
      .def_readonly("arc_deg", &StemFootprint::arc_deg)
      .def("__repr__", [](const StemFootprint& s) {
        return "StemFootprint(x=" + std::to_string(s.center_m.x()) + ", y=" + std::to_string(s.center_m.y()) +
               ", radius_m=" + std::to_string(s.radius_m) + ")";
      });

  using R = ElevationReport;
  py::class_<R>(m, "ElevationReport", "Timings (s) and counts of one elevation map conversion.")
      .def(py::init<>())
      .def_readonly("read_s", &R::read_s)
      .def_readonly("bucket_s", &R::bucket_s)
      .def_readonly("filter_s", &R::filter_s)
      .def_readonly("cluster_s", &R::cluster_s)
      .def_readonly("repair_s", &R::repair_s)
      .def_readonly("total_s", &R::total_s)
      .def_readonly("points_in", &R::points_in)
      .def_readonly("points_in_bounds", &R::points_in_bounds)
      .def_readonly("points_after_downsampling", &R::points_after_downsampling)
      .def_readonly("points_after_filtering", &R::points_after_filtering)
      .def_readonly("cells", &R::cells)
      .def_readonly("cells_with_points", &R::cells_with_points)
      .def_readonly("cells_below_min_points", &R::cells_below_min_points)
      .def_readonly("cells_with_data", &R::cells_with_data)
      .def_readonly("floating_cells", &R::floating_cells)
      .def_readonly("supported_cells", &R::supported_cells)
      .def_readonly("sparse_ground_cells", &R::sparse_ground_cells)
      .def_readonly("repaired_cells", &R::repaired_cells)
      .def_readonly("object_cells", &R::object_cells)
      .def_readonly("ground_returns", &R::ground_returns)
      .def_readonly("column_cells", &R::column_cells)
      .def_readonly("hole_filled_cells", &R::hole_filled_cells)
      .def_readonly("stem_groups", &R::stem_groups)
      .def_readonly("stem_groups_too_wide", &R::stem_groups_too_wide)
      .def_readonly("stems_fitted", &R::stems_fitted)
      .def_readonly("stem_cells", &R::stem_cells)
      .def_readonly("stem_side_cells", &R::stem_side_cells)
      .def_readonly("wall_cells", &R::wall_cells)
      .def_readonly("wall_interior_cells", &R::wall_interior_cells)
      .def_readonly("wall_leaning_cells", &R::wall_leaning_cells)
      .def_readonly("stem_s", &R::stem_s)
      .def_readonly("stems", &R::stems)
      .def_readonly("peak_memory_bytes", &R::peak_memory_bytes)
      .def_readonly("threads", &R::threads)
      .def("to_dict", [](const R& r) {
        py::dict d;
        d["read_s"] = r.read_s;
        d["bucket_s"] = r.bucket_s;
        d["filter_s"] = r.filter_s;
        d["cluster_s"] = r.cluster_s;
        d["repair_s"] = r.repair_s;
        d["total_s"] = r.total_s;
        d["points_in"] = r.points_in;
        d["points_in_bounds"] = r.points_in_bounds;
        d["points_after_downsampling"] = r.points_after_downsampling;
        d["points_after_filtering"] = r.points_after_filtering;
        d["cells"] = r.cells;
        d["cells_with_points"] = r.cells_with_points;
        d["cells_below_min_points"] = r.cells_below_min_points;
        d["cells_with_data"] = r.cells_with_data;
        d["floating_cells"] = r.floating_cells;
        d["supported_cells"] = r.supported_cells;
        d["sparse_ground_cells"] = r.sparse_ground_cells;
        d["repaired_cells"] = r.repaired_cells;
        d["object_cells"] = r.object_cells;
        d["ground_returns"] = r.ground_returns;
        d["column_cells"] = r.column_cells;
        d["hole_filled_cells"] = r.hole_filled_cells;
        d["stem_groups"] = r.stem_groups;
        d["stem_groups_too_wide"] = r.stem_groups_too_wide;
        d["stems_fitted"] = r.stems_fitted;
        d["stem_cells"] = r.stem_cells;
        d["stem_side_cells"] = r.stem_side_cells;
        d["wall_cells"] = r.wall_cells;
        d["wall_interior_cells"] = r.wall_interior_cells;
        d["wall_leaning_cells"] = r.wall_leaning_cells;
        d["stem_s"] = r.stem_s;
        d["peak_memory_bytes"] = r.peak_memory_bytes;
        d["threads"] = r.threads;
        return d;
      }, "The timings (s) and counts as a dict (the summary.json of sylva map).")
      .def("__repr__", [](const R& r) {
        return "ElevationReport(points_in=" + std::to_string(r.points_in) + ", cells_with_data=" +
               std::to_string(r.cells_with_data) + ", repaired_cells=" + std::to_string(r.repaired_cells) +
               ", total_s=" + std::to_string(r.total_s) + ")";
      });

  py::class_<ElevationMapper>(m, "ElevationMapper",
                              "Point cloud -> elevation map (paper Sec. Mapping). Layers: elevation, elevation_raw, "
                              "point_count, min_z, max_z, cluster_count, ground_spread, ground_repaired.")
      .def(py::init<ElevationMapperConfig>(), py::arg("config") = ElevationMapperConfig{})
      .def_property_readonly("config", &ElevationMapper::config)
      .def(
          "compute_map",
          [](const ElevationMapper& self, const PointCloud& cloud, ElevationReport* report,
             const ProgressCallback& progress) {
            py::gil_scoped_release release;  // the progress wrapper re-acquires the GIL
            return self.computeMap(cloud, report, progress);
          },
          py::arg("cloud"), py::arg("report") = nullptr, py::arg("progress") = nullptr,
          "Elevation map of a sylva.core.PointCloud; pass an ElevationReport to get timings and counts.")
      .def(
          "compute_map",
          [](const ElevationMapper& self, const py::array_t<double, py::array::c_style | py::array::forcecast>& xyz,
             ElevationReport* report, const ProgressCallback& progress) {
            PointCloud cloud = cloudFromNumpy(xyz);
            py::gil_scoped_release release;
            return self.computeMap(cloud, report, progress);
          },
          py::arg("xyz"), py::arg("report") = nullptr, py::arg("progress") = nullptr,
          "Elevation map of an (N, 3) array of points.")
      .def(
          "compute_from_file",
          [](const ElevationMapper& self, const std::string& path, ElevationReport* report,
             const ProgressCallback& progress) {
            py::gil_scoped_release release;
            return self.computeFromFile(path, report, progress);
          },
          py::arg("path"), py::arg("report") = nullptr, py::arg("progress") = nullptr,
          "Elevation map of a point cloud file (LAS, PCD, PLY, XYZ/CSV), streamed in chunks.");
}
