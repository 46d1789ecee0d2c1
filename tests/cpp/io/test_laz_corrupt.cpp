// Bad LAZ input: truncated files, corrupt chunk tables, chunks whose arithmetic decoder runs
// past its bytes, laszip VLRs that lie, point counts larger than the data, random byte flips.
// Each must be an IoError naming the file and the byte offset (chunk or table); nothing may
// crash, hang or return a cloud of wrong points. This file is also built with AddressSanitizer
// and UBSan (target test_io_asan), so it uses only PCL-free reader entry points.
#include <gtest/gtest.h>

#include <random>

#include "../../../cpp/src/io/io_detail.hpp"
#include "../../../cpp/src/io/laz_format.hpp"
#include "las_fixture.hpp"
#include "laz_fixture.hpp"
#include "sylva/core/logging.hpp"

namespace sylva::io {
namespace {

using test::TempDir;

struct ReadResult {
  bool ok = false;
  bool io_error = false;
  std::string message;
  std::int64_t offset = IoError::kNoOffset;
  std::vector<std::uint8_t> records;
};

/// Reads every record of a LAS/LAZ file (and the cloud, in chunks of 777 points).
ReadResult readLaz(const std::string& path) {
  setLogLevel(LogLevel::Error);
  ReadResult r;
  try {
    r.records = test::readAllRecords(path);
    ReadOptions o;
    o.chunk_points = 777;
    auto reader = detail::openLas(path, o);
    PointCloud chunk;
    std::uint64_t n = 0;
    while (reader->readChunk(chunk, 777) > 0) n += chunk.size();
    if (n != reader->info().point_count) throw std::runtime_error("cloud size differs from the header");
    r.ok = true;
  } catch (const IoError& e) {
    r.io_error = true;
    r.message = e.what();
    r.offset = e.byteOffset();
  } catch (const std::exception& e) {
    r.message = std::string("not an IoError: ") + e.what();
  }
  return r;
}

TEST(LazCorrupt, EveryTruncationIsAnIoErrorNamingTheFile) {
  TempDir dir;
  const auto laz = test::writeSyntheticLaz(dir.file("full.laz"), 1, 0, 700, 256, 3);
  const auto bytes = test::readBytes(laz);
  const std::string path = dir.file("cut.laz");
  for (std::size_t cut = 0; cut < bytes.size(); cut += (cut < 400 ? 7 : 61)) {
    test::writeBytes(path, std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + static_cast<long>(cut)));
    const ReadResult r = readLaz(path);
    ASSERT_TRUE(r.io_error) << "cut at " << cut << ": " << (r.ok ? "read without error" : r.message);
    EXPECT_NE(r.message.find(path), std::string::npos) << r.message;
  }
}

/// Where the parts of a LAZ file are (read from its bytes as the format defines them).
struct LazLayout {
  std::uint32_t data_offset = 0;
  std::uint64_t vlr_payload = 0;  // laszip VLR payload offset
  std::uint64_t table_at = 0;
  laz::ChunkTable table;
};

LazLayout layoutOf(const std::vector<std::uint8_t>& b) {
  LazLayout l;
  std::memcpy(&l.data_offset, b.data() + 96, 4);
  std::uint32_t n_vlrs = 0;
  std::memcpy(&n_vlrs, b.data() + 100, 4);
  std::uint16_t header_size = 0;
  std::memcpy(&header_size, b.data() + 94, 2);
  std::uint64_t pos = header_size;
  for (std::uint32_t i = 0; i < n_vlrs; ++i) {
    std::uint16_t len = 0, id = 0;
    std::memcpy(&id, b.data() + pos + 18, 2);
    std::memcpy(&len, b.data() + pos + 20, 2);
    if (id == laz::kVlrRecordId) l.vlr_payload = pos + 54;
    pos += 54 + len;
  }
  std::int64_t t = 0;
  std::memcpy(&t, b.data() + l.data_offset, 8);
  l.table_at = static_cast<std::uint64_t>(t);
  std::uint64_t count = 0;
  std::uint32_t legacy = 0;
  std::memcpy(&legacy, b.data() + 107, 4);
  count = legacy;
  if (b[25] == 4) std::memcpy(&count, b.data() + 247, 8);
  std::uint32_t chunk_size = 0;
  std::memcpy(&chunk_size, b.data() + l.vlr_payload + 12, 4);
  const std::vector<std::uint8_t> table(b.begin() + static_cast<long>(l.table_at), b.end());
  std::uint16_t record_length = 0;
  std::memcpy(&record_length, b.data() + 105, 2);
  l.table = laz::decodeChunkTable("layout", table, l.table_at, l.data_offset + 8, count, chunk_size, record_length);
  return l;
}

class LazBadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    setLogLevel(LogLevel::Error);
    good_path_ = test::writeSyntheticLaz(dir_.file("good.laz"), 3, 2, 700, 256, 5);  // chunks of 256, 256, 188
    good_ = test::readBytes(good_path_);
    layout_ = layoutOf(good_);
    bad_ = dir_.file("bad.laz");
  }
  /// Writes the bytes and expects an IoError at `offset` whose message names the file and holds `what`.
  void expectError(const std::vector<std::uint8_t>& bytes, std::int64_t offset, const std::string& what) {
    test::writeBytes(bad_, bytes);
    const ReadResult r = readLaz(bad_);
    ASSERT_TRUE(r.io_error) << (r.ok ? "read without error" : r.message);
    EXPECT_EQ(r.offset, offset) << r.message;
    EXPECT_NE(r.message.find(bad_), std::string::npos) << r.message;
    EXPECT_NE(r.message.find(what), std::string::npos) << r.message;
  }
  TempDir dir_;
  std::string good_path_, bad_;
  std::vector<std::uint8_t> good_;
  LazLayout layout_;
};

