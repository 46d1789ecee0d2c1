// Python bindings of sylva::io: point cloud files (LAS, LAZ, PCD, PLY, XYZ/CSV).
#include <pybind11/functional.h>
#include <pybind11/numpy.h>

#include <array>
#include <cstring>
#include <optional>

#include "bind_common.hpp"
#include "sylva/io/convert.hpp"
#include "sylva/io/las_fields.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::io;

namespace {

using XyBox = std::optional<std::array<double, 4>>;  // (min_x, min_y, max_x, max_y)

Eigen::AlignedBox2d toBox(const std::array<double, 4>& b) {
  return Eigen::AlignedBox2d(Eigen::Vector2d(b[0], b[1]), Eigen::Vector2d(b[2], b[3]));
}

ReadOptions makeReadOptions(const std::optional<ReadOptions>& options, std::optional<bool> recentre,
                            std::optional<bool> read_attributes, std::optional<std::size_t> chunk_points,
                            const XyBox& xy_box = std::nullopt, std::optional<std::size_t> threads = std::nullopt) {
  ReadOptions o = options.value_or(ReadOptions{});
  if (recentre) o.recentre = *recentre;
  if (read_attributes) o.read_attributes = *read_attributes;
  if (chunk_points) o.chunk_points = *chunk_points;
  if (xy_box) o.xy_box = toBox(*xy_box);
  if (threads) o.threads = *threads;
  o.validate();
  return o;
}

template <class T>
py::array_t<T> toNumpy(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  if (!v.empty()) std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(T));
  return a;
}

}  // namespace

