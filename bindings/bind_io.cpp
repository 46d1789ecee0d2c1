// Python bindings of sylva::io: point cloud files (LAS, PCD, PLY, XYZ/CSV).
#include <optional>

#include "bind_common.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::io;

namespace {

ReadOptions makeReadOptions(const std::optional<ReadOptions>& options, std::optional<bool> recentre,
                            std::optional<bool> read_attributes, std::optional<std::size_t> chunk_points) {
  ReadOptions o = options.value_or(ReadOptions{});
  if (recentre) o.recentre = *recentre;
  if (read_attributes) o.read_attributes = *read_attributes;
  if (chunk_points) o.chunk_points = *chunk_points;
  o.validate();
  return o;
}

}  // namespace

void bind_io(py::module_& /*root*/, py::module_& m) {
  m.doc() = "Point cloud files: LAS 1.0-1.4 (own reader/writer), PCD and PLY (PCL), XYZ/CSV text.";

  py::enum_<CloudFormat>(m, "CloudFormat")
      .value("LAS", CloudFormat::Las)
      .value("PCD", CloudFormat::Pcd)
      .value("PLY", CloudFormat::Ply)
      .value("XYZ", CloudFormat::Xyz)
      .value("CSV", CloudFormat::Csv)
      .value("UNKNOWN", CloudFormat::Unknown);

  py::class_<ReadOptions> ro(m, "ReadOptions", "Options of the point cloud readers.");
  ro.def(py::init<>())
      .def_readwrite("recentre", &ReadOptions::recentre)
      .def_readwrite("read_attributes", &ReadOptions::read_attributes)
      .def_readwrite("chunk_points", &ReadOptions::chunk_points);
  bindings::addConfigYaml(ro);

  py::class_<ReadReport>(m, "ReadReport", "What a read found: counts, dropped points and warnings.")
      .def_readonly("path", &ReadReport::path)
      .def_readonly("format", &ReadReport::format)
      .def_readonly("points_in_header", &ReadReport::points_in_header)
      .def_readonly("points_read", &ReadReport::points_read)
      .def_readonly("points_dropped_nonfinite", &ReadReport::points_dropped_nonfinite)
      .def_readonly("warnings", &ReadReport::warnings)
      .def("__repr__", [](const ReadReport& r) {
        return "ReadReport(path='" + r.path + "', format=" + formatName(r.format) +
               ", points_in_header=" + std::to_string(r.points_in_header) +
               ", points_read=" + std::to_string(r.points_read) +
               ", points_dropped_nonfinite=" + std::to_string(r.points_dropped_nonfinite) +
               ", warnings=" + std::to_string(r.warnings.size()) + ")";
      });

  py::class_<CloudInfo>(m, "CloudInfo", "Header facts of a point cloud file (bounds in absolute coordinates).")
      .def_readonly("format", &CloudInfo::format)
      .def_readonly("point_count", &CloudInfo::point_count)
      .def_readonly("point_count_known", &CloudInfo::point_count_known)
      .def_readonly("min", &CloudInfo::min)
      .def_readonly("max", &CloudInfo::max)
      .def_readonly("origin", &CloudInfo::origin)
      .def_readonly("crs_wkt", &CloudInfo::crs_wkt)
      .def_readonly("has_intensity", &CloudInfo::has_intensity)
      .def_readonly("has_classification", &CloudInfo::has_classification)
      .def_readonly("has_return_number", &CloudInfo::has_return_number)
      .def_readonly("has_timestamp", &CloudInfo::has_timestamp)
      .def_readonly("las_version_major", &CloudInfo::las_version_major)
      .def_readonly("las_version_minor", &CloudInfo::las_version_minor)
      .def_readonly("las_point_format", &CloudInfo::las_point_format)
      .def_readonly("las_record_length", &CloudInfo::las_record_length)
      .def_readonly("las_extra_bytes", &CloudInfo::las_extra_bytes)
      .def_readonly("las_has_geotiff_keys", &CloudInfo::las_has_geotiff_keys)
      .def_readonly("las_scale", &CloudInfo::las_scale)
      .def_readonly("las_offset", &CloudInfo::las_offset)
      .def_readonly("las_system_identifier", &CloudInfo::las_system_identifier)
      .def_readonly("las_generating_software", &CloudInfo::las_generating_software);

  m.def("detect_format", &detectFormat, py::arg("path"),
        "Format by content (magic bytes, header text); the extension only breaks ties.");
  m.def("format_from_extension", &formatFromExtension, py::arg("path"));

  py::class_<PointCloudReader>(m, "PointCloudReader",
                               "Streaming reader; iterate it for chunks (PointCloud objects).")
      .def(py::init([](const std::string& path, const std::optional<ReadOptions>& options,
                       std::optional<bool> recentre, std::optional<bool> read_attributes,
                       std::optional<std::size_t> chunk_points) {
             return PointCloudReader::open(path, makeReadOptions(options, recentre, read_attributes, chunk_points));
           }),
           py::arg("path"), py::arg("options") = py::none(), py::arg("recentre") = py::none(),
           py::arg("read_attributes") = py::none(), py::arg("chunk_points") = py::none())
      .def_property_readonly("info", &PointCloudReader::info, py::return_value_policy::reference_internal)
      .def_property_readonly("report", &PointCloudReader::report, py::return_value_policy::reference_internal)
      .def(
          "read_chunk",
          [](PointCloudReader& r, std::size_t max_points) -> std::optional<PointCloud> {
            PointCloud c;
            std::size_t n;
            {
              py::gil_scoped_release release;
              n = r.readChunk(c, max_points);
            }
            if (n == 0) return std::nullopt;
            return c;
          },
          py::arg("max_points") = std::size_t{1} << 20, "The next chunk, or None at the end.")
      .def("__iter__", [](py::object self) { return self; })
      .def("__next__",
           [](PointCloudReader& r) {
             PointCloud c;
             std::size_t n;
             {
               py::gil_scoped_release release;
               n = r.readChunk(c, std::size_t{1} << 20);
             }
             if (n == 0) throw py::stop_iteration();
             return c;
           })
      .def("__enter__", [](py::object self) { return self; })
      .def("__exit__", [](PointCloudReader&, py::args) { return false; });

  m.def(
      "read_point_cloud",
      [](const std::string& path, std::optional<bool> recentre, std::optional<bool> read_attributes,
         const std::optional<ReadOptions>& options) {
        const ReadOptions o = makeReadOptions(options, recentre, read_attributes, std::nullopt);
        py::gil_scoped_release release;
        return readPointCloud(path, o);
      },
      py::arg("path"), py::arg("recentre") = py::none(), py::arg("read_attributes") = py::none(),
      py::arg("options") = py::none(),
      "Reads a whole file (LAS/PCD/PLY/XYZ/CSV by content). OSError on bad input or an empty cloud.");
  m.def(
      "read_point_cloud_with_report",
      [](const std::string& path, std::optional<bool> recentre, std::optional<bool> read_attributes,
         const std::optional<ReadOptions>& options) {
        const ReadOptions o = makeReadOptions(options, recentre, read_attributes, std::nullopt);
        ReadReport report;
        PointCloud cloud;
        {
          py::gil_scoped_release release;
          cloud = readPointCloud(path, o, &report);
        }
        return py::make_tuple(std::move(cloud), report);
      },
      py::arg("path"), py::arg("recentre") = py::none(), py::arg("read_attributes") = py::none(),
      py::arg("options") = py::none(), "Like read_point_cloud, returns (cloud, ReadReport).");

  py::class_<WriteOptions>(m, "WriteOptions", "Options of the point cloud writers.")
      .def(py::init<>())
      .def_readwrite("format", &WriteOptions::format)
      .def_readwrite("las_point_format", &WriteOptions::las_point_format)
      .def_readwrite("las_scale", &WriteOptions::las_scale)
      .def_readwrite("crs_wkt", &WriteOptions::crs_wkt)
      .def_readwrite("las_system_identifier", &WriteOptions::las_system_identifier)
      .def_readwrite("las_generating_software", &WriteOptions::las_generating_software)
      .def("validate", &WriteOptions::validate);

  m.def(
      "write_point_cloud",
      [](const std::string& path, const PointCloud& cloud, std::optional<CloudFormat> format,
         std::optional<int> las_point_format, std::optional<Eigen::Vector3d> las_scale,
         std::optional<std::string> crs_wkt, const std::optional<WriteOptions>& options) {
        WriteOptions o = options.value_or(WriteOptions{});
        if (format) o.format = *format;
        if (las_point_format) o.las_point_format = *las_point_format;
        if (las_scale) o.las_scale = *las_scale;
        if (crs_wkt) o.crs_wkt = *crs_wkt;
        py::gil_scoped_release release;
        writePointCloud(path, cloud, o);
      },
      py::arg("path"), py::arg("cloud"), py::arg("format") = py::none(), py::arg("las_point_format") = py::none(),
      py::arg("las_scale") = py::none(), py::arg("crs_wkt") = py::none(), py::arg("options") = py::none(),
      "Writes a cloud in absolute coordinates; the format comes from the extension unless given.");

  py::class_<LasWriter>(m, "LasWriter", "Streaming LAS writer (header patched at close).")
      .def(py::init<>())
      .def(py::init([](const std::string& path, const std::optional<WriteOptions>& options,
                       const Eigen::Vector3d& origin) {
             auto w = std::make_unique<LasWriter>();
             w->open(path, options.value_or(WriteOptions{}), origin);
             return w;
           }),
           py::arg("path"), py::arg("options") = py::none(), py::arg("origin") = Eigen::Vector3d::Zero())
      .def("open", &LasWriter::open, py::arg("path"), py::arg("options"), py::arg("origin"))
      .def("write", &LasWriter::write, py::arg("chunk"))
      .def("close", &LasWriter::close)
      .def_property_readonly("is_open", &LasWriter::isOpen)
      .def_property_readonly("points_written", &LasWriter::pointsWritten)
      .def("__enter__", [](py::object self) { return self; })
      .def("__exit__", [](LasWriter& w, py::args) {
        w.close();
        return false;
      });
}
