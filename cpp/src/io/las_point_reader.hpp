#pragma once
// What the LAS and LAZ readers share: the header, VLR and EVLR parsing (LAS 1.4 R15), the
// choice of origin, and the conversion of raw point records into a PointCloud (with the xy box
// filter). A LAZ file is a LAS file whose point records are compressed, so both readers differ
// only in how they fetch the next records; everything a caller sees (attributes, re-centring,
// bounds warnings, filtering) is the same code.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "io_detail.hpp"

namespace sylva::io::detail {

/// A VLR or EVLR as stored; payloads of EVLRs larger than kMaxKeptPayload are not kept (their
/// offset and length are, so a copy can stream them).
struct LasRecordEntry {
  std::string user_id;
  std::uint16_t record_id = 0;
  std::uint16_t reserved = 0;
  std::string description;
  std::uint64_t payload_offset = 0;
  std::uint64_t payload_length = 0;
  std::vector<std::uint8_t> payload;  ///< empty when not kept
};

struct LasHeader {
  std::vector<std::uint8_t> raw;  ///< the header_size bytes as read
  std::uint64_t file_size = 0;
  int version_minor = 2;
  std::uint16_t header_size = 0;
  std::uint32_t data_offset = 0;
  int point_format = 0;     ///< without the compression bits
  bool compressed = false;  ///< format byte has LASzip's bit 7 or 6 set
  std::size_t record_length = 0;
  std::uint64_t count = 0;
  double scale[3] = {1, 1, 1};
  double offset[3] = {0, 0, 0};
  std::uint64_t evlr_start = 0;
  std::uint32_t evlr_count = 0;
  std::vector<LasRecordEntry> vlrs;
  std::vector<LasRecordEntry> evlrs;
};

class LasPointReader : public ReaderBase {
 public:
  std::size_t readChunk(PointCloud& out, std::size_t max_points) override;
  void readAll(PointCloud& out) override;

  const LasHeader& header() const { return header_; }
  /// Points not yet fetched.
  std::uint64_t remaining() const { return header_.count - fetched_; }
  /// The next n (<= remaining()) raw records, in the file's point format and record length.
  void readRecords(std::size_t n, std::uint8_t* dst);
  /// readRecords, then only those inside ReadOptions::xy_box are kept (moved to the front);
  /// returns how many.
  std::size_t readRecordsInBox(std::size_t n, std::uint8_t* dst);
  /// Whether the header bounds show that no point can lie in ReadOptions::xy_box.
  bool boxExcludesFile() const;

 protected:
  LasPointReader(const std::string& path, CloudFormat format, const ReadOptions& options);
  /// Fetches the next n records (n <= remaining()).
  virtual void fetch(std::size_t n, std::uint8_t* dst) = 0;
  /// How many records (up to max) readChunk should take at once: LAZ delivers what its last
  /// decoded batch holds while the next one decodes in the background.
  virtual std::size_t blockHint(std::size_t max) { return max; }
  /// Reads `n` bytes at `pos`; IoError naming the offset if the file ends first.
  void seekRead(std::uint64_t pos, std::uint8_t* dst, std::size_t n);
  /// After the subclass has checked the point data: bounds, origin, decodability.
  void finishOpen();

  LasHeader header_;
  File file_;

 private:
  void readHeader();
  void readVlrs();
  void readEvlrs(std::uint64_t data_end);
  /// Loads the payload if small enough and notes CRS records.
  LasRecordEntry keepRecord(LasRecordEntry entry, std::uint64_t max_payload);
  /// Decodes n records into out rows [row0, row0 + n) (caller allocated).
  void decode(const std::uint8_t* records, std::size_t n, PointCloud& out, std::size_t row0);
  /// Keeps the records inside the xy box (compacting `records`), returns how many.
  std::size_t filter(std::uint8_t* records, std::size_t n);
  void allocate(PointCloud& out, std::size_t n) const;
  void checkBounds(const PointCloud& out, std::size_t row0, std::size_t n);

  std::uint64_t fetched_ = 0;
  double shift_[3] = {0, 0, 0};
  bool bounds_valid_ = false;
  bool bounds_warned_ = false;
  bool filtering_ = false;
  ByteBuffer buffer_;
};

/// Uncompressed LAS (las_reader.cpp) and LAZ (laz_reader.cpp).
std::unique_ptr<LasPointReader> openLasRecords(const std::string& path, const ReadOptions& options);
std::unique_ptr<LasPointReader> openLazRecords(const std::string& path, const ReadOptions& options);

}  // namespace sylva::io::detail
