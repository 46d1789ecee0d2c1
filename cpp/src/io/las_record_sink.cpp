// LAS/LAZ record sink (see las_record_sink.hpp). LAZ files are laid out as LASzip lays them
// out: header, VLRs with the laszip VLR last, the 8-byte offset of the chunk table, the
// chunks, the chunk table, then (LAS 1.4) the EVLRs.
#include "las_record_sink.hpp"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <ctime>
#include <limits>

#include "las_point_reader.hpp"
#include "laz_format.hpp"

namespace sylva::io::detail {
namespace {

template <class T>
void put(std::vector<std::uint8_t>& b, std::size_t at, T v) {
  std::memcpy(b.data() + at, &v, sizeof(T));
}

void putString(std::vector<std::uint8_t>& b, std::size_t at, const std::string& s, std::size_t n) {
  std::memcpy(b.data() + at, s.data(), std::min(s.size(), n));
}

}  // namespace

std::vector<std::uint8_t> makeLasHeaderTemplate(int version_minor, const std::string& system_identifier,
                                                const std::string& generating_software, const double scale[3],
                                                const double offset[3], bool wkt_crs) {
  const std::uint16_t header_size = static_cast<std::uint16_t>(version_minor <= 2 ? 227 : (version_minor == 3 ? 235 : 375));
  std::vector<std::uint8_t> h(header_size, 0);
  std::memcpy(h.data(), "LASF", 4);
  std::uint16_t global_encoding = 0;
  if (version_minor >= 4 && wkt_crs) global_encoding |= 1u << 4;  // the CRS is WKT
  put(h, 6, global_encoding);
  h[24] = 1;
  h[25] = static_cast<std::uint8_t>(version_minor);
  putString(h, 26, system_identifier, 32);
  putString(h, 58, generating_software, 32);
  const std::time_t now = std::time(nullptr);
  std::tm tm_now{};
  gmtime_r(&now, &tm_now);
  put(h, 90, static_cast<std::uint16_t>(tm_now.tm_yday + 1));
  put(h, 92, static_cast<std::uint16_t>(tm_now.tm_year + 1900));
  put(h, 94, header_size);
  for (std::size_t a = 0; a < 3; ++a) {
    put(h, 131 + 8 * a, scale[a]);
    put(h, 155 + 8 * a, offset[a]);
  }
  return h;
}

struct LasRecordSink::Impl {
  File file;
  std::string path;
  SinkLayout layout;
  int minor = 2;
  std::uint32_t data_offset = 0;
  std::uint64_t count = 0;
  std::array<std::uint64_t, 15> by_return{};
  std::array<std::int64_t, 3> lo{}, hi{};
  std::uint64_t position = 0;  // write position in the file
  // LAZ
  laz::LaszipVlr vlr;
  std::vector<std::uint8_t> pending;  // records not yet compressed
  std::vector<std::uint64_t> chunk_bytes, chunk_points;
  std::unique_ptr<tbb::enumerable_thread_specific<std::unique_ptr<laz::ChunkEncoder>>> encoders;

  void writeAt(std::uint64_t pos, const std::uint8_t* data, std::size_t n) {
    if (std::fseek(file.f, static_cast<long>(pos), SEEK_SET) != 0 || std::fwrite(data, 1, n, file.f) != n) {
      throw IoError(path, static_cast<std::int64_t>(pos), "cannot write " + std::to_string(n) + " bytes");
    }
  }
  void append(const std::uint8_t* data, std::size_t n) {
    if (n == 0) return;
    if (std::fwrite(data, 1, n, file.f) != n) {
      throw IoError(path, static_cast<std::int64_t>(position), "cannot write " + std::to_string(n) + " bytes (disk full?)");
    }
    position += n;
  }

  std::vector<std::uint8_t> vlrBytes() const {
    std::vector<std::uint8_t> out;
    auto add = [&](const std::string& user, std::uint16_t id, const std::string& desc,
                   const std::vector<std::uint8_t>& payload) {
      std::vector<std::uint8_t> v(54, 0);
      putString(v, 2, user, 16);
      put(v, 18, id);
      put(v, 20, static_cast<std::uint16_t>(payload.size()));
      putString(v, 22, desc, 32);
      out.insert(out.end(), v.begin(), v.end());
      out.insert(out.end(), payload.begin(), payload.end());
    };
    for (const auto& r : layout.vlrs) add(r.user_id, r.record_id, r.description, r.payload);
    if (layout.compress) add(laz::kVlrUserId, laz::kVlrRecordId, "by sylva (LASzip compatible)", laz::serializeLaszipVlr(vlr));
    return out;
  }

