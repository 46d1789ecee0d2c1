#pragma once
// Builds small LAS files byte by byte, straight from the ASPRS LAS 1.4 R15 tables, to test
// the reader independently of sylva's own writer (a shared misreading would otherwise pass).
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

namespace sylva::io::test {

struct FixturePoint {
  std::int32_t X = 0, Y = 0, Z = 0;
  std::uint16_t intensity = 0;
  int return_number = 1;
  int number_of_returns = 1;
  int classification = 0;
  double gps_time = 0.0;
};

struct LasFixture {
  int minor = 2;
  int format = 1;
  int extra_bytes = 0;
  double scale[3] = {0.01, 0.01, 0.01};
  double offset[3] = {0, 0, 0};
  std::vector<FixturePoint> points;
  std::string wkt;         // VLR LASF_Projection 2112 when set
  std::string evlr_wkt;    // LAS 1.4 EVLR with a WKT
  int extra_vlr_bytes = 0; // an unrelated VLR of this many payload bytes, written first
  bool write_legacy_count_in_14 = true;

  static int standardSize(int f) {
    static const int k[] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};
    return k[f];
  }

  std::vector<std::uint8_t> bytes() const {
    const int header_size = minor <= 2 ? 227 : (minor == 3 ? 235 : 375);
    std::vector<std::uint8_t> vlrs;
    auto addVlr = [&](const char* user, std::uint16_t id, const std::string& payload) {
      std::vector<std::uint8_t> v(54 + payload.size(), 0);
      std::copy(user, user + std::strlen(user), v.begin() + 2);
      std::memcpy(v.data() + 18, &id, 2);
      const auto len = static_cast<std::uint16_t>(payload.size());
      std::memcpy(v.data() + 20, &len, 2);
      std::memcpy(v.data() + 54, payload.data(), payload.size());
      vlrs.insert(vlrs.end(), v.begin(), v.end());
    };
    std::uint32_t n_vlrs = 0;
    if (extra_vlr_bytes > 0) {
      addVlr("sylva_test", 7, std::string(static_cast<std::size_t>(extra_vlr_bytes), 'v'));
      ++n_vlrs;
    }
    if (!wkt.empty()) {
      addVlr("LASF_Projection", 2112, wkt + std::string(1, '\0'));
      ++n_vlrs;
    }
    const int rl = standardSize(format) + extra_bytes;
    const std::uint32_t data_offset = static_cast<std::uint32_t>(header_size + static_cast<int>(vlrs.size()));
    std::vector<std::uint8_t> h(static_cast<std::size_t>(header_size), 0);
    auto put = [&](std::size_t at, const void* v, std::size_t n) { std::memcpy(h.data() + at, v, n); };
    std::memcpy(h.data(), "LASF", 4);
    h[24] = 1;
    h[25] = static_cast<std::uint8_t>(minor);
    std::memcpy(h.data() + 26, "fixture", 7);
    const auto hs = static_cast<std::uint16_t>(header_size);
    put(94, &hs, 2);
    put(96, &data_offset, 4);
    put(100, &n_vlrs, 4);
    h[104] = static_cast<std::uint8_t>(format);
    const auto rl16 = static_cast<std::uint16_t>(rl);
    put(105, &rl16, 2);
    const auto n = static_cast<std::uint32_t>(points.size());
    const std::uint32_t legacy = (minor == 4 && !write_legacy_count_in_14) ? 0 : n;
    put(107, &legacy, 4);
    double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
    for (const auto& p : points) {
      const std::int32_t q[3] = {p.X, p.Y, p.Z};
      for (int a = 0; a < 3; ++a) {
        const double v = q[a] * scale[a] + offset[a];
        lo[a] = std::min(lo[a], v);
        hi[a] = std::max(hi[a], v);
      }
    }
    if (points.empty()) {
      for (int a = 0; a < 3; ++a) lo[a] = hi[a] = 0;
    }
    for (int a = 0; a < 3; ++a) {
      put(131 + 8 * static_cast<std::size_t>(a), &scale[a], 8);
      put(155 + 8 * static_cast<std::size_t>(a), &offset[a], 8);
      put(179 + 16 * static_cast<std::size_t>(a), &hi[a], 8);
      put(187 + 16 * static_cast<std::size_t>(a), &lo[a], 8);
    }
    std::vector<std::uint8_t> data(points.size() * static_cast<std::size_t>(rl), 0);
    const bool legacy_fmt = format <= 5;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const FixturePoint& p = points[i];
      std::uint8_t* r = data.data() + i * static_cast<std::size_t>(rl);
      std::memcpy(r + 0, &p.X, 4);
      std::memcpy(r + 4, &p.Y, 4);
      std::memcpy(r + 8, &p.Z, 4);
      std::memcpy(r + 12, &p.intensity, 2);
      if (legacy_fmt) {
        r[14] = static_cast<std::uint8_t>((p.return_number & 7) | ((p.number_of_returns & 7) << 3) | 0x40);
        r[15] = static_cast<std::uint8_t>((p.classification & 31) | 0x80);  // withheld flag set: must be masked
        r[16] = 0xF6;  // scan angle -10
        if (format == 1 || format >= 3) std::memcpy(r + 20, &p.gps_time, 8);
        if (format == 2) std::memset(r + 20, 0xAB, 6);   // RGB
        if (format == 3 || format == 5) std::memset(r + 28, 0xAB, 6);
      } else {
        r[14] = static_cast<std::uint8_t>((p.return_number & 15) | ((p.number_of_returns & 15) << 4));
        r[15] = 0xFF;  // flags, channel, direction, edge: all set, must not leak into the class
        r[16] = static_cast<std::uint8_t>(p.classification);
        std::memcpy(r + 22, &p.gps_time, 8);
        if (format >= 7) std::memset(r + 30, 0xCD, format == 7 || format == 9 ? 6 : 8);
      }
      for (int b = 0; b < extra_bytes; ++b) r[standardSize(format) + b] = 0xEE;
    }
    std::vector<std::uint8_t> evlr;
    if (minor == 4) {
      const std::uint64_t n64 = points.size();
      put(247, &n64, 8);
      if (!evlr_wkt.empty()) {
        const std::uint64_t start = data_offset + data.size();
        put(235, &start, 8);
        const std::uint32_t one = 1;
        put(243, &one, 4);
        evlr.assign(60 + evlr_wkt.size() + 1, 0);
        const std::string proj = "LASF_Projection";
        std::copy(proj.begin(), proj.end(), evlr.begin() + 2);
        const std::uint16_t id = 2112;
        std::memcpy(evlr.data() + 18, &id, 2);
        const std::uint64_t len = evlr_wkt.size() + 1;
        std::memcpy(evlr.data() + 20, &len, 8);
        std::memcpy(evlr.data() + 60, evlr_wkt.data(), evlr_wkt.size());
      }
    }
    std::vector<std::uint8_t> out = h;
    out.insert(out.end(), vlrs.begin(), vlrs.end());
    out.insert(out.end(), data.begin(), data.end());
    out.insert(out.end(), evlr.begin(), evlr.end());
    return out;
  }
};

