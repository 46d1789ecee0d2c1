// LAZ reader: the LAS header and VLRs as for LAS (las_point_reader.cpp), then the laszip VLR
// and the chunk table, both checked before any chunk is decoded. Chunks are decoded in batches
// of one chunk per thread, in parallel (TBB, one decoder per thread); while the caller works on
// one batch, the next decodes in the background, so decoding overlaps the caller's processing
// (with more than one thread: with one, the caller decodes each batch when it needs it).
// The background batch is a task of the reader's own arena, and a caller that has finished its
// batch joins that arena to decode the rest of the next one instead of blocking: the threads
// at work never outnumber the arena's (a separate decoding thread beside them would compete for
// the same cores and leave a core idle while the caller waits). Each chunk depends only on its
// own bytes, so the records, and the cloud built from them, do not depend on the thread count.
// Memory stays bounded by two batches: a billion-point file streams through readChunk.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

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
    arena_ = std::make_unique<tbb::task_arena>(static_cast<int>(threads_));
  }
  ~LazReader() override {
    if (!ahead_running_) return;
    try {
      waitAhead();
    } catch (...) {  // the batch is not wanted any more, nor its error
    }
  }

 protected:
  void fetch(std::size_t n, std::uint8_t* dst) override {
    const std::size_t rl = header_.record_length;
    while (n > 0) {
      if (current_.pos == current_.points) advance();
      const std::size_t m = std::min(n, current_.points - current_.pos);
      std::memcpy(dst, current_.records.data() + current_.pos * rl, m * rl);
      dst += m * rl;
      current_.pos += m;
      n -= m;
    }
  }

  std::size_t blockHint(std::size_t max) override {
    if (current_.pos < current_.points) return std::min(max, current_.points - current_.pos);
    if (ahead_running_) return std::min(max, ahead_.points);
    return std::min<std::size_t>(max, static_cast<std::size_t>(pointsFrom(next_chunk_, batchEnd(next_chunk_))));
  }

 private:
  void readLaszipVlr() {
    const std::string& path = report_.path;
    bool found = false;
    for (const auto& e : header_.vlrs) {
      if (e.user_id == laz::kVlrUserId && e.record_id == laz::kVlrRecordId) {
        vlr_at_ = e.payload_offset;
        vlr_ = laz::parseLaszipVlr(path, e.payload.data(), e.payload.size(), e.payload_offset);
        found = true;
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
    table_ = laz::decodeChunkTable(path, table, t_at, chunks_at, header_.count, vlr_.chunk_size,
                                   header_.record_length);
    info_.laz_chunks = table_.offset.size();
  }

  /// Consecutive chunks decoded together, one per thread.
  struct Batch {
    ByteBuffer compressed, records;
    std::size_t first_chunk = 0, end_chunk = 0;
    std::size_t points = 0, pos = 0;
  };

  std::size_t batchEnd(std::size_t first) const {
    return std::min(table_.offset.size(), first + std::max<std::size_t>(1, threads_));
  }
  std::uint64_t pointsFrom(std::size_t first, std::size_t end) const {
    std::uint64_t p = 0;
    for (std::size_t c = first; c < end; ++c) p += table_.points[c];
    return p;
  }
  void assign(Batch& b) {
    b.first_chunk = next_chunk_;
    b.end_chunk = batchEnd(next_chunk_);
    if (b.end_chunk == b.first_chunk) throw std::logic_error("LazReader: no chunk left to decode");
    b.points = static_cast<std::size_t>(pointsFrom(b.first_chunk, b.end_chunk));
    b.pos = 0;
    next_chunk_ = b.end_chunk;
  }

  /// Makes the next batch current (waiting for the background decode, or decoding it here) and
  /// starts decoding the one after it in the background.
  void advance() {
    if (ahead_running_) {
      waitAhead();
      std::swap(current_, ahead_);
    } else {
      assign(current_);
      decode(current_);
    }
    // With one thread the caller decodes each batch itself: a task enqueued in an arena of one
    // would run on a TBB worker thread of its own (an arena's enqueued work always gets one).
    if (threads_ > 1 && next_chunk_ < table_.offset.size()) {
      assign(ahead_);
      ahead_running_ = true;
      arena_->enqueue(ahead_done_->defer([this] { decode(ahead_); }));
    }
  }

  /// Waits for the background batch, helping to decode it; rethrows its error.
  void waitAhead() {
    ahead_running_ = false;
    arena_->execute([this] { ahead_done_->wait(); });
  }

  void decode(Batch& b) {
    const std::size_t rl = header_.record_length;
    const std::size_t n_chunks = table_.offset.size();
    const std::size_t begin = b.first_chunk, end = b.end_chunk;
    const std::uint64_t first_byte = table_.offset[begin];
    const std::uint64_t last_byte = table_.offset[end - 1] + table_.bytes[end - 1];
    b.compressed.resize(static_cast<std::size_t>(last_byte - first_byte));
    seekRead(first_byte, b.compressed.data(), b.compressed.size());
    b.records.resize(b.points * rl);
    std::vector<std::string> errors(end - begin);
    arena_->execute([&] {
      tbb::parallel_for(begin, end, [&](std::size_t c) {
        try {
          const std::size_t at = static_cast<std::size_t>(table_.offset[c] - first_byte);
          const std::size_t row = static_cast<std::size_t>(table_.first[c] - table_.first[begin]);
          decoders_.local()->decode(b.compressed.data() + at, static_cast<std::size_t>(table_.bytes[c]),
                                    static_cast<std::size_t>(table_.points[c]), b.records.data() + row * rl);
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
  }

  laz::LaszipVlr vlr_;
  std::uint64_t vlr_at_ = 0;
  laz::ChunkTable table_;
  tbb::enumerable_thread_specific<std::unique_ptr<laz::ChunkDecoder>> decoders_;
  std::unique_ptr<tbb::task_arena> arena_;
  std::size_t threads_ = 1;
  std::size_t next_chunk_ = 0;  // first chunk not yet in a batch
  Batch current_, ahead_;
  bool ahead_running_ = false;
  // Decodes `ahead_`, the only user of file_ while it runs. Held by pointer: a task_group's
  // destructor may throw (never here: the reader's destructor waits for it first).
  std::unique_ptr<tbb::task_group> ahead_done_ = std::make_unique<tbb::task_group>();
};

}  // namespace

std::unique_ptr<LasPointReader> openLazRecords(const std::string& path, const ReadOptions& options) {
  return std::make_unique<LazReader>(path, options);
}

}  // namespace sylva::io::detail
