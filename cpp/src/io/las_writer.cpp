// LAS writer: LAS 1.2 for point formats 0-3, 1.3 for 4-5, 1.4 for 6-10. The LAS offset is
// the writer's origin, so re-centred coordinates are quantised exactly (X = round(x / scale))
// and survive a round trip at the scale. The header is written at open and rewritten at
// close with the point count, points by return and the bounds of what was written.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>

#include "io_detail.hpp"

namespace sylva::io {
namespace {

constexpr std::array<int, 11> kRecordSize = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};

template <class T>
void put(std::vector<std::uint8_t>& b, std::size_t at, T v) {
  std::memcpy(b.data() + at, &v, sizeof(T));
}

void putString(std::vector<std::uint8_t>& b, std::size_t at, const std::string& s, std::size_t n) {
  std::memcpy(b.data() + at, s.data(), std::min(s.size(), n));
}

bool needsExtendedFormat(const PointCloud& cloud) {
  for (auto c : cloud.classification) {
    if (c > 31) return true;
  }
  for (auto r : cloud.return_number) {
    if (r > 7) return true;
  }
  return cloud.size() > std::numeric_limits<std::uint32_t>::max();
}

}  // namespace

struct LasWriter::Impl {
  detail::File file;
  std::string path;
  WriteOptions options;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  int format = 1;
  int minor = 2;
  std::uint16_t header_size = 227;
  std::uint32_t data_offset = 227;
  std::uint32_t n_vlrs = 0;
  std::uint64_t count = 0;
  std::array<std::uint64_t, 15> by_return{};
  std::array<std::int64_t, 3> lo{}, hi{};
  std::vector<std::uint8_t> buffer;

  std::vector<std::uint8_t> header() const {
    std::vector<std::uint8_t> h(header_size, 0);
    std::memcpy(h.data(), "LASF", 4);
    std::uint16_t global_encoding = 0;
    if (minor >= 4 && (format >= 6 || !options.crs_wkt.empty())) global_encoding |= 1u << 4;  // CRS is WKT
    put(h, 6, global_encoding);
    h[24] = 1;
    h[25] = static_cast<std::uint8_t>(minor);
    putString(h, 26, options.las_system_identifier, 32);
    putString(h, 58, options.las_generating_software, 32);
    const std::time_t now = std::time(nullptr);
    std::tm tm_now{};
    gmtime_r(&now, &tm_now);
    put(h, 90, static_cast<std::uint16_t>(tm_now.tm_yday + 1));
    put(h, 92, static_cast<std::uint16_t>(tm_now.tm_year + 1900));
    put(h, 94, header_size);
    put(h, 96, data_offset);
    put(h, 100, n_vlrs);
    h[104] = static_cast<std::uint8_t>(format);
    put(h, 105, static_cast<std::uint16_t>(kRecordSize[static_cast<std::size_t>(format)]));
    const bool legacy_counts = format <= 5 && count <= std::numeric_limits<std::uint32_t>::max();
    put(h, 107, static_cast<std::uint32_t>(legacy_counts ? count : 0));
    for (std::size_t r = 0; r < 5; ++r) {
      put(h, 111 + 4 * r, static_cast<std::uint32_t>(legacy_counts ? by_return[r] : 0));
    }
    for (int a = 0; a < 3; ++a) {
      const std::size_t ua = static_cast<std::size_t>(a);
      put(h, 131 + 8 * ua, options.las_scale[a]);
      put(h, 155 + 8 * ua, offset[a]);
      const double mx = count ? static_cast<double>(hi[ua]) * options.las_scale[a] + offset[a] : 0.0;
      const double mn = count ? static_cast<double>(lo[ua]) * options.las_scale[a] + offset[a] : 0.0;
      put(h, 179 + 16 * ua, mx);
      put(h, 187 + 16 * ua, mn);
    }
    if (minor >= 4) {
      put(h, 247, count);
      for (std::size_t r = 0; r < 15; ++r) put(h, 255 + 8 * r, by_return[r]);
    }
    return h;
  }

