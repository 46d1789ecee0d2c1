// laszip VLR and chunk table (see laz_format.hpp).
#include "laz_format.hpp"

#include <algorithm>
#include <cstring>

#include "io_detail.hpp"
#include "laz_coder.hpp"

namespace sylva::io::laz {

std::string itemName(std::uint16_t type) {
  switch (type) {
    case kByte: return "BYTE";
    case kShort: return "SHORT";
    case kInt: return "INT";
    case kLong: return "LONG";
    case kFloat: return "FLOAT";
    case kDouble: return "DOUBLE";
    case kPoint10: return "POINT10";
    case kGpsTime11: return "GPSTIME11";
    case kRgb12: return "RGB12";
    case kWavepacket13: return "WAVEPACKET13";
    case kPoint14: return "POINT14";
    case kRgb14: return "RGB14";
    case kRgbNir14: return "RGBNIR14";
    case kWavepacket14: return "WAVEPACKET14";
    case kByte14: return "BYTE14";
    default: break;
  }
  return "item type " + std::to_string(type);
}

namespace {

std::string itemText(const Item& it) {
  std::string s = itemName(it.type);
  if (it.type == kByte || it.type == kByte14) s += "(" + std::to_string(it.size) + ")";
  return s + " v" + std::to_string(it.version);
}

/// Item types (without versions) a point format is made of, in record order.
std::vector<std::uint16_t> itemTypesOf(int point_format) {
  switch (point_format) {
    case 0: return {kPoint10};
    case 1: return {kPoint10, kGpsTime11};
    case 2: return {kPoint10, kRgb12};
    case 3: return {kPoint10, kGpsTime11, kRgb12};
    case 4: return {kPoint10, kGpsTime11, kWavepacket13};
    case 5: return {kPoint10, kGpsTime11, kRgb12, kWavepacket13};
    case 6: return {kPoint14};
    case 7: return {kPoint14, kRgb14};
    case 8: return {kPoint14, kRgbNir14};
    case 9: return {kPoint14, kWavepacket14};
    case 10: return {kPoint14, kRgbNir14, kWavepacket14};
    default: break;
  }
  return {};
}

std::uint16_t itemSize(std::uint16_t type) {
  switch (type) {
    case kPoint10: return 20;
    case kGpsTime11: return 8;
    case kRgb12: return 6;
    case kWavepacket13: return 29;
    case kPoint14: return 30;
    case kRgb14: return 6;
    case kRgbNir14: return 8;
    case kWavepacket14: return 29;
    default: break;
  }
  return 0;
}

std::string namesOf(const std::vector<std::uint16_t>& types, std::size_t extra, bool layered) {
  std::string s;
  for (auto t : types) s += (s.empty() ? "" : ", ") + itemName(t);
  if (extra > 0) s += std::string(s.empty() ? "" : ", ") + (layered ? "BYTE14(" : "BYTE(") + std::to_string(extra) + ")";
  return s;
}

template <class T>
T rd(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}
template <class T>
void wr(std::vector<std::uint8_t>& b, T v) {
  const auto at = b.size();
  b.resize(at + sizeof(T));
  std::memcpy(b.data() + at, &v, sizeof(T));
}

}  // namespace

std::string LaszipVlr::describeItems() const {
  std::string s;
  for (const auto& it : items) s += (s.empty() ? "" : ", ") + itemText(it);
  return s;
}

LaszipVlr parseLaszipVlr(const std::string& path, const std::uint8_t* data, std::size_t size, std::uint64_t at) {
  const auto off = [&](std::size_t field) { return static_cast<std::int64_t>(at + field); };
  if (size < 34) {
    throw IoError(path, off(0), "laszip VLR of " + std::to_string(size) + " bytes is too short (at least 34)");
  }
  LaszipVlr v;
  v.compressor = detail::readLe<std::uint16_t>(data);
  v.coder = detail::readLe<std::uint16_t>(data + 2);
  v.version_major = data[4];
  v.version_minor = data[5];
  v.version_revision = detail::readLe<std::uint16_t>(data + 6);
  v.options = detail::readLe<std::uint32_t>(data + 8);
  v.chunk_size = detail::readLe<std::uint32_t>(data + 12);
  v.special_evlrs_count = detail::readLe<std::int64_t>(data + 16);
  v.special_evlrs_offset = detail::readLe<std::int64_t>(data + 24);
  const std::uint16_t n = detail::readLe<std::uint16_t>(data + 32);
  if (34 + 6 * std::size_t{n} > size) {
    throw IoError(path, off(32), "laszip VLR lists " + std::to_string(n) + " items but its " + std::to_string(size) +
                                     " bytes hold at most " + std::to_string((size - 34) / 6));
  }
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* p = data + 34 + 6 * i;
    v.items.push_back({detail::readLe<std::uint16_t>(p), detail::readLe<std::uint16_t>(p + 2), detail::readLe<std::uint16_t>(p + 4)});
  }
  return v;
}