TEST_F(LazBadInput, TheValidFileReads) {
  ASSERT_EQ(layout_.table.offset.size(), 3u);
  const ReadResult r = readLaz(good_path_);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_TRUE(r.records == test::syntheticRecords(3, 2, 700, 5));
}

TEST_F(LazBadInput, CorruptChunkTablesNameTheTable) {
  const auto data_at = static_cast<std::int64_t>(layout_.data_offset);
  const auto table_at = static_cast<std::int64_t>(layout_.table_at);
  auto b = good_;
  const std::int64_t far = 1 << 30;
  std::memcpy(b.data() + layout_.data_offset, &far, 8);
  expectError(b, data_at, "chunk table offset");
  b = good_;
  const std::int64_t self = layout_.data_offset;
  std::memcpy(b.data() + layout_.data_offset, &self, 8);
  expectError(b, data_at, "never written");
  b = good_;
  b[layout_.table_at + 4] = 7;  // number of chunks
  expectError(b, table_at + 4, "chunk table lists 7 chunks");
  b = good_;
  b[layout_.table_at] = 1;  // version
  expectError(b, table_at, "chunk table version 1");
  // The coded chunk sizes: a change is caught by the size checks, or (in the coder's last
  // bytes, which the decoded sizes need not depend on) leaves the table and the points intact.
  const auto original = test::syntheticRecords(3, 2, 700, 5);
  int caught = 0;
  for (std::size_t k = 8; k < good_.size() - layout_.table_at; ++k) {
    b = good_;
    b[layout_.table_at + k] ^= 0x5A;
    test::writeBytes(bad_, b);
    const ReadResult r = readLaz(bad_);
    ASSERT_TRUE(r.ok || r.io_error) << r.message;
    if (r.ok) {
      EXPECT_TRUE(r.records == original) << "table byte " << k << " changed the points without an error";
    } else {
      ++caught;
      EXPECT_NE(r.message.find("chunk"), std::string::npos) << r.message;
    }
  }
  EXPECT_GT(caught, 0);
}