inline std::vector<FixturePoint> randomPoints(std::size_t n, unsigned seed, int max_class = 31, int max_return = 5) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<std::int32_t> coord(-200000, 200000);
  std::vector<FixturePoint> pts(n);
  for (auto& p : pts) {
    p.X = coord(rng);
    p.Y = coord(rng);
    p.Z = coord(rng) / 10;
    p.intensity = static_cast<std::uint16_t>(rng() & 0xFFFF);
    p.number_of_returns = 1 + static_cast<int>(rng() % static_cast<unsigned>(max_return));
    p.return_number = 1 + static_cast<int>(rng() % static_cast<unsigned>(p.number_of_returns));
    p.classification = static_cast<int>(rng() % static_cast<unsigned>(max_class + 1));
    p.gps_time = 1e5 + static_cast<double>(rng() % 100000) * 1e-3;
  }
  return pts;
}

inline void writeBytes(const std::string& path, const std::vector<std::uint8_t>& b) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

inline std::vector<std::uint8_t> readBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<std::uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// A fresh directory under the system temp dir, removed at destruction.
struct TempDir {
  std::filesystem::path path;
  TempDir() {
    std::random_device rd;
    path = std::filesystem::temp_directory_path() / ("sylva_io_test_" + std::to_string(rd()) + std::to_string(rd()));
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  std::string file(const std::string& name) const { return (path / name).string(); }
};

}  // namespace sylva::io::test
