// PCD and PLY through PCL (the only file of sylva::io that includes PCL: PCL compiles are
// slow). Files are read into a pcl::PCLPointCloud2 so that any field layout works (float or
// double coordinates, optional intensity/classification/return/time fields), then converted
// field by field; non-finite points (organised PCD clouds have NaN holes) are dropped and counted.
#include <pcl/PCLPointCloud2.h>
#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "io_detail.hpp"

namespace sylva::io::detail {
namespace {

const pcl::PCLPointField* findField(const pcl::PCLPointCloud2& blob, std::initializer_list<const char*> names) {
  for (const char* name : names) {
    for (const auto& f : blob.fields) {
      if (f.name == name) return &f;
    }
  }
  return nullptr;
}

std::size_t typeSize(std::uint8_t datatype) {
  switch (datatype) {
    case pcl::PCLPointField::INT8:
    case pcl::PCLPointField::UINT8: return 1;
    case pcl::PCLPointField::INT16:
    case pcl::PCLPointField::UINT16: return 2;
    case pcl::PCLPointField::INT32:
    case pcl::PCLPointField::UINT32:
    case pcl::PCLPointField::FLOAT32: return 4;
    case pcl::PCLPointField::FLOAT64: return 8;
    default: return 0;
  }
}

template <class T>
double load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return static_cast<double>(v);
}

double fieldValue(const std::uint8_t* p, std::uint8_t datatype) {
  switch (datatype) {
    case pcl::PCLPointField::INT8: return load<std::int8_t>(p);
    case pcl::PCLPointField::UINT8: return load<std::uint8_t>(p);
    case pcl::PCLPointField::INT16: return load<std::int16_t>(p);
    case pcl::PCLPointField::UINT16: return load<std::uint16_t>(p);
    case pcl::PCLPointField::INT32: return load<std::int32_t>(p);
    case pcl::PCLPointField::UINT32: return load<std::uint32_t>(p);
    case pcl::PCLPointField::FLOAT32: return load<float>(p);
    case pcl::PCLPointField::FLOAT64: return load<double>(p);
    default: return std::numeric_limits<double>::quiet_NaN();
  }
}

std::uint8_t toByte(double v) { return std::isfinite(v) && v >= 0 && v <= 255 ? static_cast<std::uint8_t>(v) : 0; }

// PCL accepts some binary files that are shorter than their header says (the missing part
// then reads as zeros: silent garbage). Check the header against the file size first.
std::size_t plyTypeSize(const std::string& t) {
  if (t == "char" || t == "int8" || t == "uchar" || t == "uint8") return 1;
  if (t == "short" || t == "int16" || t == "ushort" || t == "uint16") return 2;
  if (t == "int" || t == "int32" || t == "uint" || t == "uint32" || t == "float" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

void checkBinarySize(const std::string& path, CloudFormat format) {
  const std::uint64_t file_size = fileSize(path);
  std::ifstream in(path, std::ios::binary);
  std::string line;
  std::uint64_t pos = 0;
  if (format == CloudFormat::Pcd) {
    std::vector<std::uint64_t> sizes, counts;
    std::uint64_t width = 0, height = 1, points = 0;
    bool have_points = false;
    while (std::getline(in, line)) {
      pos += line.size() + 1;
      std::istringstream ls(line);
      std::string key;
      ls >> key;
      if (key == "SIZE") {
        std::uint64_t v;
        while (ls >> v) sizes.push_back(v);
      } else if (key == "COUNT") {
        std::uint64_t v;
        while (ls >> v) counts.push_back(v);
      } else if (key == "WIDTH") {
        ls >> width;
      } else if (key == "HEIGHT") {
        ls >> height;
      } else if (key == "POINTS") {
        have_points = static_cast<bool>(ls >> points);
      } else if (key == "DATA") {
        std::string kind;
        ls >> kind;
        if (have_points && points != width * height) {
          throw IoError(path, static_cast<std::int64_t>(pos - line.size() - 1),
                        "PCD header says POINTS " + std::to_string(points) + " but WIDTH x HEIGHT = " +
                            std::to_string(width * height));
        }
        if (kind != "binary") return;
        std::uint64_t point_size = 0;
        for (std::size_t i = 0; i < sizes.size(); ++i) point_size += sizes[i] * (i < counts.size() ? counts[i] : 1);
        const std::uint64_t n = width * height;
        if (point_size > 0 && (pos > file_size || (file_size - pos) / point_size < n)) {
          throw IoError(path, static_cast<std::int64_t>(file_size),
                        "truncated: the PCD header declares " + std::to_string(n) + " points of " +
                            std::to_string(point_size) + " bytes from byte " + std::to_string(pos) +
                            " but the file ends at byte " + std::to_string(file_size));
        }
        return;
      }
    }
    return;
  }
  // PLY: sum the fixed-size elements that precede any list property.
  bool binary = false;
  std::uint64_t need = 0;
  std::uint64_t element_count = 0, element_size = 0;
  bool sized = true;
  std::string element;
  auto closeElement = [&]() {
    if (sized) need += element_count * element_size;
    element_count = element_size = 0;
  };
  while (std::getline(in, line)) {
    pos += line.size() + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "format") {
      std::string kind;
      ls >> kind;
      binary = kind != "ascii";
    } else if (key == "element") {
      closeElement();
      ls >> element >> element_count;
    } else if (key == "property") {
      std::string type;
      ls >> type;
      const std::size_t sz = plyTypeSize(type);
      if (type == "list" || sz == 0) sized = false;
      element_size += sz;
    } else if (key == "end_header") {
      closeElement();
      if (binary && (pos > file_size || file_size - pos < need)) {
        throw IoError(path, static_cast<std::int64_t>(file_size),
                      "truncated: the PLY header declares elements of " + std::to_string(need) + " bytes from byte " +
                          std::to_string(pos) + " but the file ends at byte " + std::to_string(file_size));
      }
      return;
    }
  }
  throw IoError(path, static_cast<std::int64_t>(pos), "PLY header has no end_header line");
}

}  // namespace

std::unique_ptr<ReaderBase> openPcl(const std::string& path, const ReadOptions& options, CloudFormat format) {
  const char* kind = format == CloudFormat::Pcd ? "PCD" : "PLY";
  checkBinarySize(path, format);  // IoError if missing or shorter than its header says
  pcl::PCLPointCloud2 blob;
  Eigen::Vector4f sensor_origin;
  Eigen::Quaternionf sensor_orientation;
  int rc = -1;
  // PCL reports its own parse errors on stderr; ours carry the file name.
  const auto verbosity = pcl::console::getVerbosityLevel();
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  try {
    if (format == CloudFormat::Pcd) {
      pcl::PCDReader reader;
      int version = 0;
      rc = reader.read(path, blob, sensor_origin, sensor_orientation, version, 0);
    } else {
      pcl::PLYReader reader;
      int version = 0;
      rc = reader.read(path, blob, sensor_origin, sensor_orientation, version, 0);
    }
  } catch (const std::exception& e) {
    pcl::console::setVerbosityLevel(verbosity);
    throw IoError(path, std::string(kind) + " file is malformed: " + e.what());
  }
  pcl::console::setVerbosityLevel(verbosity);
  if (rc < 0) {
    throw IoError(path, std::string("PCL could not read the ") + kind +
                            " file (malformed header, unsupported field type, or data shorter than the header says)");
  }
  const std::uint64_t n = std::uint64_t{blob.width} * blob.height;
  const pcl::PCLPointField* fx = findField(blob, {"x"});
  const pcl::PCLPointField* fy = findField(blob, {"y"});
  const pcl::PCLPointField* fz = findField(blob, {"z"});
  if (n > 0 && (!fx || !fy || !fz)) throw IoError(path, std::string(kind) + " file has no x, y, z fields");
  if (n > 0 && blob.data.size() < n * blob.point_step) {
    throw IoError(path, std::string(kind) + " data holds " + std::to_string(blob.data.size()) + " bytes, " +
                            std::to_string(n) + " points need " + std::to_string(n * blob.point_step));
  }
  const pcl::PCLPointField* fi = findField(blob, {"intensity", "scalar_intensity"});
  const pcl::PCLPointField* fc = findField(blob, {"classification", "scalar_classification", "label"});
  const pcl::PCLPointField* fr = findField(blob, {"return_number", "scalar_return_number"});
  const pcl::PCLPointField* ft = findField(blob, {"gps_time", "timestamp", "time", "scalar_gps_time"});
  for (const pcl::PCLPointField* f : {fx, fy, fz, fi, fc, fr, ft}) {
    if (f && (typeSize(f->datatype) == 0 || f->offset + typeSize(f->datatype) > blob.point_step)) {
      throw IoError(path, std::string(kind) + " field '" + f->name + "' has an unsupported type or lies outside the point");
    }
  }
  const bool attrs = options.read_attributes;
  PointCloud cloud;
  std::vector<double> xyz;
  xyz.reserve(3 * n);
  std::uint64_t dropped = 0;
  for (std::uint64_t i = 0; i < n; ++i) {
    const std::uint8_t* p = blob.data.data() + i * blob.point_step;
    const double x = fieldValue(p + fx->offset, fx->datatype);
    const double y = fieldValue(p + fy->offset, fy->datatype);
    const double z = fieldValue(p + fz->offset, fz->datatype);
    if (!(std::isfinite(x) && std::isfinite(y) && std::isfinite(z))) {
      ++dropped;
      continue;
    }
    xyz.push_back(x);
    xyz.push_back(y);
    xyz.push_back(z);
    if (!attrs) continue;
    if (fi) cloud.intensity.push_back(static_cast<float>(fieldValue(p + fi->offset, fi->datatype)));
    if (fc) cloud.classification.push_back(toByte(fieldValue(p + fc->offset, fc->datatype)));
    if (fr) cloud.return_number.push_back(toByte(fieldValue(p + fr->offset, fr->datatype)));
    if (ft) cloud.timestamp.push_back(fieldValue(p + ft->offset, ft->datatype));
  }
  const std::size_t kept = xyz.size() / 3;
  cloud.xyz() = Eigen::Map<const PointMatrix>(xyz.data(), static_cast<Eigen::Index>(kept), 3);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()), hi = lo;
  if (kept > 0) cloud.bounds(lo, hi);
  if (options.recentre && kept > 0) {
    const Eigen::Vector3d origin = floorOrigin(lo);
    cloud.xyz().rowwise() -= origin.transpose();
    cloud.setOrigin(origin);
  }
  auto reader = std::make_unique<MemoryReader>(path, format, options, std::move(cloud));
  CloudInfo& info = reader->mutableInfo();
  info.point_count = n;
  info.min = lo;
  info.max = hi;
  info.has_intensity = fi != nullptr;
  info.has_classification = fc != nullptr;
  info.has_return_number = fr != nullptr;
  info.has_timestamp = ft != nullptr;
  ReadReport& report = reader->mutableReport();
  report.points_in_header = n;
  report.points_dropped_nonfinite = dropped;
  if (dropped > 0) {
    report.warnings.push_back(path + ": " + std::to_string(dropped) + " points with NaN/inf coordinates dropped");
  }
  return reader;
}

