// LAS 1.0-1.4 reader (ASPRS LAS specification R15 for 1.4; 1.0-1.3 are prefixes of its
// header). Written here because Debian 12 has no LAS library (DESIGN.md). The header is
// checked field by field against the file size before any point is decoded, so a
// truncated or inconsistent file is an IoError at open, naming the byte offset.
// Decoding works on big blocks of records with fixed per-format byte offsets (no per-point
// virtual call) and runs in parallel with TBB; every point is independent, so the result
// does not depend on the thread count.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>

#include "io_detail.hpp"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "the LAS reader assumes a little-endian host (LAS is little-endian)"
#endif

namespace sylva::io::detail {
namespace {

template <class T>
T rd(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

std::string fixedString(const std::uint8_t* p, std::size_t n) {
  std::size_t len = 0;
  while (len < n && p[len] != 0) ++len;
  std::string s(reinterpret_cast<const char*>(p), len);
  while (!s.empty() && (s.back() == ' ')) s.pop_back();
  return s;
}

// Standard record sizes of point data formats 0-10 (LAS 1.4 R15 Table 7 ff.).
constexpr std::array<int, 11> kRecordSize = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};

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

class LasReader final : public ReaderBase {
 public:
  LasReader(const std::string& path, const ReadOptions& options) : ReaderBase(path, CloudFormat::Las, options) {
    readHeader(path);
  }

  std::size_t readChunk(PointCloud& out, std::size_t max_points) override {
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(max_points, count_ - next_));
    out = PointCloud();
    out.setOrigin(info_.origin);
    if (n == 0) return 0;
    allocate(out, n);
    readBlock(n);
    decode(n, out, 0);
    next_ += n;
    report_.points_read += n;
    return n;
  }

  void readAll(PointCloud& out) override {
    const std::size_t total = static_cast<std::size_t>(count_ - next_);
    out = PointCloud();
    out.setOrigin(info_.origin);
    allocate(out, total);
    std::size_t row = 0;
    while (row < total) {
      const std::size_t n = std::min(options_.chunk_points, total - row);
      readBlock(n);
      decode(n, out, row);
      row += n;
      next_ += n;
      report_.points_read += n;
    }
  }

