// LAZ reader: the LAS header and VLRs as for LAS (las_point_reader.cpp), then the laszip VLR
// and the chunk table, both checked before any chunk is decoded. Chunks are read in batches
// and decoded in parallel (TBB, one decoder per worker); each chunk depends only on its own
// bytes, so the records, and the cloud built from them, do not depend on the thread count.
// Memory stays bounded by one batch: a billion-point file streams through readChunk.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cstring>
#include <limits>

#include "las_point_reader.hpp"
#include "laz_format.hpp"

namespace sylva::io::detail {
namespace {

class LazReader final : public LasPointReader {
 public:
  LazReader(const std::string& path, const ReadOptions& options)
      : LasPointReader(path, CloudFormat::Laz, options),
        decoders_([this] { return laz::makeChunkDecoder(vlr_); }) {
    readLaszipVlr();
    readChunkTable();
    finishOpen();
    threads_ = options_.threads > 0 ? options_.threads
                                    : static_cast<std::size_t>(tbb::this_task_arena::max_concurrency());
    if (options_.threads > 0) arena_ = std::make_unique<tbb::task_arena>(static_cast<int>(options_.threads));
  }

  std::size_t readChunk(PointCloud& out, std::size_t max_points) override {
    std::size_t n = 0;
    inArena([&] { n = LasPointReader::readChunk(out, max_points); });
    return n;
  }
  void readAll(PointCloud& out) override {
    inArena([&] { LasPointReader::readAll(out); });
  }

 protected:
  void fetch(std::size_t n, std::uint8_t* dst) override {
    const std::size_t rl = header_.record_length;
    while (n > 0) {
      if (batch_pos_ == batch_points_) decodeBatch(n);
      const std::size_t m = std::min(n, batch_points_ - batch_pos_);
      std::memcpy(dst, batch_.data() + batch_pos_ * rl, m * rl);
      dst += m * rl;
      batch_pos_ += m;
      n -= m;
    }
  }

 private:
  template <class F>
  void inArena(F&& f) {
    if (arena_) {
      arena_->execute(f);
    } else {
      f();
    }
  }

  void readLaszipVlr() {
    const std::string& path = report_.path;
    const laz::LaszipVlr* found = nullptr;
    for (const auto& e : header_.vlrs) {
      if (e.user_id == laz::kVlrUserId && e.record_id == laz::kVlrRecordId) {
        vlr_at_ = e.payload_offset;
        vlr_ = laz::parseLaszipVlr(path, e.payload.data(), e.payload.size(), e.payload_offset);
        found = &vlr_;
        break;
      }
    }
    if (!found) {
      throw IoError(path, 104, "the point format byte " + std::to_string(header_.raw[104]) +
                                   " has LASzip's compression bit set (LAZ), but there is no laszip VLR (user id '" +
                                   laz::kVlrUserId + "', record " + std::to_string(laz::kVlrRecordId) + ")");
    }
    laz::validateLaszipVlr(path, vlr_, header_.point_format, header_.record_length, vlr_at_);
    info_.laz_compressor = vlr_.compressor == laz::kLayeredChunked ? "layered chunked" : "point-wise chunked";
    info_.laz_items = vlr_.describeItems();
  }

  void readChunkTable() {
    const std::string& path = report_.path;
    const std::uint64_t file_size = header_.file_size;
    const std::uint64_t data_at = header_.data_offset;
    const std::uint64_t chunks_at = data_at + 8;
    if (header_.count == 0 && file_size <= data_at) return;  // no points, nothing stored
    if (chunks_at > file_size) {
      throw IoError(path, static_cast<std::int64_t>(file_size),
                    "truncated LAZ: the 8-byte chunk table offset should be at byte " + std::to_string(data_at) +
                        " but the file ends at byte " + std::to_string(file_size));
    }
    std::uint8_t b[8];
    seekRead(data_at, b, 8);
    std::int64_t table_at = 0;
    std::memcpy(&table_at, b, 8);
    if (table_at == -1) {
      // A writer to a non-seekable stream puts the offset into the file's last 8 bytes.
      seekRead(file_size - 8, b, 8);
      std::memcpy(&table_at, b, 8);
    }
    if (static_cast<std::uint64_t>(table_at) == data_at) {
      throw IoError(path, static_cast<std::int64_t>(data_at),
                    "the chunk table was never written (the compressor was interrupted before finishing the file)");
    }
    if (table_at < static_cast<std::int64_t>(chunks_at) || static_cast<std::uint64_t>(table_at) > file_size) {
      throw IoError(path, static_cast<std::int64_t>(data_at),
                    "the chunk table offset " + std::to_string(table_at) + " lies outside the point data (bytes " +
                        std::to_string(chunks_at) + "-" + std::to_string(file_size) + " of a " +
                        std::to_string(file_size) + "-byte file): truncated or corrupt LAZ");
    }
    const auto t_at = static_cast<std::uint64_t>(table_at);
    std::uint64_t t_end = file_size;
    if (header_.evlr_count > 0 && header_.evlr_start > t_at) t_end = std::min(t_end, header_.evlr_start);
    // A table entry takes at most ~10 bytes; read no more than the largest valid table.
    const std::uint64_t max_chunks = vlr_.chunk_size == laz::kVariableChunkSize
                                         ? header_.count
                                         : (header_.count + vlr_.chunk_size - 1) / vlr_.chunk_size;
    const std::uint64_t cap = 8 + 16 * max_chunks + 64;
    std::vector<std::uint8_t> table(static_cast<std::size_t>(std::min(t_end - t_at, cap)));
    if (!table.empty()) seekRead(t_at, table.data(), table.size());
    table_ = laz::decodeChunkTable(path, table, t_at, chunks_at, header_.count, vlr_.chunk_size);
    info_.laz_chunks = table_.offset.size();
  }

