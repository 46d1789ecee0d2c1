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

/// A point cloud file format, as detectFormat() finds it or WriteOptions::format asks for it.
enum class CloudFormat {
  Las,     ///< ASPRS LAS 1.0-1.4, point formats 0-10
  Laz,     ///< LASzip-compressed LAS (point-wise chunked formats 0-5, layered chunked 6-10)
  Pcd,     ///< PCL's point cloud data file, ASCII or binary (through PCL)
  Ply,     ///< Polygon file format, ASCII or binary; the vertices are the points (through PCL)
  Xyz,     ///< whitespace-separated text, x y z [intensity ...] per line
  Csv,     ///< comma-separated text with an optional header line naming the columns
  Unknown  ///< not a point cloud file sylva reads, or a format still to be chosen
};

/// The format's lower-case name: "las", "laz", "pcd", "ply", "xyz", "csv", "unknown".
const char* formatName(CloudFormat format);
/// Format from a file name's extension (.las, .laz, .pcd, .ply, .xyz/.txt/.pts, .csv; any
/// case), else Unknown. Only the name is looked at: the file need not exist.
CloudFormat formatFromExtension(const std::string& path);

/// Options of the point cloud readers (PointCloudReader::open, readPointCloud, readLasPointFields,
/// ConvertOptions::read). Coordinates are those of the file (metres in its CRS).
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
  /// Threads decoding LAS records and LAZ chunks (an arena of that many); 0 = every core of
  /// the caller's arena. The result does not depend on it.
  std::size_t threads = 0;

  /// The fields for YAML and the CLI; xy_box as [min_x, min_y, max_x, max_y] or [] (no filter).
  /// Throws InvalidArgument when xy_box has another number of values.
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
  /// Throws InvalidArgument, naming the field, when chunk_points is 0 or xy_box has a
  /// non-finite corner.
  void validate() const {
    require(chunk_points > 0, "ReadOptions.chunk_points must be > 0");
    require(xy_box.isEmpty() || (xy_box.min().allFinite() && xy_box.max().allFinite()),
            "ReadOptions.xy_box must be empty or have finite corners");
  }
};

/// What a read found: the counts of points read, dropped and filtered out, and the warnings.
struct ReadReport {
  std::string path;                          ///< the file read, as given
  CloudFormat format = CloudFormat::Unknown;  ///< the format detected from its content
  std::uint64_t points_in_header = 0;  ///< count the header claims (0 for XYZ/CSV, which have none)
  std::uint64_t points_read = 0;       ///< points delivered to the caller
  std::uint64_t points_dropped_nonfinite = 0;  ///< points with a NaN or infinite coordinate (text, PCD, PLY)
  std::uint64_t points_outside_box = 0;  ///< read but outside ReadOptions::xy_box
  /// Findings that do not stop the read (e.g. a header count that differs from the records),
  /// each prefixed with the file's path.
  std::vector<std::string> warnings;
};

