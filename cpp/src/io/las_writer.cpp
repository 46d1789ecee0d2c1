// LAS/LAZ writer for clouds: LAS 1.2 for point formats 0-3, 1.3 for 4-5, 1.4 for 6-10. The LAS
// offset is the writer's origin, so re-centred coordinates are quantised exactly
// (X = round(x / scale)) and survive a round trip at the scale. Records are built here and
// handed to the record sink, which writes LAS or LAZ and patches the header at close with the
// point count, points by return and the bounds of what was written.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>

#include "io_detail.hpp"
#include "las_record_sink.hpp"

namespace sylva::io {
namespace {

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
  detail::LasRecordSink sink;
  std::string path;
  WriteOptions options;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  int format = 1;
  int minor = 2;
  std::vector<std::uint8_t> buffer;
};

LasWriter::LasWriter() = default;
LasWriter::~LasWriter() {
  try {
    close();
  } catch (...) {  // destructors must not throw; close() reports errors to callers who call it
  }
}

bool LasWriter::isOpen() const { return impl_ != nullptr; }
std::uint64_t LasWriter::pointsWritten() const { return impl_ ? impl_->sink.count() : 0; }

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
  const CloudFormat format = options.format != CloudFormat::Unknown ? options.format : formatFromExtension(path);
  detail::SinkLayout layout;
  layout.point_format = impl->format;
  layout.record_length = static_cast<std::size_t>(detail::kLasRecordSize[static_cast<std::size_t>(impl->format)]);
  layout.compress = format == CloudFormat::Laz;
  layout.laz_chunk_size = options.laz_chunk_size;
  const double scale[3] = {options.las_scale.x(), options.las_scale.y(), options.las_scale.z()};
  const double offset[3] = {origin.x(), origin.y(), origin.z()};
  layout.header = detail::makeLasHeaderTemplate(impl->minor, options.las_system_identifier,
                                                options.las_generating_software, scale, offset,
                                                impl->format >= 6 || !options.crs_wkt.empty());
  if (!options.crs_wkt.empty()) {
    // OGC WKT VLR (LAS 1.4 R15 Sec. 2.5), null-terminated.
    const std::size_t len = options.crs_wkt.size() + 1;
    require(len <= 65535, "WriteOptions.crs_wkt is longer than a VLR can hold (65534 bytes)");
    detail::SinkRecord wkt;
    wkt.user_id = "LASF_Projection";
    wkt.record_id = 2112;
    wkt.description = "OGC coordinate system WKT";
    wkt.payload.assign(options.crs_wkt.begin(), options.crs_wkt.end());
    wkt.payload.push_back(0);
    layout.vlrs.push_back(std::move(wkt));
  }
  impl->sink.open(path, std::move(layout));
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
  if (w.sink.count() + n > std::numeric_limits<std::uint32_t>::max() && w.minor < 4) {
    throw InvalidArgument("LasWriter " + w.path + ": more than 2^32-1 points need LAS 1.4 (las_point_format 6-10)");
  }
  const std::size_t rl = static_cast<std::size_t>(detail::kLasRecordSize[static_cast<std::size_t>(w.format)]);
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
  }
  w.sink.write(w.buffer.data(), n);
}

void LasWriter::close() {
  if (!impl_) return;
  std::unique_ptr<Impl> impl = std::move(impl_);
  impl->sink.close();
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