 private:
  void readHeader(const std::string& path) {
    const std::uint64_t file_size = fileSize(path);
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
    info_.las_system_identifier = fixedString(h.data() + 26, 32);
    info_.las_generating_software = fixedString(h.data() + 58, 32);
    const std::uint16_t header_size = rd<std::uint16_t>(h.data() + 94);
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
    const std::uint32_t data_offset = rd<std::uint32_t>(h.data() + 96);
    if (data_offset < header_size) {
      throw IoError(path, 96, "offset to point data " + std::to_string(data_offset) +
                                  " lies inside the header (" + std::to_string(header_size) + " bytes)");
    }
    const std::uint32_t n_vlrs = rd<std::uint32_t>(h.data() + 100);
    const std::uint8_t format_byte = h[104];
    if (format_byte & 0xC0) {
      throw IoError(path, 104, "point data format byte " + std::to_string(format_byte) +
                                   " has the LAZ compression bits set: LAZ is not supported, decompress it first "
                                   "(e.g. laszip -i in.laz -o out.las)");
    }
    if (format_byte > 10) {
      throw IoError(path, 104, "unknown point data format " + std::to_string(format_byte) + " (LAS defines 0-10)");
    }
    format_ = format_byte;
    if (format_ >= 6 && vminor < 4) {
      warn("point data format " + std::to_string(format_) + " in a LAS 1." + std::to_string(vminor) +
           " file (it needs LAS 1.4); read anyway");
    } else if (format_ >= 4 && vminor < 3) {
      warn("point data format " + std::to_string(format_) + " in a LAS 1." + std::to_string(vminor) +
           " file (it needs LAS 1.3); read anyway");
    }
    record_length_ = rd<std::uint16_t>(h.data() + 105);
    const std::size_t standard = static_cast<std::size_t>(kRecordSize[static_cast<std::size_t>(format_)]);
    if (record_length_ < standard) {
      throw IoError(path, 105, "point record length " + std::to_string(record_length_) + " is shorter than format " +
                                   std::to_string(format_) + " needs (" + std::to_string(standard) + ")");
    }
    const std::uint32_t legacy_count = rd<std::uint32_t>(h.data() + 107);
    for (int a = 0; a < 3; ++a) {
      scale_[a] = rd<double>(h.data() + 131 + 8 * a);
      offset_[a] = rd<double>(h.data() + 155 + 8 * a);
      if (!std::isfinite(scale_[a]) || scale_[a] == 0.0) {
        throw IoError(path, 131 + 8 * a, std::string("scale factor of ") + "xyz"[a] + " is " +
                                             std::to_string(scale_[a]) + " (must be finite and non-zero)");
      }
      if (!std::isfinite(offset_[a])) {
        throw IoError(path, 155 + 8 * a, std::string("offset of ") + "xyz"[a] + " is not finite");
      }
      info_.max[a] = rd<double>(h.data() + 179 + 16 * a);
      info_.min[a] = rd<double>(h.data() + 187 + 16 * a);
    }
    count_ = legacy_count;
    std::uint64_t evlr_start = 0;
    std::uint32_t n_evlrs = 0;
    std::uint64_t waveform_start = 0;
    if (vminor >= 3) waveform_start = rd<std::uint64_t>(h.data() + 227);
    if (vminor >= 4) {
      evlr_start = rd<std::uint64_t>(h.data() + 235);
      n_evlrs = rd<std::uint32_t>(h.data() + 243);
      const std::uint64_t count64 = rd<std::uint64_t>(h.data() + 247);
      if (count64 != 0) {
        if (legacy_count != 0 && legacy_count != count64) {
          warn("legacy point count " + std::to_string(legacy_count) + " differs from the LAS 1.4 count " +
               std::to_string(count64) + "; using the LAS 1.4 count");
        }
        count_ = count64;
      }
    }
    info_.point_count = count_;
    report_.points_in_header = count_;
    info_.las_point_format = format_;
    info_.las_record_length = static_cast<int>(record_length_);
    info_.las_extra_bytes = static_cast<int>(record_length_ - standard);
    info_.las_scale = Eigen::Vector3d(scale_[0], scale_[1], scale_[2]);
    info_.las_offset = Eigen::Vector3d(offset_[0], offset_[1], offset_[2]);
    info_.has_intensity = info_.has_classification = info_.has_return_number = true;
    info_.has_timestamp = formatHasGpsTime(format_);

    // The point data must be complete: the header's count against the file size.
    if (data_offset > file_size) {
      throw IoError(path, static_cast<std::int64_t>(file_size),
                    "truncated: point data should start at byte " + std::to_string(data_offset) +
                        " but the file ends at byte " + std::to_string(file_size));
    }
    const std::uint64_t available = (file_size - data_offset) / record_length_;
    if (count_ > available) {
      throw IoError(path, static_cast<std::int64_t>(file_size),
                    "truncated: the header claims " + std::to_string(count_) + " points of " +
                        std::to_string(record_length_) + " bytes from byte " + std::to_string(data_offset) +
                        ", but the point data ends at byte " + std::to_string(file_size) + " after " +
                        std::to_string(available) + " complete points");
    }
    data_offset_ = data_offset;
    const std::uint64_t data_end = data_offset + count_ * record_length_;
    if (data_end < file_size && n_evlrs == 0 && waveform_start == 0) {
      warn(std::to_string(file_size - data_end) + " bytes after the " + std::to_string(count_) +
           " point records (from byte " + std::to_string(data_end) + ") ignored");
    }

    readVlrs(path, header_size, n_vlrs, data_offset);
    if (n_evlrs > 0) readEvlrs(path, evlr_start, n_evlrs, file_size, data_end);

    bounds_valid_ = info_.min.allFinite() && info_.max.allFinite() && (info_.min.array() <= info_.max.array()).all();
    if (!bounds_valid_ && count_ > 0) warn("header bounds are not usable (non-finite or min > max)");
    if (options_.recentre) {
      info_.origin = bounds_valid_ ? floorOrigin(info_.min) : floorOrigin(info_.las_offset);
    }
    // Every decoded coordinate X * scale + (offset - origin) must be finite for any 32-bit X;
    // a wild header (bit flips) must not turn into inf. Fall back to the offset, then fail.
    auto decodable = [&]() {
      for (int a = 0; a < 3; ++a) {
        shift_[a] = offset_[a] - info_.origin[a];
        if (!std::isfinite(2147483648.0 * std::abs(scale_[a]) + std::abs(shift_[a]))) return false;
      }
      return true;
    };
    if (!decodable() && options_.recentre) {
      info_.origin = floorOrigin(info_.las_offset);
      if (!info_.origin.allFinite()) info_.origin.setZero();
    }
    if (!decodable()) {
      throw IoError(path, 131, "scale factors and offsets overflow double for 32-bit coordinates (" +
                                   std::to_string(scale_[0]) + ", " + std::to_string(offset_[0]) + ")");
    }
    for (int a = 0; a < 3; ++a) {
      if (std::abs(scale_[a]) < 1e-9 || std::abs(scale_[a]) > 1e3) {
        warn(std::string("implausible scale factor ") + "xyz"[a] + " = " + std::to_string(scale_[a]));
      }
    }
    if (std::fseek(file_.f, 0, SEEK_SET) != 0) throw IoError(path, "cannot seek");
    position_ = 0;
  }