void validateLaszipVlr(const std::string& path, const LaszipVlr& vlr, int point_format, std::size_t record_length,
                       std::uint64_t at) {
  const auto where = static_cast<std::int64_t>(at);
  if (vlr.coder != 0) {
    throw IoError(path, where + 2, "laszip VLR names entropy coder " + std::to_string(vlr.coder) +
                                       " (only 0, the arithmetic coder, is defined)");
  }
  const bool layered = vlr.compressor == kLayeredChunked;
  if (vlr.compressor == kNone || vlr.compressor == kPointwise) {
    throw IoError(path, where, std::string("laszip compressor ") + std::to_string(vlr.compressor) +
                                   (vlr.compressor == kNone ? " (none)" : " (point-wise without chunks, LASzip 1.x)") +
                                   " is not implemented (chunked compressors 2 and 3 are)");
  }
  if (vlr.compressor != kPointwiseChunked && !layered) {
    throw IoError(path, where, "unknown laszip compressor " + std::to_string(vlr.compressor) +
                                   " (2 = point-wise chunked, 3 = layered chunked)");
  }
  if (point_format < 0 || point_format > 10) {
    throw IoError(path, 104, "point format " + std::to_string(point_format) + " cannot be LAZ-compressed");
  }
  if (layered != (point_format >= 6)) {
    throw IoError(path, where, std::string("laszip VLR says ") + (layered ? "layered" : "point-wise") +
                                   " compression, which LASzip uses for point formats " +
                                   (layered ? "6-10" : "0-5") + ", but the header says point format " +
                                   std::to_string(point_format));
  }
  const auto types = itemTypesOf(point_format);
  const std::size_t standard = static_cast<std::size_t>(detail::kLasRecordSize[point_format]);
  const std::size_t extra = record_length > standard ? record_length - standard : 0;
  std::vector<Item> expected;
  for (auto t : types) expected.push_back({t, itemSize(t), 0});
  if (extra > 0) expected.push_back({layered ? std::uint16_t{kByte14} : std::uint16_t{kByte}, static_cast<std::uint16_t>(extra), 0});
  bool match = vlr.items.size() == expected.size() && record_length >= standard;
  for (std::size_t i = 0; match && i < expected.size(); ++i) {
    match = vlr.items[i].type == expected[i].type && vlr.items[i].size == expected[i].size;
  }
  if (!match) {
    std::size_t listed = 0;
    for (const auto& it : vlr.items) listed += it.size;
    throw IoError(path, where + 34,
                  "laszip VLR lists items [" + vlr.describeItems() + "] (" + std::to_string(listed) +
                      " bytes per point) but the header's point format " + std::to_string(point_format) + " with " +
                      std::to_string(record_length) + "-byte records needs [" +
                      namesOf(types, extra, layered) + "]");
  }
  for (std::size_t i = 0; i < vlr.items.size(); ++i) {
    const Item& it = vlr.items[i];
    const auto item_at = where + 34 + static_cast<std::int64_t>(6 * i);
    if (it.type == kWavepacket13 || it.type == kWavepacket14) {
      throw IoError(path, item_at, "item " + itemText(it) +
                                       " (waveform packets of point formats 4, 5, 9, 10) is not implemented");
    }
    const bool ok = layered ? it.version == 3 : (it.version == 1 || it.version == 2);
    if (!ok) {
      throw IoError(path, item_at, "item " + itemText(it) + " is not implemented (" + itemName(it.type) +
                                       (layered ? " version 3 is" : " versions 1 and 2 are") + ")");
    }
  }
  if (vlr.chunk_size == 0) throw IoError(path, where + 12, "laszip VLR says chunks of 0 points");
}