TEST_F(LazBadInput, AChunkWhoseDecoderRunsPastItsBytesNamesTheChunk) {
  // Chunk 1 loses its last 6 bytes; the chunk table is rewritten to match, so only the
  // arithmetic decoder can notice.
  const auto& t = layout_.table;
  auto sizes = t.bytes;
  sizes[1] -= 6;
  std::vector<std::uint8_t> b(good_.begin(), good_.begin() + static_cast<long>(t.offset[1] + sizes[1]));
  b.insert(b.end(), good_.begin() + static_cast<long>(t.offset[2]), good_.begin() + static_cast<long>(layout_.table_at));
  const std::uint64_t table_at = b.size();
  const auto table = laz::encodeChunkTable(sizes, t.points, false);
  b.insert(b.end(), table.begin(), table.end());
  std::memcpy(b.data() + layout_.data_offset, &table_at, 8);
  expectError(b, static_cast<std::int64_t>(t.offset[1]), "corrupt LAZ chunk 1 of 3");
  const ReadResult r = readLaz(bad_);
  EXPECT_NE(r.message.find("past its"), std::string::npos) << r.message;
  // And a chunk that stops short of its bytes: 6 bytes of another chunk appended.
  sizes = t.bytes;
  sizes[0] += 6;
  b.assign(good_.begin(), good_.begin() + static_cast<long>(t.offset[1]));
  b.insert(b.end(), good_.begin() + static_cast<long>(t.offset[1]), good_.begin() + static_cast<long>(t.offset[1] + 6));
  b.insert(b.end(), good_.begin() + static_cast<long>(t.offset[1]), good_.begin() + static_cast<long>(layout_.table_at));
  const std::uint64_t table_at2 = b.size();
  const auto table2 = laz::encodeChunkTable(sizes, t.points, false);
  b.insert(b.end(), table2.begin(), table2.end());
  std::memcpy(b.data() + layout_.data_offset, &table_at2, 8);
  expectError(b, static_cast<std::int64_t>(t.offset[0]), "corrupt LAZ chunk 0 of 3");
}

TEST_F(LazBadInput, AVlrThatLiesAboutTheItemsIsRefusedOrCaught) {
  const auto vlr = static_cast<std::int64_t>(layout_.vlr_payload);
  const std::size_t items = layout_.vlr_payload + 34;  // POINT10, GPSTIME11, RGB12, BYTE(2)
  auto b = good_;
  b[items + 6 * 2] = laz::kWavepacket13;  // RGB12 -> WAVEPACKET13
  expectError(b, vlr + 34, "needs [POINT10, GPSTIME11, RGB12, BYTE(2)]");
  b = good_;
  b[items + 6 * 0 + 4] = 3;  // POINT10 v3
  expectError(b, vlr + 34, "item POINT10 v3 is not implemented");
  b = good_;
  b[layout_.vlr_payload] = laz::kLayeredChunked;
  expectError(b, vlr, "layered");
  b = good_;
  const std::uint32_t hundred = 100;
  std::memcpy(b.data() + layout_.vlr_payload + 12, &hundred, 4);  // chunk size 256 -> 100
  expectError(b, static_cast<std::int64_t>(layout_.table_at) + 4, "chunks of 100 points");
  // Versions that fit the header but not the data: the chunks must not decode as if they did.
  for (std::size_t item = 0; item < 4; ++item) {
    b = good_;
    b[items + 6 * item + 4] = 1;  // v2 -> v1
    test::writeBytes(bad_, b);
    const ReadResult r = readLaz(bad_);
    ASSERT_TRUE(r.io_error) << "item " << item << " as v1: " << (r.ok ? "read without error" : r.message);
    EXPECT_NE(r.message.find("corrupt LAZ chunk 0"), std::string::npos) << r.message;
    EXPECT_EQ(r.offset, static_cast<std::int64_t>(layout_.table.offset[0])) << r.message;
  }
  // No laszip VLR at all although the format byte says LAZ.
  b = good_;
  b[layout_.vlr_payload - 54 + 18] = 0x11;
  expectError(b, 104, "no laszip VLR");
}

TEST_F(LazBadInput, VariableSizeChunksReadAndImplausibleCountsAreRefused) {
  // The same chunks described by a variable-size chunk table (counts stored per chunk), as
  // LASzip writes with adaptive chunking: the file must read exactly as before.
  const auto& t = layout_.table;
  auto with_table = [&](const std::vector<std::uint64_t>& points) {
    std::vector<std::uint8_t> b(good_.begin(), good_.begin() + static_cast<long>(layout_.table_at));
    const auto table = laz::encodeChunkTable(t.bytes, points, true);
    b.insert(b.end(), table.begin(), table.end());
    const std::uint32_t variable = laz::kVariableChunkSize;
    std::memcpy(b.data() + layout_.vlr_payload + 12, &variable, 4);
    return b;
  };
  test::writeBytes(bad_, with_table(t.points));
  const ReadResult ok = readLaz(bad_);
  ASSERT_TRUE(ok.ok) << ok.message;
  EXPECT_TRUE(ok.records == test::syntheticRecords(3, 2, 700, 5));
  // Counts that add up to the header's but move points between chunks: the chunks' own
  // streams disagree.
  expectError(with_table({300, 212, 188}), static_cast<std::int64_t>(t.offset[0]), "corrupt LAZ chunk 0");
  // A count no chunk of that size can hold: refused before anything is allocated for it.
  auto b = with_table({256, 4000000000ull, 188});
  const std::uint32_t total = 4000000444u;
  std::memcpy(b.data() + 107, &total, 4);
  expectError(b, static_cast<std::int64_t>(layout_.table_at) + 8, "claims 4000000000 points");
}

