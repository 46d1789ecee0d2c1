#pragma once
// Conversion between point cloud files, the one path behind `sylva convert` and
// sylva.io.convert_point_cloud. LAS/LAZ to LAS/LAZ copies the point records unchanged (every
// field of every point format, extra bytes included) with the VLRs and EVLRs; any other pair
// goes through a PointCloud and keeps the attributes both formats hold (xyz, intensity,
// classification, return number, GPS time).
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "sylva/io/point_cloud_io.hpp"

namespace sylva::io {

/// Options of convertPointCloud (and `sylva convert`).
struct ConvertOptions {
  /// Output format; Unknown = from the output file's extension.
  CloudFormat format = CloudFormat::Unknown;
  /// xy_box and threads apply to every conversion; the rest only when a cloud is decoded
  /// (a LAS/LAZ record copy keeps the file's own coordinates).
  ReadOptions read;
  /// Used when a cloud is written (input not LAS/LAZ, or output not LAS/LAZ); a LAS/LAZ copy
  /// keeps the input's point format, scale, offset and CRS and takes only laz_chunk_size.
  WriteOptions write;

  /// Throws InvalidArgument, naming the field, when `read` or `write` is invalid.
  void validate() const {
    read.validate();
    write.validate();
  }
};

/// What convertPointCloud did: the formats, the counts and the warnings.
struct ConvertReport {
  CloudFormat input_format = CloudFormat::Unknown;   ///< detected from the input's content
  CloudFormat output_format = CloudFormat::Unknown;  ///< asked for, or from the output's extension
  std::uint64_t points_read = 0;     ///< points looked at (inside and outside ReadOptions::xy_box)
  std::uint64_t points_written = 0;  ///< points in the output (those inside the box)
  bool record_copy = false;  ///< LAS/LAZ to LAS/LAZ, point records copied unchanged
  /// The reader's warnings (ReadReport::warnings), also logged.
  std::vector<std::string> warnings;
};

/// Called after each block with the points handled so far and the total (0 if unknown).
using ConvertProgress = std::function<void(std::uint64_t points_done, std::uint64_t points_total)>;

/// Converts `input` to `output`. IoError for unreadable input or an unwritable output,
/// InvalidArgument for options the output cannot hold (e.g. LAZ of a waveform point format)
/// or an output path that is the input file.
ConvertReport convertPointCloud(const std::string& input, const std::string& output, const ConvertOptions& options = {},
                                const ConvertProgress& progress = {});

}  // namespace sylva::io
