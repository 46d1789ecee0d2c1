// readLasPointFields (see sylva/io/las_fields.hpp): records unpacked at their LAS 1.4 R15
// byte offsets.
#include "sylva/io/las_fields.hpp"

#include <cstring>

#include "las_point_reader.hpp"

namespace sylva::io {
namespace {

using detail::readLe;

void unpack(const std::uint8_t* records, std::size_t n, std::size_t rl, LasPointFields& f) {
  const int format = f.point_format;
  const bool legacy = format <= 5;
  const bool gps = format == 1 || format >= 3;
  const bool rgb = format == 2 || format == 3 || format == 5 || format == 7 || format == 8 || format == 10;
  const bool nir = format == 8 || format == 10;
  const std::size_t rgb_at = format == 2 ? 20 : (legacy ? 28 : 30);
  const std::size_t standard = static_cast<std::size_t>(detail::kLasRecordSize[format]);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* p = records + i * rl;
    f.X.push_back(readLe<std::int32_t>(p));
    f.Y.push_back(readLe<std::int32_t>(p + 4));
    f.Z.push_back(readLe<std::int32_t>(p + 8));
    f.intensity.push_back(readLe<std::uint16_t>(p + 12));
    if (legacy) {
      f.return_number.push_back(p[14] & 7u);
      f.number_of_returns.push_back((p[14] >> 3) & 7u);
      f.scan_direction_flag.push_back((p[14] >> 6) & 1u);
      f.edge_of_flight_line.push_back(p[14] >> 7);
      f.classification.push_back(p[15] & 31u);
      f.classification_flags.push_back(p[15] >> 5);
      f.scanner_channel.push_back(0);
      f.scan_angle.push_back(static_cast<std::int8_t>(p[16]));
      f.user_data.push_back(p[17]);
      f.point_source_id.push_back(readLe<std::uint16_t>(p + 18));
      if (gps) f.gps_time.push_back(readLe<double>(p + 20));
    } else {
      f.return_number.push_back(p[14] & 15u);
      f.number_of_returns.push_back(p[14] >> 4);
      f.classification_flags.push_back(p[15] & 15u);
      f.scanner_channel.push_back((p[15] >> 4) & 3u);
      f.scan_direction_flag.push_back((p[15] >> 6) & 1u);
      f.edge_of_flight_line.push_back(p[15] >> 7);
      f.classification.push_back(p[16]);
      f.user_data.push_back(p[17]);
      f.scan_angle.push_back(readLe<std::int16_t>(p + 18));
      f.point_source_id.push_back(readLe<std::uint16_t>(p + 20));
      f.gps_time.push_back(readLe<double>(p + 22));
    }
    if (rgb) {
      f.red.push_back(readLe<std::uint16_t>(p + rgb_at));
      f.green.push_back(readLe<std::uint16_t>(p + rgb_at + 2));
      f.blue.push_back(readLe<std::uint16_t>(p + rgb_at + 4));
    }
    if (nir) f.nir.push_back(readLe<std::uint16_t>(p + rgb_at + 6));
    f.extra_bytes.insert(f.extra_bytes.end(), p + standard, p + rl);
  }
}

}  // namespace

LasPointFields readLasPointFields(const std::string& path, const ReadOptions& options) {
  const CloudFormat format = detectFormat(path);
  if (format != CloudFormat::Las && format != CloudFormat::Laz) {
    throw IoError(path, 0, std::string("not a LAS or LAZ file (detected ") + formatName(format) + ")");
  }
  auto base = detail::openLas(path, options);
  auto* reader = dynamic_cast<detail::LasPointReader*>(base.get());
  if (!reader) throw std::logic_error("readLasPointFields: no LAS record reader");
  const detail::LasHeader& h = reader->header();
  LasPointFields f;
  f.point_format = h.point_format;
  f.scale = Eigen::Vector3d(h.scale[0], h.scale[1], h.scale[2]);
  f.offset = Eigen::Vector3d(h.offset[0], h.offset[1], h.offset[2]);
  f.extra_bytes_per_point = static_cast<int>(h.record_length) - detail::kLasRecordSize[h.point_format];
  if (reader->boxExcludesFile()) return f;
  std::vector<std::uint8_t> block;
  while (reader->remaining() > 0) {
    const auto n = static_cast<std::size_t>(std::min<std::uint64_t>(options.chunk_points, reader->remaining()));
    block.resize(n * h.record_length);
    const std::size_t kept = reader->readRecordsInBox(n, block.data());
    unpack(block.data(), kept, h.record_length, f);
  }
  return f;
}

}  // namespace sylva::io
