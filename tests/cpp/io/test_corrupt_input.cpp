// Corrupt input for the LAS and XYZ/CSV readers: systematic truncation and seeded random
// byte flips of valid small files. Nothing may crash; every failure must be an IoError.
// This file is also built alone with AddressSanitizer + UBSan (target test_io_asan), so it
// uses only the PCL-free reader entry points of io_detail.hpp.
#include <gtest/gtest.h>

#include <random>

#include "../../../cpp/src/io/io_detail.hpp"
#include "las_fixture.hpp"
#include "sylva/core/logging.hpp"

namespace sylva::io {
namespace {

using test::LasFixture;
using test::TempDir;

enum class Outcome { Ok, IoErr, Other };

// Opens, streams in chunks of 7, then reads whole; returns what happened.
Outcome tryRead(const std::string& path, bool las, std::string* message = nullptr) {
  setLogLevel(LogLevel::Error);  // thousands of expected warnings would flood the log
  try {
    ReadOptions options;
    options.chunk_points = 5;
    auto reader = las ? detail::openLas(path, options) : detail::openText(path, options, CloudFormat::Xyz);
    PointCloud chunk;
    std::uint64_t total = 0;
    while (std::size_t n = reader->readChunk(chunk, 7)) {
      total += n;
      if (chunk.size() != n) return Outcome::Other;
      chunk.validate("chunk");
    }
    if (las && total != reader->info().point_count) return Outcome::Other;
    auto again = las ? detail::openLas(path, options) : detail::openText(path, options, CloudFormat::Xyz);
    PointCloud all = detail::readAllChecked(*again, nullptr);
    all.validate("cloud");
    if (all.size() != total) return Outcome::Other;
    return Outcome::Ok;
  } catch (const IoError& e) {
    if (message) *message = e.what();
    return Outcome::IoErr;
  } catch (const std::exception& e) {
    if (message) *message = e.what();
    return Outcome::Other;
  }
}

std::vector<std::uint8_t> validLas(int minor, int format, int extra_bytes, bool wkt) {
  LasFixture f;
  f.minor = minor;
  f.format = format;
  f.extra_bytes = extra_bytes;
  f.points = test::randomPoints(23, 7u + static_cast<unsigned>(format));
  if (wkt) f.wkt = "PROJCS[\"test\"]";
  f.extra_vlr_bytes = 10;
  return f.bytes();
}

TEST(IoCorrupt, EveryTruncationOfALasFileIsAnIoError) {
  TempDir dir;
  const std::string path = dir.file("t.las");
  for (auto [minor, format] : {std::pair{2, 1}, std::pair{4, 6}, std::pair{0, 0}, std::pair{3, 5}}) {
    const auto bytes = validLas(minor, format, 3, true);
    test::writeBytes(path, bytes);
    ASSERT_EQ(tryRead(path, true), Outcome::Ok) << "format " << format;
    // Every length through the header and VLRs, then every 5th byte through the records.
    for (std::size_t len = 0; len < bytes.size(); len += (len < 480 ? 1 : 5)) {
      test::writeBytes(path, std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + static_cast<long>(len)));
      std::string msg;
      const Outcome o = tryRead(path, true, &msg);
      ASSERT_EQ(o, Outcome::IoErr) << "LAS 1." << minor << " format " << format << " truncated to " << len
                                   << " bytes: " << msg;
      ASSERT_NE(msg.find(path), std::string::npos) << msg;
      ASSERT_NE(msg.find("byte offset"), std::string::npos) << msg;
    }
  }
}

TEST(IoCorrupt, RandomByteFlipsOfALasFileNeverCrash) {
  TempDir dir;
  const std::string path = dir.file("f.las");
  std::mt19937 rng(20261213);
  int ok = 0, errors = 0;
  for (auto [minor, format] : {std::pair{2, 1}, std::pair{4, 7}, std::pair{4, 10}, std::pair{1, 3}}) {
    const auto valid = validLas(minor, format, 2, true);
    for (int trial = 0; trial < 250; ++trial) {
      auto bytes = valid;
      const int flips = 1 + static_cast<int>(rng() % 6);
      for (int k = 0; k < flips; ++k) {
        // Half of the flips hit the header and VLRs, where a flip changes the meaning.
        const std::size_t limit = (rng() & 1) ? std::min<std::size_t>(bytes.size(), 450) : bytes.size();
        bytes[rng() % limit] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
      }
      test::writeBytes(path, bytes);
      std::string msg;
      const Outcome o = tryRead(path, true, &msg);
      ASSERT_NE(o, Outcome::Other) << "trial " << trial << ": " << msg;
      (o == Outcome::Ok ? ok : errors)++;
    }
  }
  // Both outcomes must occur, or the flips did not exercise anything.
  EXPECT_GT(ok, 30);
  EXPECT_GT(errors, 30);
}

TEST(IoCorrupt, TruncatedAndFlippedTextNeverCrashes) {
  TempDir dir;
  const std::string path = dir.file("t.xyz");
  std::string text = "# comment\nx y z intensity classification\n";
  std::mt19937 rng(5);
  for (int i = 0; i < 40; ++i) {
    text += std::to_string(i * 0.5) + " " + std::to_string(-i * 0.25) + " " + std::to_string(i) + " " +
            std::to_string(i * 3) + " " + std::to_string(i % 7) + "\n";
  }
  const std::vector<std::uint8_t> valid(text.begin(), text.end());
  test::writeBytes(path, valid);
  ASSERT_EQ(tryRead(path, false), Outcome::Ok);
  int errors = 0;
  for (std::size_t len = 0; len < valid.size(); len += 3) {
    test::writeBytes(path, std::vector<std::uint8_t>(valid.begin(), valid.begin() + static_cast<long>(len)));
    std::string msg;
    const Outcome o = tryRead(path, false, &msg);
    ASSERT_NE(o, Outcome::Other) << len << ": " << msg;
    errors += o == Outcome::IoErr;
  }
  EXPECT_GT(errors, 0);  // cutting inside the header or a line must be reported
  for (int trial = 0; trial < 200; ++trial) {
    auto bytes = valid;
    for (int k = 0; k < 3; ++k) bytes[rng() % bytes.size()] = static_cast<std::uint8_t>(rng() & 0xFF);
    test::writeBytes(path, bytes);
    std::string msg;
    ASSERT_NE(tryRead(path, false, &msg), Outcome::Other) << trial << ": " << msg;
  }
}

TEST(IoCorrupt, TruncatedRealLasFileNamesTheOffsetWhereDataEnds) {
  const std::string real = std::string(SYLVA_REAL_DATA_DIR) + "/lidr_dbh_slice.las";
  if (!std::ifstream(real)) GTEST_SKIP() << "real data absent: " << real;
  TempDir dir;
  const auto bytes = test::readBytes(real);
  const std::string path = dir.file("cut.las");
  const std::size_t cut = bytes.size() - 100;
  test::writeBytes(path, std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + static_cast<long>(cut)));
  try {
    detail::openLas(path, {});
    FAIL() << "truncated file accepted";
  } catch (const IoError& e) {
    EXPECT_EQ(e.byteOffset(), static_cast<std::int64_t>(cut));
    EXPECT_NE(std::string(e.what()).find("1369"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace sylva::io