void bind_io(py::module_& /*root*/, py::module_& m) {
  m.doc() = "Point cloud files: LAS 1.0-1.4 and LAZ (own codecs), PCD and PLY (PCL), XYZ/CSV text.";

  py::enum_<CloudFormat>(m, "CloudFormat")
      .value("LAS", CloudFormat::Las)
      .value("LAZ", CloudFormat::Laz)
      .value("PCD", CloudFormat::Pcd)
      .value("PLY", CloudFormat::Ply)
      .value("XYZ", CloudFormat::Xyz)
      .value("CSV", CloudFormat::Csv)
      .value("UNKNOWN", CloudFormat::Unknown);

  py::class_<ReadOptions> ro(m, "ReadOptions", "Options of the point cloud readers.");
  ro.def(py::init<>())
      .def_readwrite("recentre", &ReadOptions::recentre)
      .def_readwrite("read_attributes", &ReadOptions::read_attributes)
      .def_readwrite("chunk_points", &ReadOptions::chunk_points)
      .def_readwrite("threads", &ReadOptions::threads)
      .def_property(
          "xy_box",
          [](const ReadOptions& o) -> XyBox {
            if (o.xy_box.isEmpty()) return std::nullopt;
            return std::array<double, 4>{o.xy_box.min().x(), o.xy_box.min().y(), o.xy_box.max().x(),
                                         o.xy_box.max().y()};
          },
          [](ReadOptions& o, const XyBox& b) {
            o.xy_box.setEmpty();
            if (b) o.xy_box = toBox(*b);
          },
          "(min_x, min_y, max_x, max_y) in absolute coordinates, or None for every point");
  bindings::addConfigYaml(ro);

  py::class_<ReadReport>(m, "ReadReport", "What a read found: counts, dropped points and warnings.")
      .def_readonly("path", &ReadReport::path)
      .def_readonly("format", &ReadReport::format)
      .def_readonly("points_in_header", &ReadReport::points_in_header)
      .def_readonly("points_read", &ReadReport::points_read)
      .def_readonly("points_dropped_nonfinite", &ReadReport::points_dropped_nonfinite)
      .def_readonly("points_outside_box", &ReadReport::points_outside_box)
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
      .def_readonly("las_generating_software", &CloudInfo::las_generating_software)
      .def_readonly("laz_compressor", &CloudInfo::laz_compressor)
      .def_readonly("laz_items", &CloudInfo::laz_items)
      .def_readonly("laz_chunks", &CloudInfo::laz_chunks);

  m.def("detect_format", &detectFormat, py::arg("path"),
        "Format by content (magic bytes, header text); the extension only breaks ties.");
  m.def("format_from_extension", &formatFromExtension, py::arg("path"));
  m.def("format_name", &formatName, py::arg("format"), "\"las\", \"laz\", \"pcd\", \"ply\", \"xyz\", \"csv\" or \"unknown\".");

  // Iteration yields chunks of the reader's own chunk_points (ReadOptions), the size its
  // whole-file reads use, so a caller picks the chunk size once, where the reader is opened.
  py::class_<PointCloudReader>(m, "PointCloudReader",
                               "Streaming reader of a point cloud file (format by content).\n\n"
                               "PointCloudReader(path, options=None, recentre=None, read_attributes=None, "
                               "chunk_points=None, xy_box=None, threads=None): the keyword arguments override "
                               "the fields of options (ReadOptions); xy_box is (min_x, min_y, max_x, max_y) in "
                               "absolute coordinates (m). Iterating the reader yields PointCloud chunks of "
                               "options.chunk_points points (the last one shorter) until the end of the file; "
                               "read_chunk(n) reads n at most. OSError on a bad or unsupported file or "
                               "malformed data, ValueError on invalid options.")
      .def(py::init([](const std::string& path, const std::optional<ReadOptions>& options,
                       std::optional<bool> recentre, std::optional<bool> read_attributes,
                       std::optional<std::size_t> chunk_points, const XyBox& xy_box,
                       std::optional<std::size_t> threads) {
             return PointCloudReader::open(
                 path, makeReadOptions(options, recentre, read_attributes, chunk_points, xy_box, threads));
           }),
           py::arg("path"), py::arg("options") = py::none(), py::arg("recentre") = py::none(),
           py::arg("read_attributes") = py::none(), py::arg("chunk_points") = py::none(),
           py::arg("xy_box") = py::none(), py::arg("threads") = py::none())
      .def_property_readonly("info", &PointCloudReader::info, py::return_value_policy::reference_internal)
      .def_property_readonly("report", &PointCloudReader::report, py::return_value_policy::reference_internal)
      .def_property_readonly(
          "options", [](const PointCloudReader& r) { return r.options(); },
          "A copy of the ReadOptions the reader was opened with (chunk_points: the iteration's chunk size).")
      .def(
          "read_chunk",
          [](PointCloudReader& r, std::optional<std::size_t> max_points_arg) -> std::optional<PointCloud> {
            const std::size_t max_points = max_points_arg.value_or(r.options().chunk_points);
            require(max_points > 0, "PointCloudReader.read_chunk: max_points must be > 0 (None = options.chunk_points)");
            PointCloud c;
            std::size_t n;
            {
              py::gil_scoped_release release;
              n = r.readChunk(c, max_points);
            }
            if (n == 0) return std::nullopt;
            return c;
          },
          py::arg("max_points") = py::none(),
          "The next chunk of at most max_points points (None: options.chunk_points) as a PointCloud "
          "(origin = info.origin), or None at the end. ValueError for max_points 0, OSError on malformed data.")
      .def("__iter__", [](py::object self) { return self; })
      .def("__next__",
           [](PointCloudReader& r) {
             PointCloud c;
             std::size_t n;
             {
               py::gil_scoped_release release;
               n = r.readChunk(c, r.options().chunk_points);
             }
             if (n == 0) throw py::stop_iteration();
             return c;
           })
      .def("__enter__", [](py::object self) { return self; })
      .def("__exit__", [](PointCloudReader&, py::args) { return false; });

  m.def(
      "read_point_cloud",
      [](const std::string& path, std::optional<bool> recentre, std::optional<bool> read_attributes,
         const std::optional<ReadOptions>& options, const XyBox& xy_box, std::optional<std::size_t> threads) {
        const ReadOptions o = makeReadOptions(options, recentre, read_attributes, std::nullopt, xy_box, threads);
        py::gil_scoped_release release;
        return readPointCloud(path, o);
      },
      py::arg("path"), py::arg("recentre") = py::none(), py::arg("read_attributes") = py::none(),
      py::arg("options") = py::none(), py::arg("xy_box") = py::none(), py::arg("threads") = py::none(),
      "Reads a whole file (LAS/LAZ/PCD/PLY/XYZ/CSV by content). OSError on bad input or an empty cloud.");
  m.def(
      "read_point_cloud_with_report",
      [](const std::string& path, std::optional<bool> recentre, std::optional<bool> read_attributes,
         const std::optional<ReadOptions>& options, const XyBox& xy_box, std::optional<std::size_t> threads) {
        const ReadOptions o = makeReadOptions(options, recentre, read_attributes, std::nullopt, xy_box, threads);
        ReadReport report;
        PointCloud cloud;
        {
          py::gil_scoped_release release;
          cloud = readPointCloud(path, o, &report);
        }
        return py::make_tuple(std::move(cloud), report);
      },
      py::arg("path"), py::arg("recentre") = py::none(), py::arg("read_attributes") = py::none(),
      py::arg("options") = py::none(), py::arg("xy_box") = py::none(), py::arg("threads") = py::none(),
      "Like read_point_cloud, returns (cloud, ReadReport).");
  m.def(
      "read_las_fields",
      [](const std::string& path, const XyBox& xy_box, std::optional<std::size_t> threads) {
        const ReadOptions o = makeReadOptions(std::nullopt, std::nullopt, std::nullopt, std::nullopt, xy_box, threads);
        LasPointFields f;
        {
          py::gil_scoped_release release;
          f = readLasPointFields(path, o);
        }
        py::dict d;
        d["point_format"] = f.point_format;
        d["scale"] = f.scale;
        d["offset"] = f.offset;
        d["X"] = toNumpy(f.X);
        d["Y"] = toNumpy(f.Y);
        d["Z"] = toNumpy(f.Z);
        d["intensity"] = toNumpy(f.intensity);
        d["return_number"] = toNumpy(f.return_number);
        d["number_of_returns"] = toNumpy(f.number_of_returns);
        d["classification"] = toNumpy(f.classification);
        d["classification_flags"] = toNumpy(f.classification_flags);
        d["scanner_channel"] = toNumpy(f.scanner_channel);
        d["scan_direction_flag"] = toNumpy(f.scan_direction_flag);
        d["edge_of_flight_line"] = toNumpy(f.edge_of_flight_line);
        d["scan_angle"] = toNumpy(f.scan_angle);
        d["user_data"] = toNumpy(f.user_data);
        d["point_source_id"] = toNumpy(f.point_source_id);
        if (!f.gps_time.empty() || f.size() == 0) d["gps_time"] = toNumpy(f.gps_time);
        if (!f.red.empty()) {
          d["red"] = toNumpy(f.red);
          d["green"] = toNumpy(f.green);
          d["blue"] = toNumpy(f.blue);
        }
        if (!f.nir.empty()) d["nir"] = toNumpy(f.nir);
        auto extra = toNumpy(f.extra_bytes);
        d["extra_bytes"] = extra.reshape({static_cast<py::ssize_t>(f.size()),
                                          static_cast<py::ssize_t>(f.extra_bytes_per_point)});
        return d;
      },
      py::arg("path"), py::arg("xy_box") = py::none(), py::arg("threads") = py::none(),
      "Every field of a LAS/LAZ file's point records as numpy arrays (stored integers X/Y/Z, "
      "intensity, returns, classification and flags, scan angle, user data, point source, GPS time, "
      "RGB, NIR, extra bytes). OSError for other formats or bad input.");

  py::class_<ConvertReport>(m, "ConvertReport", "What convert_point_cloud did.")
      .def_readonly("input_format", &ConvertReport::input_format)
      .def_readonly("output_format", &ConvertReport::output_format)
      .def_readonly("points_read", &ConvertReport::points_read)
      .def_readonly("points_written", &ConvertReport::points_written)
      .def_readonly("record_copy", &ConvertReport::record_copy)
      .def_readonly("warnings", &ConvertReport::warnings);
  m.def(
      "convert_point_cloud",
      [](const std::string& input, const std::string& output, std::optional<CloudFormat> format,
         const XyBox& xy_box, std::optional<std::size_t> threads, std::optional<int> las_point_format,
         std::optional<std::uint32_t> laz_chunk_size,
         const std::optional<std::function<void(std::uint64_t, std::uint64_t)>>& progress) {
        ConvertOptions o;
        if (format) o.format = *format;
        o.read = makeReadOptions(std::nullopt, std::nullopt, std::nullopt, std::nullopt, xy_box, threads);
        if (las_point_format) o.write.las_point_format = *las_point_format;
        if (laz_chunk_size) o.write.laz_chunk_size = *laz_chunk_size;
        ConvertProgress cb;
        if (progress) {
          cb = [&progress](std::uint64_t done, std::uint64_t total) {
            py::gil_scoped_acquire gil;
            (*progress)(done, total);
          };
        }
        py::gil_scoped_release release;
        return convertPointCloud(input, output, o, cb);
      },
      py::arg("input"), py::arg("output"), py::arg("format") = py::none(), py::arg("xy_box") = py::none(),
      py::arg("threads") = py::none(), py::arg("las_point_format") = py::none(),
      py::arg("laz_chunk_size") = py::none(), py::arg("progress") = py::none(),
      "Converts a point cloud file; LAS/LAZ to LAS/LAZ copies every point record unchanged. "
      "progress(points_done, points_total) is called after each block.");

  py::class_<WriteOptions>(m, "WriteOptions", "Options of the point cloud writers.")
      .def(py::init<>())
      .def_readwrite("format", &WriteOptions::format)
      .def_readwrite("las_point_format", &WriteOptions::las_point_format)
      .def_readwrite("las_scale", &WriteOptions::las_scale)
      .def_readwrite("crs_wkt", &WriteOptions::crs_wkt)
      .def_readwrite("las_system_identifier", &WriteOptions::las_system_identifier)
      .def_readwrite("las_generating_software", &WriteOptions::las_generating_software)
      .def_readwrite("laz_chunk_size", &WriteOptions::laz_chunk_size)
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

  py::class_<LasWriter>(m, "LasWriter", "Streaming LAS/LAZ writer (header patched at close).")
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