  void writeAt(std::uint64_t pos, const std::vector<std::uint8_t>& bytes) {
    if (std::fseek(file.f, static_cast<long>(pos), SEEK_SET) != 0 ||
        std::fwrite(bytes.data(), 1, bytes.size(), file.f) != bytes.size()) {
      throw IoError(path, static_cast<std::int64_t>(pos), "cannot write " + std::to_string(bytes.size()) + " bytes");
    }
  }
};

LasWriter::LasWriter() = default;
LasWriter::~LasWriter() {
  try {
    close();
  } catch (...) {  // destructors must not throw; close() reports errors to callers who call it
  }
}

bool LasWriter::isOpen() const { return impl_ != nullptr; }
std::uint64_t LasWriter::pointsWritten() const { return impl_ ? impl_->count : 0; }

void LasWriter::open(const std::string& path, const WriteOptions& options, const Eigen::Vector3d& origin) {
  options.validate();
  require(origin.allFinite(), "LasWriter.open: origin must be finite");
  if (impl_) close();
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->options = options;
  impl->offset = origin;
  impl->format = options.las_point_format < 0 ? 1 : options.las_point_format;
  impl->minor = impl->format <= 3 ? 2 : (impl->format <= 5 ? 3 : 4);
  impl->header_size = static_cast<std::uint16_t>(impl->minor <= 2 ? 227 : (impl->minor == 3 ? 235 : 375));
  std::vector<std::uint8_t> vlr;
  if (!options.crs_wkt.empty()) {
    // OGC WKT VLR (LAS 1.4 R15 Sec. 2.5), null-terminated.
    const std::size_t len = options.crs_wkt.size() + 1;
    require(len <= 65535, "WriteOptions.crs_wkt is longer than a VLR can hold (65534 bytes)");
    vlr.assign(54 + len, 0);
    putString(vlr, 2, "LASF_Projection", 16);
    put(vlr, 18, std::uint16_t{2112});
    put(vlr, 20, static_cast<std::uint16_t>(len));
    putString(vlr, 22, "OGC coordinate system WKT", 32);
    std::memcpy(vlr.data() + 54, options.crs_wkt.data(), options.crs_wkt.size());
    impl->n_vlrs = 1;
  }
  impl->data_offset = static_cast<std::uint32_t>(impl->header_size + vlr.size());
  impl->lo.fill(std::numeric_limits<std::int64_t>::max());
  impl->hi.fill(std::numeric_limits<std::int64_t>::min());
  impl->file.f = std::fopen(path.c_str(), "wb");
  if (!impl->file.f) throw IoError(path, "cannot open file for writing");
  impl->writeAt(0, impl->header());
  if (!vlr.empty()) impl->writeAt(impl->header_size, vlr);
  impl_ = std::move(impl);
}