LaszipVlr laszipVlrForWriting(int point_format, std::size_t record_length, std::uint32_t chunk_size) {
  if (point_format != 0 && point_format != 1 && point_format != 2 && point_format != 3 && point_format != 6 &&
      point_format != 7 && point_format != 8) {
    throw InvalidArgument("LAZ writing supports point formats 0-3 and 6-8, not " + std::to_string(point_format) +
                          " (waveform formats 4, 5, 9, 10 need WAVEPACKET items, not implemented)");
  }
  const std::size_t standard = static_cast<std::size_t>(detail::kLasRecordSize[point_format]);
  require(record_length >= standard && record_length - standard <= 65535,
          "LAZ writing: record length " + std::to_string(record_length) + " does not fit point format " +
              std::to_string(point_format));
  require(chunk_size > 0, "LAZ writing: chunk size must be > 0");
  LaszipVlr v;
  const bool layered = point_format >= 6;
  v.compressor = layered ? kLayeredChunked : kPointwiseChunked;
  v.chunk_size = chunk_size;
  const std::uint16_t version = layered ? 3 : 2;
  for (auto t : itemTypesOf(point_format)) v.items.push_back({t, itemSize(t), version});
  if (record_length > standard) {
    v.items.push_back({layered ? std::uint16_t{kByte14} : std::uint16_t{kByte},
                       static_cast<std::uint16_t>(record_length - standard), version});
  }
  return v;
}

std::vector<std::uint8_t> serializeLaszipVlr(const LaszipVlr& v) {
  std::vector<std::uint8_t> b;
  wr(b, v.compressor);
  wr(b, v.coder);
  b.push_back(v.version_major);
  b.push_back(v.version_minor);
  wr(b, v.version_revision);
  wr(b, v.options);
  wr(b, v.chunk_size);
  wr(b, v.special_evlrs_count);
  wr(b, v.special_evlrs_offset);
  wr(b, static_cast<std::uint16_t>(v.items.size()));
  for (const auto& it : v.items) {
    wr(b, it.type);
    wr(b, it.size);
    wr(b, it.version);
  }
  return b;
}