  std::vector<std::uint8_t> header(std::uint64_t evlr_start) const {
    std::vector<std::uint8_t> h = layout.header;
    const int format = layout.point_format;
    const std::uint32_t n_vlrs = static_cast<std::uint32_t>(layout.vlrs.size() + (layout.compress ? 1 : 0));
    put(h, 96, data_offset);
    put(h, 100, n_vlrs);
    h[104] = static_cast<std::uint8_t>(format | (layout.compress ? 0x80 : 0));
    put(h, 105, static_cast<std::uint16_t>(layout.record_length));
    const bool legacy_counts = format <= 5 && count <= std::numeric_limits<std::uint32_t>::max();
    put(h, 107, static_cast<std::uint32_t>(legacy_counts ? count : 0));
    for (std::size_t r = 0; r < 5; ++r) put(h, 111 + 4 * r, static_cast<std::uint32_t>(legacy_counts ? by_return[r] : 0));
    for (std::size_t a = 0; a < 3; ++a) {
      const double scale = readLe<double>(h.data() + 131 + 8 * a);
      const double offset = readLe<double>(h.data() + 155 + 8 * a);
      put(h, 179 + 16 * a, count ? static_cast<double>(hi[a]) * scale + offset : 0.0);
      put(h, 187 + 16 * a, count ? static_cast<double>(lo[a]) * scale + offset : 0.0);
    }
    if (minor >= 3) put(h, 227, std::uint64_t{0});  // no waveform data is written
    if (minor >= 4) {
      put(h, 235, layout.evlrs.empty() ? std::uint64_t{0} : evlr_start);
      put(h, 243, static_cast<std::uint32_t>(layout.evlrs.size()));
      put(h, 247, count);
      for (std::size_t r = 0; r < 15; ++r) put(h, 255 + 8 * r, by_return[r]);
    }
    return h;
  }

  void tally(const std::uint8_t* records, std::size_t n) {
    const std::size_t rl = layout.record_length;
    const std::uint8_t return_mask = layout.point_format <= 5 ? 0x07 : 0x0F;
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint8_t* p = records + i * rl;
      for (std::size_t a = 0; a < 3; ++a) {
        const std::int64_t v = readLe<std::int32_t>(p + 4 * a);
        lo[a] = std::min(lo[a], v);
        hi[a] = std::max(hi[a], v);
      }
      const int ret = p[14] & return_mask;
      if (ret >= 1) ++by_return[static_cast<std::size_t>(ret - 1)];
    }
  }

  /// Compresses whole chunks of `pending` (all of it when `final`), in parallel, in order.
  void compress(bool final) {
    const std::size_t rl = layout.record_length;
    const std::size_t chunk = layout.laz_chunk_size;
    const std::size_t points = pending.size() / rl;
    const std::size_t chunks = final ? (points + chunk - 1) / chunk : points / chunk;
    if (chunks == 0) return;
    std::vector<std::vector<std::uint8_t>> out(chunks);
    tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t c) {
      const std::size_t first = c * chunk;
      const std::size_t n = std::min(chunk, points - first);
      encoders->local()->encode(pending.data() + first * rl, n, out[c]);
    });
    for (std::size_t c = 0; c < chunks; ++c) {
      append(out[c].data(), out[c].size());
      chunk_bytes.push_back(out[c].size());
      chunk_points.push_back(std::min(chunk, points - c * chunk));
    }
    const std::size_t used = std::min(points, chunks * chunk) * rl;
    pending.erase(pending.begin(), pending.begin() + static_cast<long>(used));
  }
};

LasRecordSink::LasRecordSink() = default;
LasRecordSink::~LasRecordSink() {
  try {
    close();
  } catch (...) {  // destructors must not throw; close() reports errors to callers who call it
  }
}

bool LasRecordSink::isOpen() const { return impl_ != nullptr; }
std::uint64_t LasRecordSink::count() const { return impl_ ? impl_->count : 0; }
const std::string& LasRecordSink::path() const {
  static const std::string none;
  return impl_ ? impl_->path : none;
}

