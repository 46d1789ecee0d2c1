#include "sylva/mapping/map_file.hpp"

#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>

#include "sylva/core/error.hpp"

namespace sylva::mapping {

namespace {

constexpr char kMagic[8] = {'S', 'Y', 'L', 'V', 'A', 'M', 'A', 'P'};
constexpr std::uint32_t kMaxLayers = 4096;
constexpr std::uint32_t kMaxNameLength = 1024;

std::array<std::uint32_t, 256> crcTable() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t n = 0; n < 256; ++n) {
    std::uint32_t c = n;
    for (int k = 0; k < 8; ++k) c = (c & 1u) != 0 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[n] = c;
  }
  return t;
}

std::uint32_t crc32(const char* data, std::size_t size) {
  static const std::array<std::uint32_t, 256> table = crcTable();
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < size; ++i) c = table[(c ^ static_cast<unsigned char>(data[i])) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

// Byte order is written explicitly, so the format does not depend on the host.
void putU32(std::string& out, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) out += static_cast<char>((v >> (8 * k)) & 0xFFu);
}
void putU64(std::string& out, std::uint64_t v) {
  for (int k = 0; k < 8; ++k) out += static_cast<char>((v >> (8 * k)) & 0xFFu);
}
void putF64(std::string& out, double v) {
  std::uint64_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  putU64(out, bits);
}
void putI32(std::string& out, int v) {
  std::uint32_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  putU32(out, bits);
}

class Reader {
 public:
  Reader(const std::string& bytes, const std::string& source) : b_(bytes), source_(source) {}
  std::size_t offset() const { return pos_; }
  std::size_t remaining() const { return b_.size() - pos_; }
  [[noreturn]] void fail(std::size_t at, const std::string& what) const {
    throw IoError(source_, static_cast<std::int64_t>(at), "map file: " + what);
  }
  void need(std::size_t n, const char* what) const {
    if (remaining() < n)
      fail(pos_, std::string("truncated: ") + what + " needs " + std::to_string(n) + " bytes, " +
                     std::to_string(remaining()) + " left (file is " + std::to_string(b_.size()) + " bytes)");
  }
  std::uint32_t u32(const char* what) {
    need(4, what);
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k) v |= static_cast<std::uint32_t>(static_cast<unsigned char>(b_[pos_ + static_cast<std::size_t>(k)])) << (8 * k);
    pos_ += 4;
    return v;
  }
  std::uint64_t u64(const char* what) {
    need(8, what);
    std::uint64_t v = 0;
    for (int k = 0; k < 8; ++k) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(b_[pos_ + static_cast<std::size_t>(k)])) << (8 * k);
    pos_ += 8;
    return v;
  }
  double f64(const char* what) {
    const std::uint64_t bits = u64(what);
    double v;
    std::memcpy(&v, &bits, sizeof v);
    return v;
  }
  int i32(const char* what) {
    const std::uint32_t bits = u32(what);
    int v;
    std::memcpy(&v, &bits, sizeof v);
    return v;
  }
  std::string bytes(std::size_t n, const char* what) {
    need(n, what);
    std::string s = b_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  const char* raw(std::size_t n, const char* what) {
    need(n, what);
    const char* p = b_.data() + pos_;
    pos_ += n;
    return p;
  }

 private:
  const std::string& b_;
  const std::string& source_;
  std::size_t pos_ = 0;
};

}  // namespace

std::string serializeMap(const GridMap& map) {
  require(map.cellsX() > 0 && map.cellsY() > 0, "saveMap: the map has no cells (default-constructed GridMap)");
  std::string out(kMagic, sizeof kMagic);
  putU32(out, kMapFileVersion);
  putU32(out, 0);
  putF64(out, map.resolution());
  putF64(out, map.minCorner().x());
  putF64(out, map.minCorner().y());
  putI32(out, map.cellsX());
  putI32(out, map.cellsY());
  for (int k = 0; k < 3; ++k) putF64(out, map.geoOrigin()(k));
  putU32(out, static_cast<std::uint32_t>(map.crsWkt().size()));
  out += map.crsWkt();
  require(map.layerNames().size() <= kMaxLayers, "saveMap: more than 4096 layers");
  putU32(out, static_cast<std::uint32_t>(map.layerNames().size()));
  for (const std::string& name : map.layerNames()) {
    require(name.size() <= kMaxNameLength, "saveMap: layer name longer than 1024 bytes: " + name.substr(0, 40));
    putU32(out, static_cast<std::uint32_t>(name.size()));
    out += name;
    const Layer& layer = map.get(name);
    const std::size_t n = static_cast<std::size_t>(layer.size());
    const std::size_t start = out.size();
    out.resize(start + 4 * n);
    const float* v = layer.data();
    for (std::size_t i = 0; i < n; ++i) {
      std::uint32_t bits;
      std::memcpy(&bits, v + i, 4);  // bit pattern (NaN payloads survive)
      for (std::size_t k = 0; k < 4; ++k) out[start + 4 * i + k] = static_cast<char>((bits >> (8 * k)) & 0xFFu);
    }
  }
  putU32(out, crc32(out.data(), out.size()));
  return out;
}

