#pragma once
// Chunk codecs of LASzip (own implementation, see laz_coder.hpp for why). A LAZ file stores
// its points in chunks that decode independently; inside a chunk the first point is stored
// raw and every later point is predicted from the previous one, field by field ("items").
//
// * Point-wise layout (LASzip compressor 2, point formats 0-5): one arithmetic-coded stream;
//   per point, the items in record order: POINT10 (the 20 core bytes), GPSTIME11, RGB12,
//   BYTE (extra bytes), each in version 1 or 2.
// * Layered layout (compressor 3, LAS 1.4 point formats 6-10): after the raw first point, the
//   chunk's point count and the byte size of every layer, then the layers, each its own
//   arithmetic-coded stream (x/y and returns; z; classification; flags; intensity; scan angle;
//   user data; point source; GPS time; RGB; NIR; one per extra byte). A layer whose field never
//   changes in the chunk is empty. Items POINT14, RGB14, RGBNIR14, BYTE14, version 3; the
//   codecs keep separate statistics per scanner channel (4 contexts).
//
// The records handed in and out are LAS point records exactly as stored in an uncompressed
// file (little-endian, the item layout is the record layout).
#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace sylva::io::laz {

/// Item types of the laszip VLR.
enum ItemType : std::uint16_t {
  kByte = 0,
  kShort = 1,
  kInt = 2,
  kLong = 3,
  kFloat = 4,
  kDouble = 5,
  kPoint10 = 6,
  kGpsTime11 = 7,
  kRgb12 = 8,
  kWavepacket13 = 9,
  kPoint14 = 10,
  kRgb14 = 11,
  kRgbNir14 = 12,
  kWavepacket14 = 13,
  kByte14 = 14,
};

struct Item {
  std::uint16_t type = 0;
  std::uint16_t size = 0;
  std::uint16_t version = 0;
};

/// "POINT10", "GPSTIME11", ... ("item type N" for unknown ones).
std::string itemName(std::uint16_t type);

/// Compressor field of the laszip VLR.
enum Compressor : std::uint16_t { kNone = 0, kPointwise = 1, kPointwiseChunked = 2, kLayeredChunked = 3 };

/// A chunk whose bytes do not decode consistently; the reader adds the file and offset.
class CorruptChunk : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Decodes whole chunks. One instance per thread; decode() resets all state, so the result
/// depends only on the chunk's bytes.
class ChunkDecoder {
 public:
  virtual ~ChunkDecoder() = default;
  /// Decodes `points` records (record_length() bytes each) from `size` bytes into `out`.
  /// Throws CorruptChunk when the bytes are inconsistent: too short for the raw first point or
  /// the layer table, an arithmetic decoder reading past its bytes or stopping short of them,
  /// a layered chunk whose point count differs from `points`.
  virtual void decode(const std::uint8_t* data, std::size_t size, std::size_t points, std::uint8_t* out) = 0;
  virtual std::size_t recordLength() const = 0;
};

/// Encodes whole chunks (same layouts).
class ChunkEncoder {
 public:
  virtual ~ChunkEncoder() = default;
  /// Appends the compressed chunk of `points` records to `out`.
  virtual void encode(const std::uint8_t* records, std::size_t points, std::vector<std::uint8_t>& out) = 0;
  virtual std::size_t recordLength() const = 0;
};

/// One codec per item in record order, with each item's byte offset in the record; returns the
/// record length. `make(item)` returns the codec (a unique_ptr<Codec>).
template <class Codec, class Make>
std::size_t makeItemCodecs(const std::vector<Item>& items, std::vector<std::unique_ptr<Codec>>& codecs,
                           std::vector<std::size_t>& offsets, Make make) {
  std::size_t record_length = 0;
  for (const Item& it : items) {
    offsets.push_back(record_length);
    record_length += it.size;
    codecs.push_back(make(it));
  }
  return record_length;
}

// The two layouts (laz_pointwise.cpp, laz_layered.cpp).
std::unique_ptr<ChunkDecoder> makePointwiseDecoder(const std::vector<Item>& items);
std::unique_ptr<ChunkEncoder> makePointwiseEncoder(const std::vector<Item>& items);
std::unique_ptr<ChunkDecoder> makeLayeredDecoder(const std::vector<Item>& items);
std::unique_ptr<ChunkEncoder> makeLayeredEncoder(const std::vector<Item>& items);

}  // namespace sylva::io::laz
