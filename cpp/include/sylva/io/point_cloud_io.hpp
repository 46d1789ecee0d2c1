#pragma once
// Point cloud files: LAS 1.0-1.4 (own reader and writer, point formats 0-10), LAZ (LASzip-
// compressed LAS, own codec: Debian 12 has no LASzip library), PCD and PLY (through PCL, kept
// out of this header), XYZ/CSV text. The format is chosen by content (magic bytes, header
// text); the extension only breaks ties. Readers stream in chunks;
// bad input gives an IoError naming the file and the byte offset, never a crash and never
// silent garbage. Non-finite points (text, PCD, PLY) are dropped and counted in ReadReport.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/point_cloud.hpp"

namespace sylva::io {

enum class CloudFormat { Las, Laz, Pcd, Ply, Xyz, Csv, Unknown };

/// "las", "laz", "pcd", "ply", "xyz", "csv", "unknown".
const char* formatName(CloudFormat format);
/// Format from a file name's extension (.las, .laz, .pcd, .ply, .xyz/.txt/.pts, .csv), else Unknown.
CloudFormat formatFromExtension(const std::string& path);

struct ReadOptions {
  /// Subtract an origin and report it in PointCloud::origin(): LAS uses the header min corner
  /// floored to whole metres (the header offset if the bounds are unusable); PCD/PLY the floored
  /// min of the points; XYZ/CSV the floored first finite point (streaming cannot know the min).
  /// Projected coordinates (UTM, ~5e6 m) then keep sub-millimetre precision even in float.
  bool recentre = true;
  /// Intensity, classification, return number and GPS time when the format has them.
  bool read_attributes = true;
  /// Points per chunk for streaming and the decode block size (1 Mi points = 28 MB of LAS 1.2
  /// format-1 records: large enough for full disk speed, small enough for the cache).
  std::size_t chunk_points = std::size_t{1} << 20;
  /// Keep only the points whose absolute x and y lie in this closed box; empty (the default)
  /// keeps all. LAS/LAZ test each record before decoding the rest of it and skip a file whose
  /// header bounds miss the box; other formats filter after reading.
  Eigen::AlignedBox2d xy_box;
  /// Threads decoding LAZ chunks; 0 = every core. The result does not depend on it.
  std::size_t threads = 0;

  void visitFields(FieldVisitor& v) {
    v.field("recentre", recentre);
    v.field("read_attributes", read_attributes);
    v.field("chunk_points", chunk_points);
    // The box as [min_x, min_y, max_x, max_y]; [] = no filter.
    std::vector<double> box;
    if (!xy_box.isEmpty()) box = {xy_box.min().x(), xy_box.min().y(), xy_box.max().x(), xy_box.max().y()};
    v.field("xy_box", box);
    require(box.empty() || box.size() == 4, "ReadOptions.xy_box must be [] or [min_x, min_y, max_x, max_y]");
    xy_box.setEmpty();
    if (box.size() == 4) xy_box = Eigen::AlignedBox2d(Eigen::Vector2d(box[0], box[1]), Eigen::Vector2d(box[2], box[3]));
    v.field("threads", threads);
  }
  void validate() const {
    require(chunk_points > 0, "ReadOptions.chunk_points must be > 0");
    require(xy_box.isEmpty() || (xy_box.min().allFinite() && xy_box.max().allFinite()),
            "ReadOptions.xy_box must be empty or have finite corners");
  }
};

struct ReadReport {
  std::string path;
  CloudFormat format = CloudFormat::Unknown;
  std::uint64_t points_in_header = 0;  ///< count the header claims (0 for XYZ/CSV, which have none)
  std::uint64_t points_read = 0;       ///< points delivered to the caller
  std::uint64_t points_dropped_nonfinite = 0;
  std::uint64_t points_outside_box = 0;  ///< read but outside ReadOptions::xy_box
  std::vector<std::string> warnings;
};

struct CloudInfo {
  CloudFormat format = CloudFormat::Unknown;
  /// Points in the file (LAS/PCD/PLY: from the header; XYZ/CSV: 0 and point_count_known false).
  std::uint64_t point_count = 0;
  bool point_count_known = true;
  /// Bounds in absolute coordinates (LAS: from the header; PCD/PLY: of the finite points;
  /// XYZ/CSV: NaN, unknown before reading).
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
  /// Subtracted from every coordinate the reader delivers (zero when recentre is false).
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  /// OGC WKT of the coordinate system (LAS: VLR/EVLR "LASF_Projection" 2112), or empty.
  std::string crs_wkt;
  bool has_intensity = false;
  bool has_classification = false;
  bool has_return_number = false;
  bool has_timestamp = false;
  // LAS only.
  int las_version_major = 0;
  int las_version_minor = 0;
  int las_point_format = -1;
  int las_record_length = 0;  ///< bytes per point record as stored
  int las_extra_bytes = 0;    ///< record bytes beyond the format's standard size (skipped)
  bool las_has_geotiff_keys = false;  ///< GeoKeyDirectory VLR present (not converted to WKT)
  Eigen::Vector3d las_scale = Eigen::Vector3d::Ones();
  Eigen::Vector3d las_offset = Eigen::Vector3d::Zero();
  std::string las_system_identifier;
  std::string las_generating_software;
  // LAZ only.
  std::string laz_compressor;  ///< "point-wise chunked" (formats 0-5) or "layered chunked" (6-10)
  std::string laz_items;       ///< items and versions of the laszip VLR, e.g. "POINT10 v2, GPSTIME11 v2"
  std::uint64_t laz_chunks = 0;
};

/// Format by content (LAS magic, LAZ = LAS magic with the compression bits in the point format
/// byte, "ply" line, PCD header keys, printable text with or without commas); the extension
/// decides only when the content does not (empty or unknown binary file).
/// IoError if the file cannot be opened.
CloudFormat detectFormat(const std::string& path);

/// Streaming reader. LAS, LAZ and XYZ/CSV stream from disk (LAZ decodes chunks in parallel);
/// PCD/PLY are loaded whole through PCL and then served in chunks.
class PointCloudReader {
 public:
  /// Detects the format and reads the header; IoError on a bad or unsupported file.
  static std::unique_ptr<PointCloudReader> open(const std::string& path, const ReadOptions& options = {});
  virtual ~PointCloudReader();
  PointCloudReader(const PointCloudReader&) = delete;
  PointCloudReader& operator=(const PointCloudReader&) = delete;