ChunkTable decodeChunkTable(const std::string& path, const std::vector<std::uint8_t>& table_bytes,
                            std::uint64_t table_at, std::uint64_t chunks_at, std::uint64_t point_count,
                            std::uint32_t chunk_size, std::size_t record_length) {
  const auto at = static_cast<std::int64_t>(table_at);
  if (table_bytes.size() < 8) {
    throw IoError(path, at, "truncated chunk table: " + std::to_string(table_bytes.size()) +
                                " bytes where its 8-byte header should be");
  }
  const auto version = detail::readLe<std::uint32_t>(table_bytes.data());
  if (version != 0) throw IoError(path, at, "chunk table version " + std::to_string(version) + " (only 0 is defined)");
  const auto n = detail::readLe<std::uint32_t>(table_bytes.data() + 4);
  const bool variable = chunk_size == kVariableChunkSize;
  const std::uint64_t data_bytes = table_at - chunks_at;
  if (!variable) {
    const std::uint64_t expected = (point_count + chunk_size - 1) / chunk_size;
    if (n != expected) {
      throw IoError(path, at + 4, "the header claims " + std::to_string(point_count) + " points, which make " +
                                      std::to_string(expected) + " chunks of " + std::to_string(chunk_size) +
                                      " points, but the chunk table lists " + std::to_string(n) +
                                      " chunks (at most " + std::to_string(std::uint64_t{n} * chunk_size) +
                                      " points): truncated point data, a wrong point count or a wrong chunk size");
    }
  } else if (n > point_count || n > data_bytes) {
    throw IoError(path, at + 4, "chunk table lists " + std::to_string(n) + " chunks for " +
                                    std::to_string(point_count) + " points in " + std::to_string(data_bytes) +
                                    " bytes");
  }
  // Every chunk starts with one raw point record, so the data bounds the number of chunks
  // (and what is allocated for the table below).
  if (std::uint64_t{n} * record_length > data_bytes) {
    throw IoError(path, at + 4, "chunk table lists " + std::to_string(n) + " chunks, but the " +
                                    std::to_string(data_bytes) + " bytes of point data hold at most " +
                                    std::to_string(data_bytes / record_length) + " (one raw " +
                                    std::to_string(record_length) + "-byte record each)");
  }
  ChunkTable t;
  t.offset.resize(n);
  t.bytes.resize(n);
  t.points.resize(n);
  t.first.resize(n);
  if (n > 0) {
    Decoder dec;
    const std::uint8_t* stream = table_bytes.data() + 8;
    const std::size_t stream_size = table_bytes.size() - 8;
    dec.init(stream, stream_size);
    IntegerDecoder ic(32, 2);
    std::uint32_t prev_count = 0, prev_bytes = 0;
    for (std::uint32_t i = 0; i < n; ++i) {
      if (variable) {
        prev_count = static_cast<std::uint32_t>(ic.decode(dec, static_cast<std::int32_t>(prev_count), 0));
        t.points[i] = prev_count;
      }
      prev_bytes = static_cast<std::uint32_t>(ic.decode(dec, static_cast<std::int32_t>(prev_bytes), 1));
      t.bytes[i] = prev_bytes;
    }
    if (dec.overrun() > 0) {
      throw IoError(path, at + 8, "corrupt chunk table: decoding its " + std::to_string(n) + " entries runs " +
                                      std::to_string(dec.overrun()) + " bytes past the end of the file");
    }
  }
  std::uint64_t pos = chunks_at, first = 0;
  for (std::uint32_t i = 0; i < n; ++i) {
    if (!variable) t.points[i] = std::min<std::uint64_t>(chunk_size, point_count - first);
    t.offset[i] = pos;
    t.first[i] = first;
    if (t.points[i] == 0) throw IoError(path, at + 8, "corrupt chunk table: chunk " + std::to_string(i) + " holds 0 points");
    // The adaptive models cannot code a point in much less than 1/800 of a byte (a symbol's
    // probability stays below 1 - 63/2^15, and each point codes several), so a count far above
    // the chunk's bytes is corrupt, and its records must not be allocated.
    if (t.points[i] > kMaxPointsPerByte * t.bytes[i]) {
      throw IoError(path, at + 8, "corrupt chunk table: chunk " + std::to_string(i) + " claims " +
                                      std::to_string(t.points[i]) + " points in " + std::to_string(t.bytes[i]) +
                                      " bytes");
    }
    if (t.bytes[i] == 0 || t.bytes[i] > table_at - pos) {
      throw IoError(path, at + 8, "corrupt chunk table: chunk " + std::to_string(i) + " at byte " +
                                      std::to_string(pos) + " claims " + std::to_string(t.bytes[i]) +
                                      " bytes, but the point data ends at byte " + std::to_string(table_at));
    }
    pos += t.bytes[i];
    first += t.points[i];
  }
  if (pos != table_at) {
    throw IoError(path, at + 8, "corrupt chunk table: its " + std::to_string(n) + " chunks cover bytes " +
                                    std::to_string(chunks_at) + "-" + std::to_string(pos) +
                                    ", but the point data runs to byte " + std::to_string(table_at));
  }
  if (first != point_count) {
    throw IoError(path, at + 8, "corrupt chunk table: its chunks hold " + std::to_string(first) +
                                    " points, the header says " + std::to_string(point_count));
  }
  return t;
}

std::vector<std::uint8_t> encodeChunkTable(const std::vector<std::uint64_t>& bytes,
                                           const std::vector<std::uint64_t>& points, bool variable) {
  std::vector<std::uint8_t> out;
  wr(out, std::uint32_t{0});
  wr(out, static_cast<std::uint32_t>(bytes.size()));
  if (bytes.empty()) return out;
  std::vector<std::uint8_t> stream;
  Encoder enc;
  enc.init(&stream);
  IntegerEncoder ic(32, 2);
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    if (variable) {
      ic.encode(enc, i ? static_cast<std::int32_t>(points[i - 1]) : 0, static_cast<std::int32_t>(points[i]), 0);
    }
    ic.encode(enc, i ? static_cast<std::int32_t>(bytes[i - 1]) : 0, static_cast<std::int32_t>(bytes[i]), 1);
  }
  enc.done();
  out.insert(out.end(), stream.begin(), stream.end());
  return out;
}

std::unique_ptr<ChunkDecoder> makeChunkDecoder(const LaszipVlr& vlr) {
  return vlr.compressor == kLayeredChunked ? makeLayeredDecoder(vlr.items) : makePointwiseDecoder(vlr.items);
}

std::unique_ptr<ChunkEncoder> makeChunkEncoder(const LaszipVlr& vlr) {
  return vlr.compressor == kLayeredChunked ? makeLayeredEncoder(vlr.items) : makePointwiseEncoder(vlr.items);
}

}  // namespace sylva::io::laz