GridMap deserializeMap(const std::string& bytes, const std::string& source) {
  Reader r(bytes, source);
  const std::string magic = r.bytes(sizeof kMagic, "magic");
  if (std::memcmp(magic.data(), kMagic, sizeof kMagic) != 0) r.fail(0, "not a sylva map file (bad magic)");
  const std::size_t version_at = r.offset();
  const std::uint32_t version = r.u32("version");
  if (version != kMapFileVersion)
    r.fail(version_at, "unsupported format version " + std::to_string(version) + " (this build reads " +
                           std::to_string(kMapFileVersion) + ")");
  const std::size_t reserved_at = r.offset();
  if (r.u32("reserved") != 0) r.fail(reserved_at, "reserved field is not 0");
  const std::size_t res_at = r.offset();
  const double resolution = r.f64("resolution");
  if (!(std::isfinite(resolution) && resolution > 0.0)) r.fail(res_at, "resolution must be finite and > 0");
  const std::size_t min_at = r.offset();
  const double min_x = r.f64("min corner x");
  const double min_y = r.f64("min corner y");
  if (!std::isfinite(min_x) || !std::isfinite(min_y)) r.fail(min_at, "min corner is not finite");
  const std::size_t cells_at = r.offset();
  const int cells_x = r.i32("cells_x");
  const int cells_y = r.i32("cells_y");
  if (cells_x <= 0 || cells_y <= 0) r.fail(cells_at, "cell counts must be > 0");
  const std::size_t geo_at = r.offset();
  Eigen::Vector3d geo;
  for (int k = 0; k < 3; ++k) geo(k) = r.f64("geo origin");
  if (!geo.allFinite()) r.fail(geo_at, "geo origin is not finite");
  const std::size_t crs_len_at = r.offset();
  const std::uint32_t crs_len = r.u32("CRS length");
  if (crs_len > r.remaining()) r.fail(crs_len_at, "CRS length " + std::to_string(crs_len) + " exceeds the file");
  const std::string crs = r.bytes(crs_len, "CRS");
  const std::size_t count_at = r.offset();
  const std::uint32_t count = r.u32("layer count");
  if (count > kMaxLayers) r.fail(count_at, "layer count " + std::to_string(count) + " exceeds 4096");
  const std::size_t cells = static_cast<std::size_t>(cells_x) * static_cast<std::size_t>(cells_y);
  // Check the data fits before allocating anything proportional to the header's claims.
  if (count > 0 && cells > r.remaining() / 4)
    r.fail(cells_at, "grid of " + std::to_string(cells_x) + " x " + std::to_string(cells_y) +
                         " cells does not fit in the file");

  GridMap map(Eigen::Vector2d(min_x, min_y), resolution, cells_x, cells_y);
  map.setGeoOrigin(geo);
  map.setCrsWkt(crs);
  std::set<std::string> seen;
  Layer layer(cells_y, cells_x);
  for (std::uint32_t l = 0; l < count; ++l) {
    const std::size_t name_at = r.offset();
    const std::uint32_t len = r.u32("layer name length");
    if (len == 0 || len > kMaxNameLength) r.fail(name_at, "layer name length " + std::to_string(len) + " not in 1..1024");
    const std::string name = r.bytes(len, "layer name");
    if (!seen.insert(name).second) r.fail(name_at, "duplicate layer '" + name + "'");
    const char* p = r.raw(4 * cells, ("layer '" + name + "' data").c_str());
    float* v = layer.data();
    for (std::size_t i = 0; i < cells; ++i) {
      std::uint32_t bits = 0;
      for (std::size_t k = 0; k < 4; ++k) bits |= static_cast<std::uint32_t>(static_cast<unsigned char>(p[4 * i + k])) << (8 * k);
      std::memcpy(v + i, &bits, 4);
    }
    map.add(name, layer);
  }
  const std::size_t crc_at = r.offset();
  const std::uint32_t stored = r.u32("checksum");
  const std::uint32_t actual = crc32(bytes.data(), crc_at);
  if (stored != actual) r.fail(crc_at, "checksum mismatch (the file is corrupt)");
  if (r.remaining() != 0) r.fail(r.offset(), std::to_string(r.remaining()) + " unexpected bytes after the checksum");
  return map;
}

void saveMap(const GridMap& map, const std::string& path) {
  const std::string bytes = serializeMap(map);
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw IoError(path, "cannot open for writing");
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  f.close();
  if (!f) throw IoError(path, "write failed");
}

GridMap loadMap(const std::string& path) {
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  if (!f) throw IoError(path, "cannot open for reading");
  const std::streamoff size = f.tellg();
  if (size < 0) throw IoError(path, "cannot determine the file size");
  std::string bytes(static_cast<std::size_t>(size), '\0');
  f.seekg(0);
  f.read(bytes.data(), static_cast<std::streamsize>(size));
  if (!f) throw IoError(path, "read failed");
  return deserializeMap(bytes, path);
}

}  // namespace sylva::mapping