TEST_F(LazBadInput, APointCountLargerThanTheDataIsAnError) {
  auto b = good_;
  const std::uint32_t more = 68453;
  std::memcpy(b.data() + 107, &more, 4);
  expectError(b, static_cast<std::int64_t>(layout_.table_at) + 4, "68453 points");
}

TEST(LazBadReal, ADbhSliceHeaderPromisingMorePointsIsAnErrorForLazAndLas) {
  const std::string dir = std::string(SYLVA_REAL_DATA_DIR);
  if (!std::ifstream(dir + "/laz/lidr_dbh_slice.laz")) GTEST_SKIP() << "real data absent: " << dir;
  setLogLevel(LogLevel::Error);
  TempDir tmp;
  // The header promises 68,453 points; the file holds 1,369 (LAS 1.4: both counts).
  for (const std::string name : {"laz/lidr_dbh_slice.laz", "lidr_dbh_slice.las"}) {
    auto b = test::readBytes(dir + "/" + name);
    const std::uint32_t legacy = 68453;
    const std::uint64_t count = 68453;
    std::memcpy(b.data() + 107, &legacy, 4);
    std::memcpy(b.data() + 247, &count, 8);
    const std::string path = tmp.file("dbh" + std::to_string(b.size()));
    test::writeBytes(path, b);
    const ReadResult r = readLaz(path);
    ASSERT_TRUE(r.io_error) << name << ": " << (r.ok ? "read without error" : r.message);
    EXPECT_NE(r.message.find("68453"), std::string::npos) << r.message;
    // LAS knows how many records the file holds; point-wise LAZ chunks do not store their count.
    EXPECT_NE(r.message.find(name == "lidr_dbh_slice.las" ? "1369" : "chunk table"), std::string::npos) << r.message;
    EXPECT_GT(r.offset, 0) << r.message;
    EXPECT_NE(r.message.find(path), std::string::npos) << r.message;
  }
}

TEST_F(LazBadInput, RandomByteChangesInTheChunksAreCaught) {
  // Changes inside the compressed streams (the raw first point of each chunk is stored plain
  // and can change undetected, like any byte of a LAS file, so it is left out).
  const auto original = test::syntheticRecords(3, 2, 700, 5);
  std::vector<std::uint64_t> stream_bytes;
  for (std::size_t c = 0; c < layout_.table.offset.size(); ++c) {
    for (std::uint64_t k = 36; k < layout_.table.bytes[c]; ++k) stream_bytes.push_back(layout_.table.offset[c] + k);
  }
  std::mt19937 rng(1234);
  int caught = 0, trials = 300;
  for (int t = 0; t < trials; ++t) {
    auto b = good_;
    const auto at = stream_bytes[rng() % stream_bytes.size()];
    b[at] = static_cast<std::uint8_t>(b[at] ^ (1u + rng() % 255u));
    test::writeBytes(bad_, b);
    const ReadResult r = readLaz(bad_);
    ASSERT_TRUE(r.ok || r.io_error) << r.message;
    if (r.io_error) {
      ++caught;
      EXPECT_NE(r.message.find("corrupt LAZ chunk"), std::string::npos) << r.message;
    } else {
      // A change the decoder cannot see would have to leave the points intact.
      EXPECT_TRUE(r.records == original) << "byte " << at << " changed the points without an error";
    }
  }
  EXPECT_GE(caught, trials * 97 / 100);
}

}  // namespace
}  // namespace sylva::io