  /// Decodes the next chunks: enough to cover `wanted` points and to give every thread work.
  void decodeBatch(std::size_t wanted) {
    const std::size_t rl = header_.record_length;
    const std::size_t n_chunks = table_.offset.size();
    std::size_t end = next_chunk_;
    std::uint64_t points = 0;
    while (end < n_chunks && (points < wanted || end - next_chunk_ < threads_)) points += table_.points[end++];
    if (end == next_chunk_) throw std::logic_error("LazReader: no chunk left to decode");
    const std::uint64_t first_byte = table_.offset[next_chunk_];
    const std::uint64_t last_byte = table_.offset[end - 1] + table_.bytes[end - 1];
    compressed_.resize(static_cast<std::size_t>(last_byte - first_byte));
    seekRead(first_byte, compressed_.data(), compressed_.size());
    batch_.resize(static_cast<std::size_t>(points) * rl);
    const std::size_t begin = next_chunk_;
    std::vector<std::string> errors(end - begin);
    inArena([&] {
    tbb::parallel_for(begin, end, [&](std::size_t c) {
      try {
        const std::size_t at = static_cast<std::size_t>(table_.offset[c] - first_byte);
        const std::size_t row = static_cast<std::size_t>(table_.first[c] - table_.first[begin]);
        decoders_.local()->decode(compressed_.data() + at, static_cast<std::size_t>(table_.bytes[c]),
                                  static_cast<std::size_t>(table_.points[c]), batch_.data() + row * rl);
      } catch (const laz::CorruptChunk& e) {
        errors[c - begin] = e.what();
      }
    });
    });
    // The first corrupt chunk in file order, whatever the thread that met it.
    for (std::size_t c = begin; c < end; ++c) {
      if (!errors[c - begin].empty()) {
        // The last chunk's count follows from the header's: a wrong header count shows here.
        const bool last_fixed = c + 1 == n_chunks && vlr_.chunk_size != laz::kVariableChunkSize;
        throw IoError(report_.path, static_cast<std::int64_t>(table_.offset[c]),
                      "corrupt LAZ chunk " + std::to_string(c) + " of " + std::to_string(n_chunks) + " (" +
                          std::to_string(table_.bytes[c]) + " bytes, points " + std::to_string(table_.first[c]) +
                          "-" + std::to_string(table_.first[c] + table_.points[c] - 1) + "): " + errors[c - begin] +
                          (last_fixed ? " (or the header's point count is wrong)" : ""));
      }
    }
    next_chunk_ = end;
    batch_points_ = static_cast<std::size_t>(points);
    batch_pos_ = 0;
  }

  laz::LaszipVlr vlr_;
  std::uint64_t vlr_at_ = 0;
  laz::ChunkTable table_;
  tbb::enumerable_thread_specific<std::unique_ptr<laz::ChunkDecoder>> decoders_;
  std::unique_ptr<tbb::task_arena> arena_;
  std::size_t threads_ = 1;
  std::size_t next_chunk_ = 0;
  std::vector<std::uint8_t> compressed_;
  std::vector<std::uint8_t> batch_;
  std::size_t batch_points_ = 0;
  std::size_t batch_pos_ = 0;
};

}  // namespace

std::unique_ptr<LasPointReader> openLazRecords(const std::string& path, const ReadOptions& options) {
  return std::make_unique<LazReader>(path, options);
}

}  // namespace sylva::io::detail
