// LAS/LAZ reader base: header, VLRs and EVLRs (ASPRS LAS 1.4 R15; 1.0-1.3 are prefixes of its
// header), origin, record decoding and the xy box filter. Written here because Debian 12 has
// no LAS library (DESIGN.md). The header is checked field by field before any point is
// decoded, so an inconsistent file is an IoError at open, naming the byte offset. Records are
// decoded in big blocks with fixed per-format byte offsets (no per-point virtual call), in
// parallel with TBB; every point is independent, so the result does not depend on the thread
// count.
#include "las_point_reader.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "the LAS reader assumes a little-endian host (LAS is little-endian)"
#endif

namespace sylva::io::detail {

const int kLasRecordSize[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};

namespace {

std::string fixedString(const std::uint8_t* p, std::size_t n) {
  std::size_t len = 0;
  while (len < n && p[len] != 0) ++len;
  std::string s(reinterpret_cast<const char*>(p), len);
  while (!s.empty() && (s.back() == ' ')) s.pop_back();
  return s;
}

bool formatHasGpsTime(int f) { return f == 1 || f >= 3; }

// A whole-file read fills hundreds of MB of fresh memory; with 4 KiB pages the page faults
// cost more CPU than the decoding. Ask for transparent huge pages (THP "madvise" mode, the
// Debian default); harmless where unsupported.
void adviseHugePages(const void* data, std::size_t bytes) {
  constexpr std::uintptr_t kPage = 4096;
  if (bytes < (std::size_t{8} << 20)) return;
  const auto begin = (reinterpret_cast<std::uintptr_t>(data) + kPage - 1) & ~(kPage - 1);
  const auto end = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(kPage - 1);
#ifdef MADV_HUGEPAGE
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
  (void)begin;
  (void)end;
#endif
}

template <class T>
void allocateAdvised(std::vector<T>& v, std::size_t n) {
  v.reserve(n);
  adviseHugePages(v.data(), n * sizeof(T));
  v.resize(n);
}

// VLR payloads are at most 65535 bytes and always kept (a LAS/LAZ copy writes them back);
// EVLRs can hold waveforms of gigabytes, so only small ones are kept in memory.
constexpr std::uint64_t kMaxKeptVlrPayload = 65535;
constexpr std::uint64_t kMaxKeptEvlrPayload = std::uint64_t{1} << 20;

}  // namespace

LasPointReader::LasPointReader(const std::string& path, CloudFormat format, const ReadOptions& options)
    : ReaderBase(path, format, options) {
  filtering_ = !options_.xy_box.isEmpty();
  readHeader();
}

void LasPointReader::readHeader() {
  const std::string& path = report_.path;
  const std::uint64_t file_size = fileSize(path);
  header_.file_size = file_size;
  file_.f = std::fopen(path.c_str(), "rb");
  if (!file_.f) throw IoError(path, "cannot open file for reading");
  std::array<std::uint8_t, 375> h{};
  const std::size_t head_len = static_cast<std::size_t>(std::min<std::uint64_t>(file_size, h.size()));
  if (std::fread(h.data(), 1, head_len, file_.f) != head_len) throw IoError(path, 0, "cannot read the LAS header");
  if (head_len < 4 || std::memcmp(h.data(), "LASF", 4) != 0) {
    std::string got;
    for (std::size_t i = 0; i < std::min<std::size_t>(head_len, 4); ++i) {
      const unsigned char c = h[i];
      got += (c >= 32 && c < 127) ? static_cast<char>(c) : '?';
    }
    throw IoError(path, 0, "wrong magic '" + got + "', a LAS file starts with 'LASF'");
  }
  if (file_size < 227) {
    throw IoError(path, static_cast<std::int64_t>(file_size),
                  "truncated LAS header: the file ends after " + std::to_string(file_size) +
                      " bytes, a LAS header has at least 227");
  }
  const int vmajor = h[24];
  const int vminor = h[25];
  if (vmajor != 1 || vminor > 4) {
    throw IoError(path, 24, "unsupported LAS version " + std::to_string(vmajor) + "." + std::to_string(vminor) +
                                " (supported: 1.0-1.4)");
  }
  info_.las_version_major = vmajor;
  info_.las_version_minor = vminor;
  header_.version_minor = vminor;
  info_.las_system_identifier = fixedString(h.data() + 26, 32);
  info_.las_generating_software = fixedString(h.data() + 58, 32);
  const std::uint16_t header_size = readLe<std::uint16_t>(h.data() + 94);
  const std::uint16_t min_header = vminor <= 2 ? 227 : (vminor == 3 ? 235 : 375);
  if (header_size < min_header) {
    throw IoError(path, 94, "header size " + std::to_string(header_size) + " is smaller than LAS 1." +
                                std::to_string(vminor) + " requires (" + std::to_string(min_header) + ")");
  }
  if (header_size > file_size) {
    throw IoError(path, static_cast<std::int64_t>(file_size),
                  "truncated LAS header: header size is " + std::to_string(header_size) +
                      " bytes but the file ends at byte " + std::to_string(file_size));
  }
  header_.header_size = header_size;
  const std::uint32_t data_offset = readLe<std::uint32_t>(h.data() + 96);
  if (data_offset < header_size) {
    throw IoError(path, 96, "offset to point data " + std::to_string(data_offset) +
                                " lies inside the header (" + std::to_string(header_size) + " bytes)");
  }
  header_.data_offset = data_offset;
  const std::uint8_t format_byte = h[104];
  // LASzip marks compressed files by setting bit 7 (bit 6 in early versions) of the format.
  header_.compressed = (format_byte & 0xC0) != 0;
  const int format = format_byte & 0x3F;
  if (format > 10) {
    throw IoError(path, 104, "unknown point data format " + std::to_string(format) + " (LAS defines 0-10)");
  }
  header_.point_format = format;
  if (format >= 6 && vminor < 4) {
    warn("point data format " + std::to_string(format) + " in a LAS 1." + std::to_string(vminor) +
         " file (it needs LAS 1.4); read anyway");
  } else if (format >= 4 && vminor < 3) {
    warn("point data format " + std::to_string(format) + " in a LAS 1." + std::to_string(vminor) +
         " file (it needs LAS 1.3); read anyway");
  }
  const std::uint16_t record_length = readLe<std::uint16_t>(h.data() + 105);
  const std::size_t standard = static_cast<std::size_t>(kLasRecordSize[static_cast<std::size_t>(format)]);
  if (record_length < standard) {
    throw IoError(path, 105, "point record length " + std::to_string(record_length) + " is shorter than format " +
                                 std::to_string(format) + " needs (" + std::to_string(standard) + ")");
  }
  header_.record_length = record_length;
  const std::uint32_t legacy_count = readLe<std::uint32_t>(h.data() + 107);
  for (int a = 0; a < 3; ++a) {
    header_.scale[a] = readLe<double>(h.data() + 131 + 8 * a);
    header_.offset[a] = readLe<double>(h.data() + 155 + 8 * a);
    if (!std::isfinite(header_.scale[a]) || header_.scale[a] == 0.0) {
      throw IoError(path, 131 + 8 * a, std::string("scale factor of ") + "xyz"[a] + " is " +
                                           std::to_string(header_.scale[a]) + " (must be finite and non-zero)");
    }
    if (!std::isfinite(header_.offset[a])) {
      throw IoError(path, 155 + 8 * a, std::string("offset of ") + "xyz"[a] + " is not finite");
    }
    info_.max[a] = readLe<double>(h.data() + 179 + 16 * a);
    info_.min[a] = readLe<double>(h.data() + 187 + 16 * a);
  }
  std::uint64_t count = legacy_count;
  std::uint64_t waveform_start = 0;
  if (vminor >= 3) waveform_start = readLe<std::uint64_t>(h.data() + 227);
  if (vminor >= 4) {
    header_.evlr_start = readLe<std::uint64_t>(h.data() + 235);
    header_.evlr_count = readLe<std::uint32_t>(h.data() + 243);
    const std::uint64_t count64 = readLe<std::uint64_t>(h.data() + 247);
    if (count64 != 0) {
      if (legacy_count != 0 && legacy_count != count64) {
        warn("legacy point count " + std::to_string(legacy_count) + " differs from the LAS 1.4 count " +
             std::to_string(count64) + "; using the LAS 1.4 count");
      }
      count = count64;
    }
  }
  header_.count = count;
  header_.raw.assign(h.begin(), h.begin() + std::min<std::size_t>(header_size, h.size()));
  if (header_size > h.size()) {
    header_.raw.resize(header_size);
    seekRead(h.size(), header_.raw.data() + h.size(), header_size - h.size());
  }
  info_.point_count = count;
  report_.points_in_header = count;
  info_.las_point_format = format;
  info_.las_record_length = static_cast<int>(record_length);
  info_.las_extra_bytes = static_cast<int>(record_length - standard);
  info_.las_scale = Eigen::Vector3d(header_.scale[0], header_.scale[1], header_.scale[2]);
  info_.las_offset = Eigen::Vector3d(header_.offset[0], header_.offset[1], header_.offset[2]);
  info_.has_intensity = info_.has_classification = info_.has_return_number = true;
  info_.has_timestamp = formatHasGpsTime(format);

  if (data_offset > file_size) {
    throw IoError(path, static_cast<std::int64_t>(file_size),
                  "truncated: point data should start at byte " + std::to_string(data_offset) +
                      " but the file ends at byte " + std::to_string(file_size));
  }
  std::uint64_t data_end = data_offset;
  if (!header_.compressed) {
    // The point data must be complete: the header's count against the file size.
    const std::uint64_t available = (file_size - data_offset) / record_length;
    if (count > available) {
      throw IoError(path, static_cast<std::int64_t>(file_size),
                    "truncated: the header claims " + std::to_string(count) + " points of " +
                        std::to_string(record_length) + " bytes from byte " + std::to_string(data_offset) +
                        ", but the point data ends at byte " + std::to_string(file_size) + " after " +
                        std::to_string(available) + " complete points");
    }
    data_end = data_offset + count * record_length;
    if (data_end < file_size && header_.evlr_count == 0 && waveform_start == 0) {
      warn(std::to_string(file_size - data_end) + " bytes after the " + std::to_string(count) +
           " point records (from byte " + std::to_string(data_end) + ") ignored");
    }
  }
  readVlrs();
  if (header_.evlr_count > 0) readEvlrs(data_end);
}

void LasPointReader::finishOpen() {
  bounds_valid_ = info_.min.allFinite() && info_.max.allFinite() && (info_.min.array() <= info_.max.array()).all();
  if (!bounds_valid_ && header_.count > 0) warn("header bounds are not usable (non-finite or min > max)");
  if (options_.recentre) {
    info_.origin = bounds_valid_ ? floorOrigin(info_.min) : floorOrigin(info_.las_offset);
  }
  // Every decoded coordinate X * scale + (offset - origin) must be finite for any 32-bit X;
  // a wild header (bit flips) must not turn into inf. Fall back to the offset, then fail.
  auto decodable = [&]() {
    for (int a = 0; a < 3; ++a) {
      shift_[a] = header_.offset[a] - info_.origin[a];
      if (!std::isfinite(2147483648.0 * std::abs(header_.scale[a]) + std::abs(shift_[a]))) return false;
    }
    return true;
  };
  if (!decodable() && options_.recentre) {
    info_.origin = floorOrigin(info_.las_offset);
    if (!info_.origin.allFinite()) info_.origin.setZero();
  }
  if (!decodable()) {
    throw IoError(report_.path, 131, "scale factors and offsets overflow double for 32-bit coordinates (" +
                                         std::to_string(header_.scale[0]) + ", " + std::to_string(header_.offset[0]) +
                                         ")");
  }
  for (int a = 0; a < 3; ++a) {
    if (std::abs(header_.scale[a]) < 1e-9 || std::abs(header_.scale[a]) > 1e3) {
      warn(std::string("implausible scale factor ") + "xyz"[a] + " = " + std::to_string(header_.scale[a]));
    }
  }
}

void LasPointReader::readVlrs() {
  const std::uint32_t n_vlrs = readLe<std::uint32_t>(header_.raw.data() + 100);
  std::uint64_t pos = header_.header_size;
  const std::uint64_t data_offset = header_.data_offset;
  for (std::uint32_t i = 0; i < n_vlrs; ++i) {
    if (pos + 54 > data_offset) {
      warn("VLR " + std::to_string(i) + " at byte " + std::to_string(pos) +
           " would overlap the point data; this and later VLRs ignored");
      return;
    }
    std::array<std::uint8_t, 54> v{};
    seekRead(pos, v.data(), v.size());
    LasRecordEntry e;
    e.reserved = readLe<std::uint16_t>(v.data());
    e.user_id = fixedString(v.data() + 2, 16);
    e.record_id = readLe<std::uint16_t>(v.data() + 18);
    e.payload_length = readLe<std::uint16_t>(v.data() + 20);
    e.description = fixedString(v.data() + 22, 32);
    e.payload_offset = pos + 54;
    if (pos + 54 + e.payload_length > data_offset) {
      warn("VLR " + std::to_string(i) + " at byte " + std::to_string(pos) + " (" + e.user_id + " " +
           std::to_string(e.record_id) + ", " + std::to_string(e.payload_length) +
           " bytes) runs into the point data; this and later VLRs ignored");
      return;
    }
    pos += 54 + e.payload_length;
    header_.vlrs.push_back(keepRecord(std::move(e), kMaxKeptVlrPayload));
  }
}

void LasPointReader::readEvlrs(std::uint64_t data_end) {
  std::uint64_t pos = header_.evlr_start;
  const std::uint64_t file_size = header_.file_size;
  if (pos < data_end) {
    warn("EVLR start " + std::to_string(pos) + " lies inside the point data; EVLRs ignored");
    return;
  }
  for (std::uint32_t i = 0; i < header_.evlr_count; ++i) {
    if (pos > file_size || file_size - pos < 60) {
      warn("EVLR " + std::to_string(i) + " at byte " + std::to_string(pos) +
           " is cut off by the end of the file; this and later EVLRs ignored");
      return;
    }
    std::array<std::uint8_t, 60> v{};
    seekRead(pos, v.data(), v.size());
    LasRecordEntry e;
    e.reserved = readLe<std::uint16_t>(v.data());
    e.user_id = fixedString(v.data() + 2, 16);
    e.record_id = readLe<std::uint16_t>(v.data() + 18);
    e.payload_length = readLe<std::uint64_t>(v.data() + 20);
    e.description = fixedString(v.data() + 28, 32);
    e.payload_offset = pos + 60;
    if (e.payload_length > file_size - pos - 60) {
      warn("EVLR " + std::to_string(i) + " at byte " + std::to_string(pos) + " claims " +
           std::to_string(e.payload_length) + " bytes, past the end of the file; this and later EVLRs ignored");
      return;
    }
    pos += 60 + e.payload_length;
    header_.evlrs.push_back(keepRecord(std::move(e), kMaxKeptEvlrPayload));
  }
}

LasRecordEntry LasPointReader::keepRecord(LasRecordEntry e, std::uint64_t max_payload) {
  if (e.payload_length <= max_payload) {
    e.payload.resize(static_cast<std::size_t>(e.payload_length));
    if (!e.payload.empty()) seekRead(e.payload_offset, e.payload.data(), e.payload.size());
  }
  if (e.user_id == "LASF_Projection") {
    if (e.record_id == 34735) info_.las_has_geotiff_keys = true;
    // OGC coordinate system WKT (LAS 1.4 R15 Sec. 2.5); the first one found wins.
    if (e.record_id == 2112 && info_.crs_wkt.empty() && e.payload_length > 0) {
      if (e.payload.empty()) {
        warn("WKT record of " + std::to_string(e.payload_length) + " bytes ignored (larger than 1 MiB)");
      } else {
        std::string wkt(e.payload.begin(), e.payload.end());
        const auto end = wkt.find('\0');
        if (end != std::string::npos) wkt.resize(end);
        info_.crs_wkt = wkt;
      }
    }
  }
  return e;
}

void LasPointReader::seekRead(std::uint64_t pos, std::uint8_t* dst, std::size_t n) {
  if (std::fseek(file_.f, static_cast<long>(pos), SEEK_SET) != 0 || std::fread(dst, 1, n, file_.f) != n) {
    throw IoError(report_.path, static_cast<std::int64_t>(pos), "cannot read " + std::to_string(n) + " bytes");
  }
}

void LasPointReader::readRecords(std::size_t n, std::uint8_t* dst) {
  if (n > remaining()) throw std::logic_error("LasPointReader::readRecords past the last point");
  if (n == 0) return;
  fetch(n, dst);
  fetched_ += n;
}

std::size_t LasPointReader::readRecordsInBox(std::size_t n, std::uint8_t* dst) {
  readRecords(n, dst);
  return filtering_ ? filter(dst, n) : n;
}

bool LasPointReader::boxExcludesFile() const {
  if (!filtering_ || !bounds_valid_) return false;
  const Eigen::AlignedBox2d file_box(info_.min.head<2>(), info_.max.head<2>());
  // A tolerance of one quantum: header bounds are rounded by some writers.
  const Eigen::Vector2d q(std::abs(header_.scale[0]), std::abs(header_.scale[1]));
  const Eigen::AlignedBox2d grown(file_box.min() - q, file_box.max() + q);
  return !grown.intersects(options_.xy_box);
}

std::size_t LasPointReader::readChunk(PointCloud& out, std::size_t max_points) {
  out = PointCloud();
  out.setOrigin(info_.origin);
  if (max_points == 0) return 0;
  if (boxExcludesFile()) {
    report_.points_outside_box += remaining();
    fetched_ = header_.count;
    return 0;
  }
  const std::size_t rl = header_.record_length;
  while (remaining() > 0) {
    const std::size_t n =
        std::max<std::size_t>(1, blockHint(static_cast<std::size_t>(std::min<std::uint64_t>(max_points, remaining()))));
    buffer_.resize(n * rl);
    readRecords(n, buffer_.data());
    const std::size_t kept = filtering_ ? filter(buffer_.data(), n) : n;
    if (kept == 0) continue;
    allocate(out, kept);
    decode(buffer_.data(), kept, out, 0);
    report_.points_read += kept;
    return kept;
  }
  return 0;
}

void LasPointReader::readAll(PointCloud& out) {
  out = PointCloud();
  out.setOrigin(info_.origin);
  if (boxExcludesFile()) {
    report_.points_outside_box += remaining();
    fetched_ = header_.count;
    return;
  }
  const std::size_t rl = header_.record_length;
  if (filtering_) {
    PointCloud chunk;
    while (readChunk(chunk, options_.chunk_points) > 0) out.append(chunk);
    return;
  }
  const std::size_t total = static_cast<std::size_t>(remaining());
  allocate(out, total);
  std::size_t row = 0;
  while (row < total) {
    const std::size_t n = std::min(options_.chunk_points, total - row);
    buffer_.resize(n * rl);
    readRecords(n, buffer_.data());
    decode(buffer_.data(), n, out, row);
    row += n;
    report_.points_read += n;
  }
}

std::size_t LasPointReader::filter(std::uint8_t* records, std::size_t n) {
  const std::size_t rl = header_.record_length;
  const double sx = header_.scale[0], sy = header_.scale[1];
  const double ox = header_.offset[0], oy = header_.offset[1];
  const Eigen::AlignedBox2d& box = options_.xy_box;
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* p = records + i * rl;
    const double x = readLe<std::int32_t>(p) * sx + ox;
    const double y = readLe<std::int32_t>(p + 4) * sy + oy;
    if (x >= box.min().x() && x <= box.max().x() && y >= box.min().y() && y <= box.max().y()) {
      if (kept != i) std::memmove(records + kept * rl, p, rl);
      ++kept;
    }
  }
  report_.points_outside_box += n - kept;
  return kept;
}