  void readVlrs(const std::string& path, std::uint64_t pos, std::uint32_t n_vlrs, std::uint64_t data_offset) {
    for (std::uint32_t i = 0; i < n_vlrs; ++i) {
      if (pos + 54 > data_offset) {
        warn("VLR " + std::to_string(i) + " at byte " + std::to_string(pos) +
             " would overlap the point data; this and later VLRs ignored");
        return;
      }
      std::array<std::uint8_t, 54> v{};
      seekRead(path, pos, v.data(), v.size());
      const std::string user = fixedString(v.data() + 2, 16);
      const std::uint16_t record_id = rd<std::uint16_t>(v.data() + 18);
      const std::uint16_t length = rd<std::uint16_t>(v.data() + 20);
      if (pos + 54 + length > data_offset) {
        warn("VLR " + std::to_string(i) + " at byte " + std::to_string(pos) + " (" + user + " " +
             std::to_string(record_id) + ", " + std::to_string(length) +
             " bytes) runs into the point data; this and later VLRs ignored");
        return;
      }
      handleRecord(path, user, record_id, pos + 54, length);
      pos += 54 + length;
    }
  }

  void readEvlrs(const std::string& path, std::uint64_t pos, std::uint32_t n, std::uint64_t file_size,
                 std::uint64_t data_end) {
    if (pos < data_end) {
      warn("EVLR start " + std::to_string(pos) + " lies inside the point data; EVLRs ignored");
      return;
    }
    for (std::uint32_t i = 0; i < n; ++i) {
      if (pos > file_size || file_size - pos < 60) {
        warn("EVLR " + std::to_string(i) + " at byte " + std::to_string(pos) +
             " is cut off by the end of the file; this and later EVLRs ignored");
        return;
      }
      std::array<std::uint8_t, 60> v{};
      seekRead(path, pos, v.data(), v.size());
      const std::string user = fixedString(v.data() + 2, 16);
      const std::uint16_t record_id = rd<std::uint16_t>(v.data() + 18);
      const std::uint64_t length = rd<std::uint64_t>(v.data() + 20);
      if (length > file_size - pos - 60) {
        warn("EVLR " + std::to_string(i) + " at byte " + std::to_string(pos) + " claims " + std::to_string(length) +
             " bytes, past the end of the file; this and later EVLRs ignored");
        return;
      }
      handleRecord(path, user, record_id, pos + 60, length);
      pos += 60 + length;
    }
  }

  void handleRecord(const std::string& path, const std::string& user, std::uint16_t record_id, std::uint64_t pos,
                    std::uint64_t length) {
    if (user != "LASF_Projection") return;
    if (record_id == 34735) info_.las_has_geotiff_keys = true;
    // OGC coordinate system WKT (LAS 1.4 R15 Sec. 2.5); the first one found wins.
    if (record_id == 2112 && info_.crs_wkt.empty() && length > 0) {
      constexpr std::uint64_t kMaxWkt = 1u << 20;  // a WKT is a few kB; refuse absurd sizes
      if (length > kMaxWkt) {
        warn("WKT record of " + std::to_string(length) + " bytes ignored (larger than 1 MiB)");
        return;
      }
      std::string wkt(static_cast<std::size_t>(length), '\0');
      seekRead(path, pos, reinterpret_cast<std::uint8_t*>(&wkt[0]), wkt.size());
      const auto end = wkt.find('\0');
      if (end != std::string::npos) wkt.resize(end);
      info_.crs_wkt = wkt;
    }
  }

  void seekRead(const std::string& path, std::uint64_t pos, std::uint8_t* dst, std::size_t n) {
    if (std::fseek(file_.f, static_cast<long>(pos), SEEK_SET) != 0 || std::fread(dst, 1, n, file_.f) != n) {
      throw IoError(path, static_cast<std::int64_t>(pos), "cannot read " + std::to_string(n) + " bytes");
    }
    position_ = pos + n;
  }

  void allocate(PointCloud& out, std::size_t n) const {
    out.xyz().resize(static_cast<Eigen::Index>(n), 3);
    adviseHugePages(out.xyz().data(), 3 * n * sizeof(double));
    if (!options_.read_attributes) return;
    allocateAdvised(out.intensity, n);
    allocateAdvised(out.classification, n);
    allocateAdvised(out.return_number, n);
    if (info_.has_timestamp) allocateAdvised(out.timestamp, n);
  }

