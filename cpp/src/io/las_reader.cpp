// Uncompressed LAS reader: the records are read with one fread per block (the shared header
// parsing, origin and decoding live in las_point_reader.cpp). The header's count was checked
// against the file size at open, so a short file is an IoError before any point is decoded.
#include "las_point_reader.hpp"

namespace sylva::io::detail {
namespace {

class LasReader final : public LasPointReader {
 public:
  LasReader(const std::string& path, const ReadOptions& options) : LasPointReader(path, CloudFormat::Las, options) {
    finishOpen();
    if (std::fseek(file_.f, 0, SEEK_SET) != 0) throw IoError(path, "cannot seek");
    position_ = 0;
  }

 protected:
  void fetch(std::size_t n, std::uint8_t* dst) override {
    const std::uint64_t pos = header_.data_offset + (header_.count - remaining()) * header_.record_length;
    const std::size_t bytes = n * header_.record_length;
    if (position_ != pos && std::fseek(file_.f, static_cast<long>(pos), SEEK_SET) != 0) {
      throw IoError(report_.path, static_cast<std::int64_t>(pos), "cannot seek to the point data");
    }
    const std::size_t got = std::fread(dst, 1, bytes, file_.f);
    position_ = pos + got;
    if (got != bytes) {
      throw IoError(report_.path, static_cast<std::int64_t>(pos + got),
                    "unexpected end of the point data (the file changed while being read?)");
    }
  }

 private:
  std::uint64_t position_ = 0;
};

}  // namespace

std::unique_ptr<LasPointReader> openLasRecords(const std::string& path, const ReadOptions& options) {
  return std::make_unique<LasReader>(path, options);
}

}  // namespace sylva::io::detail