void LasPointReader::allocate(PointCloud& out, std::size_t n) const {
  out.xyz().resize(static_cast<Eigen::Index>(n), 3);
  adviseHugePages(out.xyz().data(), 3 * n * sizeof(double));
  if (!options_.read_attributes) return;
  allocateAdvised(out.intensity, n);
  allocateAdvised(out.classification, n);
  allocateAdvised(out.return_number, n);
  if (info_.has_timestamp) allocateAdvised(out.timestamp, n);
}

void LasPointReader::decode(const std::uint8_t* records, std::size_t n, PointCloud& out, std::size_t row0) {
  const int format = header_.point_format;
  const bool legacy = format <= 5;
  const std::size_t rl = header_.record_length;
  const std::uint8_t return_mask = legacy ? 0x07 : 0x0F;
  const std::size_t class_at = legacy ? 15 : 16;
  const std::uint8_t class_mask = legacy ? 0x1F : 0xFF;
  const std::size_t gps_at = legacy ? 20 : 22;
  const bool attributes = options_.read_attributes;
  const bool gps = attributes && info_.has_timestamp;
  const double sx = header_.scale[0], sy = header_.scale[1], sz = header_.scale[2];
  const double tx = shift_[0], ty = shift_[1], tz = shift_[2];
  double* xyz = out.xyz().data();
  float* intensity = attributes ? out.intensity.data() : nullptr;
  std::uint8_t* cls = attributes ? out.classification.data() : nullptr;
  std::uint8_t* ret = attributes ? out.return_number.data() : nullptr;
  double* time = gps ? out.timestamp.data() : nullptr;
  auto records_to_points = [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const std::uint8_t* p = records + i * rl;
      const std::size_t o = row0 + i;
      // x = X * scale + (offset - origin): the subtraction of two large numbers happens once.
      xyz[3 * o + 0] = readLe<std::int32_t>(p + 0) * sx + tx;
      xyz[3 * o + 1] = readLe<std::int32_t>(p + 4) * sy + ty;
      xyz[3 * o + 2] = readLe<std::int32_t>(p + 8) * sz + tz;
      if (attributes) {
        intensity[o] = static_cast<float>(readLe<std::uint16_t>(p + 12));
        ret[o] = static_cast<std::uint8_t>(p[14] & return_mask);
        cls[o] = static_cast<std::uint8_t>(p[class_at] & class_mask);
        if (gps) time[o] = readLe<double>(p + gps_at);
      }
    }
  };
  const tbb::blocked_range<std::size_t> all(0, n, 16384);
  if (options_.threads > 0) {
    // At most options_.threads threads, whatever arena the caller runs in (a regional job's
    // tile task runs one per core).
    tbb::task_arena arena(static_cast<int>(options_.threads));
    arena.execute([&] { tbb::parallel_for(all, records_to_points); });
  } else {
    tbb::parallel_for(all, records_to_points);
  }
  checkBounds(out, row0, n);
}