  virtual const CloudInfo& info() const = 0;
  /// Replaces out's content with up to max_points next points (origin = info().origin);
  /// returns the number delivered, 0 at the end. IoError on malformed data.
  virtual std::size_t readChunk(PointCloud& out, std::size_t max_points) = 0;
  virtual const ReadReport& report() const = 0;

 protected:
  PointCloudReader() = default;
};

/// Reads a whole file. IoError on bad input, including an empty cloud (no points, or no
/// finite points). Warnings are logged and, when report is given, returned there too.
PointCloud readPointCloud(const std::string& path, const ReadOptions& options = {}, ReadReport* report = nullptr);

struct WriteOptions {
  /// Unknown: from the extension (.las, .laz, .pcd, .ply, .xyz/.txt/.pts, .csv).
  CloudFormat format = CloudFormat::Unknown;
  /// LAS point data format 0-10; -1 = auto: 1 (LAS 1.2), or 6 (LAS 1.4) when the cloud needs it
  /// (classification > 31, return number > 7, or more than 2^32-1 points).
  int las_point_format = -1;
  /// LAS coordinate quantum per axis, metres (1 mm: well below any scanner's noise).
  Eigen::Vector3d las_scale{0.001, 0.001, 0.001};
  /// Written as a LASF_Projection 2112 WKT VLR when not empty (LAS only).
  std::string crs_wkt;
  std::string las_system_identifier = "sylva";
  std::string las_generating_software = "sylva io";
  /// Points per LAZ chunk (LASzip's default; chunks are the unit of parallel decoding).
  std::uint32_t laz_chunk_size = 50000;

  void validate() const;
};

/// Writes a cloud in absolute coordinates (origin + xyz). InvalidArgument for an empty cloud,
/// non-finite coordinates or options the format cannot hold; IoError when the file fails.
void writePointCloud(const std::string& path, const PointCloud& cloud, const WriteOptions& options = {});

/// Streaming LAS/LAZ writer: the header is written at open and patched at close with counts,
/// points by return and bounds. LAS 1.2 for formats 0-5, LAS 1.4 for 6-10. The LAS offset is
/// `origin`, so re-centred coordinates are stored exactly at the scale. LAZ (format Laz or a
/// .laz path) compresses point formats 0-3 and 6-8 in chunks of laz_chunk_size points.
class LasWriter {
 public:
  LasWriter();
  ~LasWriter();  ///< closes (errors then are swallowed: call close() to see them)
  LasWriter(const LasWriter&) = delete;
  LasWriter& operator=(const LasWriter&) = delete;

  /// Auto point format (-1) resolves to 1 here (a streaming writer cannot look ahead); set 6
  /// for clouds with classification > 31 or return number > 7.
  void open(const std::string& path, const WriteOptions& options, const Eigen::Vector3d& origin);
  /// Appends points; the chunk's origin may differ from the writer's (it is reconciled).
  void write(const PointCloud& chunk);
  void close();
  bool isOpen() const;
  std::uint64_t pointsWritten() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sylva::io