void LasRecordSink::open(const std::string& path, SinkLayout layout) {
  if (impl_) close();
  require(layout.header.size() >= 227, "LasRecordSink: header template shorter than 227 bytes");
  require(layout.point_format >= 0 && layout.point_format <= 10, "LasRecordSink: point format must be 0-10");
  require(layout.record_length >= static_cast<std::size_t>(kLasRecordSize[layout.point_format]) &&
              layout.record_length <= 65535,
          "LasRecordSink: record length does not fit the point format");
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->minor = layout.header[25];
  if (layout.compress) {
    impl->vlr = laz::laszipVlrForWriting(layout.point_format, layout.record_length, layout.laz_chunk_size);
    const laz::LaszipVlr vlr = impl->vlr;
    impl->encoders = std::make_unique<tbb::enumerable_thread_specific<std::unique_ptr<laz::ChunkEncoder>>>(
        [vlr] { return laz::makeChunkEncoder(vlr); });
  }
  if (impl->minor < 4 && !layout.evlrs.empty()) layout.evlrs.clear();  // EVLRs exist in LAS 1.4 only
  for (const auto& r : layout.vlrs) {
    require(r.payload.size() <= 65535, "LasRecordSink: VLR '" + r.user_id + "' payload exceeds 65535 bytes");
  }
  impl->layout = std::move(layout);
  impl->lo.fill(std::numeric_limits<std::int64_t>::max());
  impl->hi.fill(std::numeric_limits<std::int64_t>::min());
  const std::vector<std::uint8_t> vlrs = impl->vlrBytes();
  impl->data_offset = static_cast<std::uint32_t>(impl->layout.header.size() + vlrs.size());
  impl->file.f = std::fopen(path.c_str(), "wb");
  if (!impl->file.f) throw IoError(path, "cannot open file for writing");
  const auto h = impl->header(0);
  impl->append(h.data(), h.size());
  impl->append(vlrs.data(), vlrs.size());
  if (impl->layout.compress) {
    const std::uint8_t placeholder[8] = {};  // chunk table offset, patched at close
    impl->append(placeholder, 8);
  }
  impl_ = std::move(impl);
}

void LasRecordSink::write(const std::uint8_t* records, std::size_t n) {
  if (!impl_) throw InvalidArgument("LasRecordSink.write: the sink is not open");
  Impl& w = *impl_;
  if (n == 0) return;
  if (w.minor < 4 && w.count + n > std::numeric_limits<std::uint32_t>::max()) {
    throw InvalidArgument("writing " + w.path + ": more than 2^32-1 points need LAS 1.4 (point formats 6-10)");
  }
  const std::size_t rl = w.layout.record_length;
  w.tally(records, n);
  if (w.layout.compress) {
    w.pending.insert(w.pending.end(), records, records + n * rl);
    // Compress once enough whole chunks are waiting to keep every worker busy.
    const std::size_t batch = std::max<std::size_t>(1, static_cast<std::size_t>(tbb::this_task_arena::max_concurrency())) *
                              2 * w.layout.laz_chunk_size;
    if (w.pending.size() / rl >= batch) w.compress(false);
  } else {
    w.append(records, n * rl);
  }
  w.count += n;
}

void LasRecordSink::close() {
  if (!impl_) return;
  std::unique_ptr<Impl> impl = std::move(impl_);
  Impl& w = *impl;
  if (w.layout.compress) {
    w.compress(true);
    const std::uint64_t table_at = w.position;
    const auto table = laz::encodeChunkTable(w.chunk_bytes, w.chunk_points, false);
    w.append(table.data(), table.size());
    const auto at = static_cast<std::int64_t>(table_at);
    std::uint8_t b[8];
    std::memcpy(b, &at, 8);
    w.writeAt(w.data_offset, b, 8);
    if (std::fseek(w.file.f, static_cast<long>(w.position), SEEK_SET) != 0) throw IoError(w.path, "cannot seek");
  }
  const std::uint64_t evlr_start = w.position;
  for (const auto& r : w.layout.evlrs) {
    std::vector<std::uint8_t> v(60, 0);
    putString(v, 2, r.user_id, 16);
    put(v, 18, r.record_id);
    const std::uint64_t length = r.source_path.empty() ? r.payload.size() : r.source_length;
    put(v, 20, length);
    putString(v, 28, r.description, 32);
    w.append(v.data(), v.size());
    if (r.source_path.empty()) {
      w.append(r.payload.data(), r.payload.size());
      continue;
    }
    File src;
    src.f = std::fopen(r.source_path.c_str(), "rb");
    if (!src.f || std::fseek(src.f, static_cast<long>(r.source_offset), SEEK_SET) != 0) {
      throw IoError(r.source_path, static_cast<std::int64_t>(r.source_offset), "cannot read the EVLR to copy");
    }
    std::vector<std::uint8_t> buf(std::size_t{1} << 20);
    for (std::uint64_t left = r.source_length; left > 0;) {
      const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(left, buf.size()));
      if (std::fread(buf.data(), 1, n, src.f) != n) {
        throw IoError(r.source_path, static_cast<std::int64_t>(r.source_offset + r.source_length - left),
                      "the EVLR to copy ends early");
      }
      w.append(buf.data(), n);
      left -= n;
    }
  }
  const auto h = w.header(evlr_start);
  w.writeAt(0, h.data(), h.size());
  std::FILE* f = w.file.f;
  w.file.f = nullptr;
  if (std::fclose(f) != 0) throw IoError(w.path, "cannot finish writing (disk full?)");
}

}  // namespace sylva::io::detail