void writePcl(const std::string& path, const PointCloud& cloud, CloudFormat format) {
  checkWritable(cloud, path);
  pcl::PCLPointCloud2 blob;
  std::uint32_t offset = 0;
  auto addField = [&](const char* name, std::uint8_t datatype, std::uint32_t size) {
    pcl::PCLPointField f;
    f.name = name;
    f.offset = offset;
    f.datatype = datatype;
    f.count = 1;
    blob.fields.push_back(f);
    offset += size;
  };
  // Absolute coordinates in double: projected coordinates keep their precision in the file.
  addField("x", pcl::PCLPointField::FLOAT64, 8);
  addField("y", pcl::PCLPointField::FLOAT64, 8);
  addField("z", pcl::PCLPointField::FLOAT64, 8);
  const std::uint32_t at_i = offset;
  if (cloud.hasIntensity()) addField("intensity", pcl::PCLPointField::FLOAT32, 4);
  const std::uint32_t at_c = offset;
  if (cloud.hasClassification()) addField("classification", pcl::PCLPointField::UINT8, 1);
  const std::uint32_t at_r = offset;
  if (cloud.hasReturnNumber()) addField("return_number", pcl::PCLPointField::UINT8, 1);
  const std::uint32_t at_t = offset;
  if (cloud.hasTimestamp()) addField("gps_time", pcl::PCLPointField::FLOAT64, 8);
  const std::size_t n = cloud.size();
  blob.point_step = offset;
  blob.width = static_cast<std::uint32_t>(n);
  blob.height = 1;
  blob.row_step = blob.point_step * blob.width;
  blob.is_dense = true;
  blob.data.assign(n * blob.point_step, 0);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t* p = blob.data.data() + i * blob.point_step;
    for (int a = 0; a < 3; ++a) {
      const double v = cloud.xyz()(static_cast<Eigen::Index>(i), a) + cloud.origin()[a];
      std::memcpy(p + 8 * a, &v, 8);
    }
    if (cloud.hasIntensity()) std::memcpy(p + at_i, &cloud.intensity[i], 4);
    if (cloud.hasClassification()) p[at_c] = cloud.classification[i];
    if (cloud.hasReturnNumber()) p[at_r] = cloud.return_number[i];
    if (cloud.hasTimestamp()) std::memcpy(p + at_t, &cloud.timestamp[i], 8);
  }
  int rc = -1;
  try {
    if (format == CloudFormat::Pcd) {
      pcl::PCDWriter writer;
      rc = writer.writeBinary(path, blob);
    } else {
      pcl::PLYWriter writer;
      rc = writer.writeBinary(path, blob, Eigen::Vector4f::Zero(), Eigen::Quaternionf::Identity(), false);
    }
  } catch (const std::exception& e) {
    throw IoError(path, std::string("PCL could not write the file: ") + e.what());
  }
  if (rc < 0) throw IoError(path, "PCL could not write the file");
}

}  // namespace sylva::io::detail
