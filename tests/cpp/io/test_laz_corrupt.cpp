// Bad LAZ input: truncated files, corrupt chunk tables, chunks whose arithmetic decoder runs
// past its bytes, laszip VLRs that lie, point counts larger than the data, random byte flips.
// Each must be an IoError naming the file and the byte offset (chunk or table); nothing may
// crash, hang or return a cloud of wrong points. This file is also built with AddressSanitizer
// and UBSan (target test_io_asan), so it uses only PCL-free reader entry points.
#include <gtest/gtest.h>

#include <random>

#include "../../../cpp/src/io/io_detail.hpp"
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

}  // namespace
}  // namespace sylva::io