// Points outside the header bounds mean a stale or wrong header: say so once.
void LasPointReader::checkBounds(const PointCloud& out, std::size_t row0, std::size_t n) {
  if (!bounds_valid_ || bounds_warned_ || n == 0) return;
  const auto block = out.xyz().middleRows(static_cast<Eigen::Index>(row0), static_cast<Eigen::Index>(n));
  const Eigen::Vector3d lo = block.colwise().minCoeff().transpose() + info_.origin;
  const Eigen::Vector3d hi = block.colwise().maxCoeff().transpose() + info_.origin;
  for (int a = 0; a < 3; ++a) {
    const double tol = std::abs(header_.scale[a]) + 1e-9 * std::max(std::abs(info_.min[a]), std::abs(info_.max[a]));
    if (lo[a] < info_.min[a] - tol || hi[a] > info_.max[a] + tol) {
      warn(std::string("points lie outside the header bounds in ") + "xyz"[a] + " ([" + std::to_string(lo[a]) +
           ", " + std::to_string(hi[a]) + "] vs header [" + std::to_string(info_.min[a]) + ", " +
           std::to_string(info_.max[a]) + "])");
      bounds_warned_ = true;
      return;
    }
  }
}

std::unique_ptr<ReaderBase> openLas(const std::string& path, const ReadOptions& options) {
  // The compression bits decide, not the extension: a LAZ file named .las is read as LAZ.
  std::uint8_t head[105] = {};
  {
    File f;
    f.f = std::fopen(path.c_str(), "rb");
    if (!f.f) throw IoError(path, "cannot open file for reading");
    const std::size_t got = std::fread(head, 1, sizeof(head), f.f);
    if (got == sizeof(head) && (head[104] & 0xC0) != 0) return openLazRecords(path, options);
  }
  return openLasRecords(path, options);
}

}  // namespace sylva::io::detail
