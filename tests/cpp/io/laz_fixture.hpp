#pragma once
// Synthetic LAS point records with every field varying the way scanner data varies (returns of
// one pulse sharing a GPS time, interleaved time sequences, scanner channel switches, grey and
// coloured RGB, constant and changing extra bytes), written as LAS or LAZ through the record
// sink, and a record-level reader for comparisons. Used by the LAZ tests (also under ASan).
#include <cstdint>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "../../../cpp/src/io/las_point_reader.hpp"
#include "../../../cpp/src/io/las_record_sink.hpp"

namespace sylva::io::test {

inline int standardRecordSize(int format) { return detail::kLasRecordSize[format]; }

/// n records of point format `format` with `extra` extra bytes, reproducible from `seed`.
inline std::vector<std::uint8_t> syntheticRecords(int format, int extra, std::size_t n, unsigned seed) {
  const std::size_t rl = static_cast<std::size_t>(standardRecordSize(format) + extra);
  std::vector<std::uint8_t> out(n * rl, 0);
  std::mt19937 rng(seed);
  auto u = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  const bool legacy = format <= 5;
  std::int32_t x = 100000, y = -50000, z = 3000;
  double t0 = 2.5e8, t1 = 3.1e8;  // two interleaved time sequences
  int ret = 0, nret = 0, channel = 0;
  std::uint16_t rgb[4] = {1000, 2000, 3000, 4000};
  std::uint16_t psid = 7;
  int angle = 0;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t* p = out.data() + i * rl;
    if (ret >= nret) {  // a new pulse
      nret = legacy ? u(1, 5) : (u(0, 20) == 0 ? u(8, 15) : u(1, 5));
      ret = 1;
      if (u(0, 30) == 0) std::swap(t0, t1);
      t0 += 1e-5 * u(1, 3);
      if (u(0, 400) == 0) t0 += 1e4;  // a large jump: a new sequence
      if (!legacy && u(0, 50) == 0) channel = u(0, 3);
      if (u(0, 100) == 0) psid = static_cast<std::uint16_t>(u(0, 65535));
      angle += u(-2, 2);
    } else {
      ++ret;
    }
    x += u(-300, 300) + (u(0, 200) == 0 ? u(-2000000, 2000000) : 0);
    y += u(-300, 300);
    z += u(-50, 50);
    std::memcpy(p, &x, 4);
    std::memcpy(p + 4, &y, 4);
    std::memcpy(p + 8, &z, 4);
    const auto intensity = static_cast<std::uint16_t>(u(0, 65535) >> (u(0, 3) * 4));
    std::memcpy(p + 12, &intensity, 2);
    const bool scan_dir = (i / 97) % 2 == 1;
    const bool edge = u(0, 500) == 0;
    if (legacy) {
      p[14] = static_cast<std::uint8_t>((ret & 7) | ((nret & 7) << 3) | (scan_dir ? 0x40 : 0) | (edge ? 0x80 : 0));
      p[15] = static_cast<std::uint8_t>((ret == nret ? 2 : 1) | (u(0, 300) == 0 ? 0x20 : 0));
      p[16] = static_cast<std::uint8_t>(static_cast<std::int8_t>(std::max(-90, std::min(90, angle))));
      p[17] = static_cast<std::uint8_t>(u(0, 20) == 0 ? u(0, 255) : 0);
      std::memcpy(p + 18, &psid, 2);
      const int gps_at = 20;
      if (format == 1 || format >= 3) std::memcpy(p + gps_at, &t0, 8);
    } else {
      const int r = ret > 15 ? 15 : ret;
      p[14] = static_cast<std::uint8_t>(r | (nret << 4));
      p[15] = static_cast<std::uint8_t>((u(0, 300) == 0 ? u(0, 15) : 0) | (channel << 4) | (scan_dir ? 0x40 : 0) |
                                        (edge ? 0x80 : 0));
      p[16] = static_cast<std::uint8_t>(ret == nret ? 2 : (u(0, 100) == 0 ? u(0, 255) : 1));
      p[17] = static_cast<std::uint8_t>(u(0, 20) == 0 ? u(0, 255) : 0);
      const auto sa = static_cast<std::int16_t>(angle * 150);
      std::memcpy(p + 18, &sa, 2);
      std::memcpy(p + 20, &psid, 2);
      std::memcpy(p + 22, &t0, 8);
    }
    const bool has_rgb = format == 2 || format == 3 || format == 5 || format == 7 || format == 8 || format == 10;
    if (has_rgb) {
      const std::size_t at = format == 2 ? 20 : (legacy ? 28 : 30);
      for (int c = 0; c < 4; ++c) rgb[c] = static_cast<std::uint16_t>(rgb[c] + u(-40, 40));
      std::uint16_t v[4] = {rgb[0], rgb[1], rgb[2], rgb[3]};
      if (u(0, 5) == 0) v[1] = v[2] = v[0];  // grey
      std::memcpy(p + at, v, (format == 8 || format == 10) ? 8 : 6);
    }
    for (int b = 0; b < extra; ++b) {
      p[standardRecordSize(format) + b] = static_cast<std::uint8_t>(b % 2 == 0 ? 0x5A : (i * 7 + static_cast<std::size_t>(b)) & 0xFF);
    }
  }
  return out;
}

inline detail::SinkLayout syntheticLayout(int format, int extra, bool compress, std::uint32_t chunk_size) {
  detail::SinkLayout layout;
  const int minor = format <= 3 ? 2 : (format <= 5 ? 3 : 4);
  const double scale[3] = {0.001, 0.001, 0.001};
  const double offset[3] = {612000.0, 5234000.0, 300.0};
  layout.header = detail::makeLasHeaderTemplate(minor, "sylva test", "laz fixture", scale, offset, format >= 6);
  layout.point_format = format;
  layout.record_length = static_cast<std::size_t>(standardRecordSize(format) + extra);
  layout.compress = compress;
  layout.laz_chunk_size = chunk_size;
  return layout;
}

/// Writes the synthetic records as LAZ (or LAS when compress is false); returns the path.
inline std::string writeSyntheticLaz(const std::string& path, int format, int extra, std::size_t n,
                                     std::uint32_t chunk_size, unsigned seed, bool compress = true) {
  const auto records = syntheticRecords(format, extra, n, seed);
  detail::LasRecordSink sink;
  sink.open(path, syntheticLayout(format, extra, compress, chunk_size));
  sink.write(records.data(), n);
  sink.close();
  return path;
}

/// Every point record of a LAS or LAZ file, as stored (LAZ decompressed).
inline std::vector<std::uint8_t> readAllRecords(const std::string& path, std::size_t threads = 0) {
  ReadOptions o;
  o.threads = threads;
  auto base = detail::openLas(path, o);
  auto* reader = dynamic_cast<detail::LasPointReader*>(base.get());
  if (!reader) throw std::logic_error("not a LAS/LAZ record reader");
  std::vector<std::uint8_t> out(static_cast<std::size_t>(reader->remaining()) * reader->header().record_length);
  reader->readRecords(static_cast<std::size_t>(reader->remaining()), out.data());
  return out;
}

}  // namespace sylva::io::test
