#pragma once
// Writes raw LAS point records to a LAS or LAZ file: the header (from a template, so a copy of
// another file keeps its version, identifiers, dates, scale and offset), the VLRs, the records
// (plain, or LASzip-compressed in chunks encoded in parallel), the chunk table and the EVLRs.
// The point count, points by return and bounds are computed from the records themselves and
// patched into the header at close. Used by LasWriter (clouds) and by LAS/LAZ conversion
// (record for record, every field kept).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "io_detail.hpp"

namespace sylva::io::detail {

struct SinkRecord {
  std::string user_id;
  std::uint16_t record_id = 0;
  std::string description;
  std::vector<std::uint8_t> payload;
  /// EVLRs too large to hold: copied from this file range at close instead of `payload`.
  std::string source_path;
  std::uint64_t source_offset = 0;
  std::uint64_t source_length = 0;
};

struct SinkLayout {
  /// Header template (227, 235 or 375+ bytes for LAS 1.0-1.2, 1.3, 1.4). Counts, bounds, data
  /// offset, VLR count, format byte, record length and EVLR fields are overwritten.
  std::vector<std::uint8_t> header;
  std::vector<SinkRecord> vlrs;   ///< without a laszip VLR (added when compressing)
  std::vector<SinkRecord> evlrs;  ///< LAS 1.4 only
  int point_format = 1;
  std::size_t record_length = 28;
  bool compress = false;
  std::uint32_t laz_chunk_size = 50000;
};

class LasRecordSink {
 public:
  LasRecordSink();
  ~LasRecordSink();
  LasRecordSink(const LasRecordSink&) = delete;
  LasRecordSink& operator=(const LasRecordSink&) = delete;

  /// IoError if the file cannot be created; InvalidArgument for a layout LAZ cannot hold.
  void open(const std::string& path, SinkLayout layout);
  void write(const std::uint8_t* records, std::size_t n);
  /// Flushes, writes the chunk table and EVLRs, patches the header. IoError on failure.
  void close();
  bool isOpen() const;
  std::uint64_t count() const;
  const std::string& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A LAS header template with the given version, identifiers, scale and offset (the fields a
/// sink does not compute itself). Today's date as creation date.
std::vector<std::uint8_t> makeLasHeaderTemplate(int version_minor, const std::string& system_identifier,
                                                const std::string& generating_software, const double scale[3],
                                                const double offset[3], bool wkt_crs);

}  // namespace sylva::io::detail
