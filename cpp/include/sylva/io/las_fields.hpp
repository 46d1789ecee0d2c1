#pragma once
// Every field of the point records of a LAS or LAZ file, unpacked into arrays: what a
// PointCloud does not hold (number of returns, RGB, NIR, scan angle, flags, point source,
// user data, extra bytes) next to what it does, in the file's own integer units.
#include <cstdint>
#include <string>
#include <vector>

#include "sylva/io/point_cloud_io.hpp"

namespace sylva::io {

/// The point records of a LAS/LAZ file field by field, one array entry per point (readLasPointFields).
/// Integers are as stored; a field the point format lacks is all zeros, a group it lacks (GPS
/// time, RGB, NIR) is an empty array.
struct LasPointFields {
  int point_format = 0;  ///< LAS point data format 0-10
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();   ///< x = X * scale + offset
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  ///< LAS x/y/z offset (m)
  std::vector<std::int32_t> X;                       ///< stored integer x: x = X * scale.x() + offset.x() (m)
  std::vector<std::int32_t> Y;                       ///< stored integer y: y = Y * scale.y() + offset.y() (m)
  std::vector<std::int32_t> Z;                       ///< stored integer z: z = Z * scale.z() + offset.z() (m)
  std::vector<std::uint16_t> intensity;              ///< as stored (sensor units, 0-65535)
  std::vector<std::uint8_t> return_number;           ///< 1-7 (formats 0-5) or 1-15 (6-10)
  std::vector<std::uint8_t> number_of_returns;       ///< returns of the pulse, as return_number
  std::vector<std::uint8_t> classification;          ///< 0-31 (formats 0-5) or 0-255 (6-10)
  /// Synthetic, key-point, withheld (bits 0-2) and, formats 6-10, overlap (bit 3).
  std::vector<std::uint8_t> classification_flags;
  std::vector<std::uint8_t> scanner_channel;         ///< formats 6-10, else 0
  std::vector<std::uint8_t> scan_direction_flag;     ///< 1 = the mirror moved in the positive scan direction
  std::vector<std::uint8_t> edge_of_flight_line;     ///< 1 = the last point of a scan line
  /// Formats 0-5: scan angle rank in whole degrees; 6-10: units of 0.006 degrees.
  std::vector<std::int16_t> scan_angle;
  std::vector<std::uint8_t> user_data;               ///< the byte the file's producer put there
  std::vector<std::uint16_t> point_source_id;        ///< the flight line or source the point came from
  std::vector<double> gps_time;                      ///< GPS time (s, the file's time base); empty for formats 0, 2
  /// Red as stored (0-65535); empty for point formats without RGB (0, 1, 4, 6, 9).
  std::vector<std::uint16_t> red;
  std::vector<std::uint16_t> green;                  ///< green, as red
  std::vector<std::uint16_t> blue;                   ///< blue, as red
  std::vector<std::uint16_t> nir;                    ///< near infrared as stored; formats 8 and 10, else empty
  int extra_bytes_per_point = 0;                     ///< record bytes beyond the format's standard size
  std::vector<std::uint8_t> extra_bytes;             ///< extra_bytes_per_point per point, in order

  /// The number of points.
  std::size_t size() const { return X.size(); }
};

/// Reads every field of every point (inside ReadOptions::xy_box, if set) of a LAS or LAZ file.
/// IoError for other formats and for bad input, as readPointCloud.
LasPointFields readLasPointFields(const std::string& path, const ReadOptions& options = {});

}  // namespace sylva::io