/// Header facts of a point cloud file, known once it is opened (PointCloudReader::info).
/// Coordinates are absolute (the file's CRS, metres), before any re-centring.
struct CloudInfo {
  CloudFormat format = CloudFormat::Unknown;  ///< the format detected from the content
  /// Points in the file (LAS/PCD/PLY: from the header; XYZ/CSV: 0 and point_count_known false).
  std::uint64_t point_count = 0;
  bool point_count_known = true;  ///< false for XYZ/CSV, whose length is known only at the end
  /// Bounds in absolute coordinates (LAS: from the header; PCD/PLY: of the finite points;
  /// XYZ/CSV: NaN, unknown before reading).
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();  ///< upper corner of the bounds (m), as min
  /// Subtracted from every coordinate the reader delivers (zero when recentre is false).
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  /// OGC WKT of the coordinate system (LAS: VLR/EVLR "LASF_Projection" 2112), or empty.
  std::string crs_wkt;
  bool has_intensity = false;       ///< the points carry an intensity (LAS always; text/PCD/PLY by column)
  bool has_classification = false;  ///< the points carry an ASPRS class
  bool has_return_number = false;   ///< the points carry a return number
  bool has_timestamp = false;       ///< the points carry a GPS time (LAS formats 1, 3-10; a time column)
  int las_version_major = 0;  ///< LAS version, major (1); 0 for other formats
  int las_version_minor = 0;  ///< LAS version, minor (0-4); 0 for other formats
  int las_point_format = -1;  ///< LAS point data format 0-10; -1 for other formats
  int las_record_length = 0;  ///< bytes per point record as stored
  int las_extra_bytes = 0;    ///< record bytes beyond the format's standard size (skipped)
  bool las_has_geotiff_keys = false;  ///< GeoKeyDirectory VLR present (not converted to WKT)
  Eigen::Vector3d las_scale = Eigen::Vector3d::Ones();    ///< LAS x/y/z scale (m per stored integer)
  Eigen::Vector3d las_offset = Eigen::Vector3d::Zero();  ///< LAS x/y/z offset (m): x = X * scale + offset
  std::string las_system_identifier;    ///< LAS header "system identifier" (the scanner or source)
  std::string las_generating_software;  ///< LAS header "generating software"
  std::string laz_compressor;  ///< "point-wise chunked" (formats 0-5) or "layered chunked" (6-10)
  std::string laz_items;       ///< items and versions of the laszip VLR, e.g. "POINT10 v2, GPSTIME11 v2"
  std::uint64_t laz_chunks = 0;  ///< LAZ chunks (units of parallel decoding); 0 for other formats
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

  /// The header facts, known from open() on (valid while the reader lives).
  virtual const CloudInfo& info() const = 0;
  /// The options the reader was opened with (validated); options().chunk_points is the chunk
  /// size of whole-file reads and of the Python iteration.
  virtual const ReadOptions& options() const = 0;
  /// Replaces out's content with up to max_points next points (origin = info().origin);
  /// returns the number delivered, 0 at the end (and for max_points 0). IoError, naming the
  /// file and the byte offset, on malformed data.
  virtual std::size_t readChunk(PointCloud& out, std::size_t max_points) = 0;
  /// The counts and warnings of what has been read so far (complete at the end).
  virtual const ReadReport& report() const = 0;

 protected:
  PointCloudReader() = default;
};

/// Reads a whole file. IoError on bad input, including an empty cloud (no points, or no
/// finite points). Warnings are logged and, when report is given, returned there too.
PointCloud readPointCloud(const std::string& path, const ReadOptions& options = {}, ReadReport* report = nullptr);

/// Options of the point cloud writers (writePointCloud, LasWriter, ConvertOptions::write).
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
  std::string las_system_identifier = "sylva";         ///< LAS header "system identifier" (at most 32 bytes)
  std::string las_generating_software = "sylva io";  ///< LAS header "generating software" (at most 32 bytes)
  /// Points per LAZ chunk (LASzip's default; chunks are the unit of parallel decoding).
  std::uint32_t laz_chunk_size = 50000;

  /// Throws InvalidArgument, naming the field, for a point format outside -1..10, a scale
  /// that is not finite and > 0, or a LAZ chunk size of 0.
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
  /// `origin` (m, absolute) becomes the LAS offset. The file is LAZ when options.format is Laz
  /// or the path ends in .laz, else LAS; a file still open is closed first. InvalidArgument
  /// for invalid options, a non-finite origin or a CRS WKT longer than a VLR; IoError when
  /// the file cannot be created.
  void open(const std::string& path, const WriteOptions& options, const Eigen::Vector3d& origin);
  /// Appends points; the chunk's origin may differ from the writer's (it is reconciled).
  /// InvalidArgument, naming the file and the point, for non-finite coordinates, values the
  /// point format cannot hold (classification, return number, more than 2^32-1 points in LAS
  /// 1.2) or coordinates that do not fit 32 bits at the scale, or when the writer is not open;
  /// IoError when writing fails.
  void write(const PointCloud& chunk);
  /// Patches the header (counts, returns, bounds) and closes the file; a no-op when not open.
  /// IoError when the final writes fail.
  void close();
  /// Whether open() succeeded and close() has not been called since.
  bool isOpen() const;
  /// Points written since open().
  std::uint64_t pointsWritten() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sylva::io