void LasWriter::write(const PointCloud& chunk) {
  if (!impl_) throw InvalidArgument("LasWriter.write: the writer is not open");
  Impl& w = *impl_;
  chunk.validate(("LasWriter " + w.path).c_str());
  const std::size_t n = chunk.size();
  if (n == 0) return;
  const bool legacy = w.format <= 5;
  const int max_class = legacy ? 31 : 255;
  const int max_return = legacy ? 7 : 15;
  if (w.count + n > std::numeric_limits<std::uint32_t>::max() && w.minor < 4) {
    throw InvalidArgument("LasWriter " + w.path + ": more than 2^32-1 points need LAS 1.4 (las_point_format 6-10)");
  }
  const std::size_t rl = static_cast<std::size_t>(kRecordSize[static_cast<std::size_t>(w.format)]);
  const bool gps = w.format == 1 || w.format >= 3;
  const std::size_t gps_at = legacy ? 20 : 22;
  const Eigen::Vector3d shift = chunk.origin() - w.offset;
  w.buffer.assign(n * rl, 0);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t* p = w.buffer.data() + i * rl;
    for (int a = 0; a < 3; ++a) {
      const double local = chunk.xyz()(static_cast<Eigen::Index>(i), a) + shift[a];
      const double q = std::round(local / w.options.las_scale[a]);
      if (!(q >= std::numeric_limits<std::int32_t>::min() && q <= std::numeric_limits<std::int32_t>::max())) {
        throw InvalidArgument("LasWriter " + w.path + ": point " + std::to_string(i) + " " + "xyz"[a] + " = " +
                              std::to_string(local) + " m from the LAS offset does not fit 32 bits at scale " +
                              std::to_string(w.options.las_scale[a]) +
                              " (use a larger las_scale or an origin nearer the points)");
      }
      const auto qi = static_cast<std::int32_t>(q);
      std::memcpy(p + 4 * a, &qi, 4);
      const std::size_t ua = static_cast<std::size_t>(a);
      w.lo[ua] = std::min<std::int64_t>(w.lo[ua], qi);
      w.hi[ua] = std::max<std::int64_t>(w.hi[ua], qi);
    }
    if (chunk.hasIntensity()) {
      const float v = chunk.intensity[i];
      const float c = std::isfinite(v) ? std::clamp(v, 0.0f, 65535.0f) : 0.0f;  // LAS intensity is u16
      const auto u = static_cast<std::uint16_t>(std::lround(c));
      std::memcpy(p + 12, &u, 2);
    }
    const int ret = chunk.hasReturnNumber() ? chunk.return_number[i] : 0;
    if (ret > max_return) {
      throw InvalidArgument("LasWriter " + w.path + ": return number " + std::to_string(ret) + " of point " +
                            std::to_string(i) + " does not fit point format " + std::to_string(w.format) +
                            " (max " + std::to_string(max_return) + "; use format 6)");
    }
    // The cloud has no "number of returns": the smallest consistent value is the return number.
    p[14] = legacy ? static_cast<std::uint8_t>(ret | (ret << 3)) : static_cast<std::uint8_t>(ret | (ret << 4));
    const int cls = chunk.hasClassification() ? chunk.classification[i] : 0;
    if (cls > max_class) {
      throw InvalidArgument("LasWriter " + w.path + ": classification " + std::to_string(cls) + " of point " +
                            std::to_string(i) + " does not fit point format " + std::to_string(w.format) +
                            " (max 31; use format 6)");
    }
    p[legacy ? 15 : 16] = static_cast<std::uint8_t>(cls);
    if (gps && chunk.hasTimestamp()) std::memcpy(p + gps_at, &chunk.timestamp[i], 8);
    if (ret >= 1) ++w.by_return[static_cast<std::size_t>(ret - 1)];
  }
  if (std::fwrite(w.buffer.data(), 1, w.buffer.size(), w.file.f) != w.buffer.size()) {
    throw IoError(w.path, static_cast<std::int64_t>(w.data_offset + w.count * rl), "cannot write point records");
  }
  w.count += n;
}

void LasWriter::close() {
  if (!impl_) return;
  std::unique_ptr<Impl> impl = std::move(impl_);
  impl->writeAt(0, impl->header());
  std::FILE* f = impl->file.f;
  impl->file.f = nullptr;
  if (std::fclose(f) != 0) throw IoError(impl->path, "cannot finish writing (disk full?)");
}

namespace detail {

void writeLas(const std::string& path, const PointCloud& cloud, const WriteOptions& options) {
  checkWritable(cloud, path);
  options.validate();
  WriteOptions opts = options;
  if (opts.las_point_format < 0) opts.las_point_format = needsExtendedFormat(cloud) ? 6 : 1;
  // The LAS offset is the cloud's origin; if the local coordinates are too large for 32-bit
  // integers at this scale (an absolute UTM cloud with origin 0), move it to the points.
  Eigen::Vector3d lo, hi;
  cloud.bounds(lo, hi);
  Eigen::Vector3d origin = cloud.origin();
  const double limit = 0.99 * std::numeric_limits<std::int32_t>::max();
  for (int a = 0; a < 3; ++a) {
    const double span = std::max(std::abs(lo[a]), std::abs(hi[a])) / opts.las_scale[a];
    if (span > limit) origin[a] += std::floor(0.5 * (lo[a] + hi[a]));
  }
  LasWriter writer;
  writer.open(path, opts, origin);
  writer.write(cloud);
  writer.close();
}

}  // namespace detail
}  // namespace sylva::io
