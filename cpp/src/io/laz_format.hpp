#pragma once
// The container parts of LAZ (own implementation; Debian 12 has no LASzip library): the
// laszip VLR (user id "laszip encoded", record 22204) that says how the points are compressed,
// and the chunk table after the point data that gives every chunk's byte size (and point
// count when chunks vary in size). Everything read here is checked against the LAS header and
// the file size before a chunk is decoded; a violation is an IoError naming the byte offset.
#include <cstdint>
#include <string>
#include <vector>

#include "laz_chunk.hpp"

namespace sylva::io::laz {

constexpr const char* kVlrUserId = "laszip encoded";
constexpr std::uint16_t kVlrRecordId = 22204;
/// LASzip's default: 50,000 points per chunk.
constexpr std::uint32_t kDefaultChunkSize = 50000;
/// chunk_size value meaning "chunks of varying size, counts in the chunk table".
constexpr std::uint32_t kVariableChunkSize = 0xFFFFFFFFu;
/// More points per compressed byte than valid data reaches by a factor of ten (see
/// decodeChunkTable).
constexpr std::uint64_t kMaxPointsPerByte = 8192;

struct LaszipVlr {
  std::uint16_t compressor = kPointwiseChunked;
  std::uint16_t coder = 0;  // 0 = arithmetic, the only coder defined
  std::uint8_t version_major = 3;
  std::uint8_t version_minor = 4;
  std::uint16_t version_revision = 3;
  std::uint32_t options = 0;
  std::uint32_t chunk_size = kDefaultChunkSize;
  std::int64_t special_evlrs_count = -1;
  std::int64_t special_evlrs_offset = -1;
  std::vector<Item> items;

  /// "POINT10 v2, GPSTIME11 v2, BYTE(28) v2".
  std::string describeItems() const;
};

/// Parses the VLR payload found at byte `at`; IoError(path, at + field) when malformed.
LaszipVlr parseLaszipVlr(const std::string& path, const std::uint8_t* data, std::size_t size, std::uint64_t at);

/// Checks that the VLR describes records of this point format and length and that every item
/// and version is implemented here; IoError(path, at, ...) naming the item and version if not.
void validateLaszipVlr(const std::string& path, const LaszipVlr& vlr, int point_format, std::size_t record_length,
                       std::uint64_t at);

/// The VLR sylva writes for a point format (0-3: POINT10/GPSTIME11/RGB12 v2, 6-8: POINT14/
/// RGB14/RGBNIR14 v3; extra bytes as BYTE/BYTE14). InvalidArgument for formats it cannot write.
LaszipVlr laszipVlrForWriting(int point_format, std::size_t record_length, std::uint32_t chunk_size);

std::vector<std::uint8_t> serializeLaszipVlr(const LaszipVlr& vlr);

/// Where each chunk is and how many points it holds.
struct ChunkTable {
  std::vector<std::uint64_t> offset;  ///< file offset of each chunk
  std::vector<std::uint64_t> bytes;   ///< compressed size of each chunk
  std::vector<std::uint64_t> points;  ///< points in each chunk
  std::vector<std::uint64_t> first;   ///< index of each chunk's first point
};

/// Decodes the chunk table stored at `table_at` (its payload runs to `table_end`) for chunks
/// starting at `chunks_at`, and checks it against the point count and chunk size: every chunk
/// inside the data, sizes adding up to the data, counts adding up to the header's.
/// `table_bytes` are the file bytes [table_at, table_end).
ChunkTable decodeChunkTable(const std::string& path, const std::vector<std::uint8_t>& table_bytes,
                            std::uint64_t table_at, std::uint64_t chunks_at, std::uint64_t point_count,
                            std::uint32_t chunk_size, std::size_t record_length);

/// The chunk table as written after the chunks (version 0, arithmetic-coded sizes).
std::vector<std::uint8_t> encodeChunkTable(const std::vector<std::uint64_t>& bytes,
                                           const std::vector<std::uint64_t>& points, bool variable);

/// Decoder/encoder for a validated VLR.
std::unique_ptr<ChunkDecoder> makeChunkDecoder(const LaszipVlr& vlr);
std::unique_ptr<ChunkEncoder> makeChunkEncoder(const LaszipVlr& vlr);

}  // namespace sylva::io::laz
