#pragma once
// Every field of the point records of a LAS or LAZ file, unpacked into arrays: what a
// PointCloud does not hold (number of returns, RGB, NIR, scan angle, flags, point source,
// user data, extra bytes) next to what it does, in the file's own integer units.
#include <cstdint>
#include <string>
#include <vector>

#include "sylva/io/point_cloud_io.hpp"

namespace sylva::io {

struct LasPointFields {
  int point_format = 0;
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();   ///< x = X * scale + offset
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<std::int32_t> X, Y, Z;                 ///< stored integers
  std::vector<std::uint16_t> intensity;
  std::vector<std::uint8_t> return_number;           ///< 1-7 (formats 0-5) or 1-15 (6-10)
  std::vector<std::uint8_t> number_of_returns;
  std::vector<std::uint8_t> classification;          ///< 0-31 (formats 0-5) or 0-255 (6-10)
  /// Synthetic, key-point, withheld (bits 0-2) and, formats 6-10, overlap (bit 3).
  std::vector<std::uint8_t> classification_flags;
  std::vector<std::uint8_t> scanner_channel;         ///< formats 6-10, else 0
  std::vector<std::uint8_t> scan_direction_flag;
  std::vector<std::uint8_t> edge_of_flight_line;
  /// Formats 0-5: scan angle rank in whole degrees; 6-10: units of 0.006 degrees.
  std::vector<std::int16_t> scan_angle;
  std::vector<std::uint8_t> user_data;
  std::vector<std::uint16_t> point_source_id;
  std::vector<double> gps_time;                      ///< empty for formats 0 and 2
  std::vector<std::uint16_t> red, green, blue;       ///< empty without RGB
  std::vector<std::uint16_t> nir;                    ///< formats 8 and 10
  int extra_bytes_per_point = 0;
  std::vector<std::uint8_t> extra_bytes;             ///< extra_bytes_per_point per point, in order

  std::size_t size() const { return X.size(); }
};

/// Reads every field of every point (inside ReadOptions::xy_box, if set) of a LAS or LAZ file.
/// IoError for other formats and for bad input, as readPointCloud.
LasPointFields readLasPointFields(const std::string& path, const ReadOptions& options = {});

}  // namespace sylva::io