  void readBlock(std::size_t n) {
    const std::uint64_t pos = data_offset_ + next_ * record_length_;
    const std::size_t bytes = n * record_length_;
    buffer_.resize(bytes);
    if (position_ != pos && std::fseek(file_.f, static_cast<long>(pos), SEEK_SET) != 0) {
      throw IoError(report_.path, static_cast<std::int64_t>(pos), "cannot seek to the point data");
    }
    const std::size_t got = std::fread(buffer_.data(), 1, bytes, file_.f);
    position_ = pos + got;
    if (got != bytes) {
      throw IoError(report_.path, static_cast<std::int64_t>(pos + got),
                    "unexpected end of the point data (the file changed while being read?)");
    }
  }

  void decode(std::size_t n, PointCloud& out, std::size_t row0) {
    const bool legacy = format_ <= 5;
    const std::size_t rl = record_length_;
    const std::uint8_t return_mask = legacy ? 0x07 : 0x0F;
    const std::size_t class_at = legacy ? 15 : 16;
    const std::uint8_t class_mask = legacy ? 0x1F : 0xFF;
    const std::size_t gps_at = legacy ? 20 : 22;
    const bool attributes = options_.read_attributes;
    const bool gps = attributes && info_.has_timestamp;
    const double sx = scale_[0], sy = scale_[1], sz = scale_[2];
    const double tx = shift_[0], ty = shift_[1], tz = shift_[2];
    const std::uint8_t* buf = buffer_.data();
    double* xyz = out.xyz().data();
    float* intensity = attributes ? out.intensity.data() : nullptr;
    std::uint8_t* cls = attributes ? out.classification.data() : nullptr;
    std::uint8_t* ret = attributes ? out.return_number.data() : nullptr;
    double* time = gps ? out.timestamp.data() : nullptr;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 16384), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        const std::uint8_t* p = buf + i * rl;
        const std::size_t o = row0 + i;
        // x = X * scale + (offset - origin): the subtraction of two large numbers happens once.
        xyz[3 * o + 0] = rd<std::int32_t>(p + 0) * sx + tx;
        xyz[3 * o + 1] = rd<std::int32_t>(p + 4) * sy + ty;
        xyz[3 * o + 2] = rd<std::int32_t>(p + 8) * sz + tz;
        if (attributes) {
          intensity[o] = static_cast<float>(rd<std::uint16_t>(p + 12));
          ret[o] = static_cast<std::uint8_t>(p[14] & return_mask);
          cls[o] = static_cast<std::uint8_t>(p[class_at] & class_mask);
          if (gps) time[o] = rd<double>(p + gps_at);
        }
      }
    });
    checkBounds(out, row0, n);
  }

  // Points outside the header bounds mean a stale or wrong header: say so once.
  void checkBounds(const PointCloud& out, std::size_t row0, std::size_t n) {
    if (!bounds_valid_ || bounds_warned_ || n == 0) return;
    const auto block = out.xyz().middleRows(static_cast<Eigen::Index>(row0), static_cast<Eigen::Index>(n));
    const Eigen::Vector3d lo = block.colwise().minCoeff().transpose() + info_.origin;
    const Eigen::Vector3d hi = block.colwise().maxCoeff().transpose() + info_.origin;
    for (int a = 0; a < 3; ++a) {
      const double tol = std::abs(scale_[a]) + 1e-9 * std::max(std::abs(info_.min[a]), std::abs(info_.max[a]));
      if (lo[a] < info_.min[a] - tol || hi[a] > info_.max[a] + tol) {
        warn(std::string("points lie outside the header bounds in ") + "xyz"[a] + " ([" + std::to_string(lo[a]) +
             ", " + std::to_string(hi[a]) + "] vs header [" + std::to_string(info_.min[a]) + ", " +
             std::to_string(info_.max[a]) + "])");
        bounds_warned_ = true;
        return;
      }
    }
  }

  File file_;
  std::uint64_t position_ = 0;
  int format_ = 0;
  std::size_t record_length_ = 0;
  std::uint64_t count_ = 0;
  std::uint64_t next_ = 0;
  std::uint64_t data_offset_ = 0;
  double scale_[3] = {1, 1, 1};
  double offset_[3] = {0, 0, 0};
  double shift_[3] = {0, 0, 0};
  bool bounds_valid_ = false;
  bool bounds_warned_ = false;
  std::vector<std::uint8_t> buffer_;
};

}  // namespace

std::unique_ptr<ReaderBase> openLas(const std::string& path, const ReadOptions& options) {
  return std::make_unique<LasReader>(path, options);
}

}  // namespace sylva::io::detail
