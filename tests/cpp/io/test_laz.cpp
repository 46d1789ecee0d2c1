// LAZ reading and writing: the real LAZ files against the LAS decompressions shipped beside
// them (record for record), thread-count independence, bit-exact LAS -> LAZ -> LAS round trips
// for every point format sylva writes (with extra bytes, several chunks, a one-point chunk),
// detection by content, the xy box filter, streaming, and conversion.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../../../cpp/src/io/io_detail.hpp"
#include "las_fixture.hpp"
#include "laz_fixture.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/io/convert.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace sylva::io {
namespace {

using test::TempDir;

const std::string kReal = SYLVA_REAL_DATA_DIR;
const char* const kPairs[] = {"treels_pine_plot", "lidr_topography", "spanner_mls_sparse", "lidr_dbh_slice"};
const char* const kAllLaz[] = {"treels_pine_plot", "lidr_topography", "spanner_mls_sparse", "lidr_dbh_slice",
                               "treecompr_tree",   "lasr_bcts_1",     "lasr_bcts_2",        "lasr_bcts_3",
                               "lasr_bcts_4"};

bool haveReal() { return std::filesystem::exists(kReal + "/laz/lidr_dbh_slice.laz"); }

void expectSameCloud(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.origin(), b.origin());
  EXPECT_TRUE(a.xyz() == b.xyz());
  EXPECT_EQ(a.intensity, b.intensity);
  EXPECT_EQ(a.classification, b.classification);
  EXPECT_EQ(a.return_number, b.return_number);
  EXPECT_EQ(a.timestamp, b.timestamp);
}

TEST(Laz, RealFilesGiveExactlyTheRecordsOfTheirLasDecompressions) {
  if (!haveReal()) GTEST_SKIP() << "real data absent: " << kReal;
  setLogLevel(LogLevel::Error);
  for (const char* name : kPairs) {
    const std::string laz = kReal + "/laz/" + name + ".laz";
    const std::string las = kReal + "/" + name + ".las";
    EXPECT_EQ(detectFormat(laz), CloudFormat::Laz) << name;
    const auto a = test::readAllRecords(laz);
    const auto b = test::readAllRecords(las);
    ASSERT_EQ(a.size(), b.size()) << name;
    EXPECT_TRUE(a == b) << name << ": decompressed records differ from the LAS file";
    // The cloud too: same attributes, same re-centring.
    expectSameCloud(readPointCloud(laz), readPointCloud(las));
  }
}

TEST(Laz, RealFilesDecodeTheSameWithOneAndTwoThreads) {
  if (!haveReal()) GTEST_SKIP() << "real data absent: " << kReal;
  setLogLevel(LogLevel::Error);
  for (const char* name : kAllLaz) {
    const std::string laz = kReal + "/laz/" + name + ".laz";
    auto reader = PointCloudReader::open(laz);
    EXPECT_GT(reader->info().point_count, 0u) << name;
    EXPECT_GT(reader->info().laz_chunks, 0u) << name;
    const auto one = test::readAllRecords(laz, 1);
    const auto two = test::readAllRecords(laz, 2);
    EXPECT_EQ(one.size(), reader->info().point_count * static_cast<std::uint64_t>(reader->info().las_record_length))
        << name;
    EXPECT_TRUE(one == two) << name;
  }
}

TEST(Laz, RoundTripIsBitExactForEveryWrittenFormat) {
  TempDir dir;
  for (int format : {0, 1, 2, 3, 6, 7, 8}) {
    for (int extra : {0, 3}) {
      // 1001 points in chunks of 250: four full chunks and a one-point chunk.
      const auto records = test::syntheticRecords(format, extra, 1001, 11u + static_cast<unsigned>(format));
      const std::string las = dir.file("f" + std::to_string(format) + ".las");
      const std::string laz = dir.file("f" + std::to_string(format) + ".laz");
      test::writeSyntheticLaz(las, format, extra, 1001, 250, 11u + static_cast<unsigned>(format), false);
      test::writeSyntheticLaz(laz, format, extra, 1001, 250, 11u + static_cast<unsigned>(format), true);
      EXPECT_EQ(detectFormat(laz), CloudFormat::Laz);
      const auto back = test::readAllRecords(laz);
      ASSERT_EQ(back.size(), records.size()) << format;
      EXPECT_TRUE(back == records) << "format " << format << " extra " << extra;
      EXPECT_LT(std::filesystem::file_size(laz), std::filesystem::file_size(las)) << format;
      // And back to LAS through the public conversion: the same records again.
      const std::string again = dir.file("again" + std::to_string(format) + ".las");
      const ConvertReport rep = convertPointCloud(laz, again);
      EXPECT_TRUE(rep.record_copy);
      EXPECT_EQ(rep.points_written, 1001u);
      EXPECT_TRUE(test::readAllRecords(again) == records) << format;
    }
  }
}

TEST(Laz, RealLasToLazToLasIsBitExact) {
  if (!haveReal()) GTEST_SKIP() << "real data absent: " << kReal;
  setLogLevel(LogLevel::Error);
  TempDir dir;
  for (const char* name : kPairs) {
    const std::string las = kReal + "/" + name + ".las";
    const std::string laz = dir.file(std::string(name) + ".laz");
    const std::string back = dir.file(std::string(name) + ".las");
    convertPointCloud(las, laz);
    convertPointCloud(laz, back);
    const auto original = test::readAllRecords(las);
    EXPECT_TRUE(test::readAllRecords(laz) == original) << name;
    EXPECT_TRUE(test::readAllRecords(back) == original) << name;
    const CloudInfo a = PointCloudReader::open(las)->info();
    const CloudInfo b = PointCloudReader::open(back)->info();
    EXPECT_EQ(a.crs_wkt, b.crs_wkt) << name;
    EXPECT_EQ(a.las_has_geotiff_keys, b.las_has_geotiff_keys) << name;
    EXPECT_EQ(a.min, b.min) << name;
    EXPECT_EQ(a.max, b.max) << name;
  }
}

TEST(Laz, FormatIsDetectedByContentNotExtension) {
  TempDir dir;
  const std::string laz_named_las = test::writeSyntheticLaz(dir.file("really_laz.las"), 1, 0, 300, 100, 5, true);
  const std::string las_named_laz = test::writeSyntheticLaz(dir.file("really_las.laz"), 1, 0, 300, 100, 5, false);
  EXPECT_EQ(detectFormat(laz_named_las), CloudFormat::Laz);
  EXPECT_EQ(detectFormat(las_named_laz), CloudFormat::Las);
  expectSameCloud(readPointCloud(laz_named_las), readPointCloud(las_named_laz));
  EXPECT_EQ(PointCloudReader::open(laz_named_las)->info().format, CloudFormat::Laz);
}

TEST(Laz, StreamingChunksEqualTheWholeRead) {
  TempDir dir;
  const std::string laz = test::writeSyntheticLaz(dir.file("s.laz"), 7, 2, 5000, 700, 9, true);
  const PointCloud whole = readPointCloud(laz);
  ReadOptions o;
  o.threads = 2;
  auto reader = PointCloudReader::open(laz, o);
  PointCloud all, chunk;
  all.setOrigin(reader->info().origin);
  while (reader->readChunk(chunk, 333) > 0) {
    EXPECT_LE(chunk.size(), 333u);
    all.append(chunk);
  }
  expectSameCloud(all, whole);
  EXPECT_EQ(reader->report().points_read, 5000u);
}

TEST(Laz, XyBoxKeepsExactlyThePointsInside) {
  TempDir dir;
  const std::string laz = test::writeSyntheticLaz(dir.file("b.laz"), 3, 0, 4000, 500, 21, true);
  const std::string las = test::writeSyntheticLaz(dir.file("b.las"), 3, 0, 4000, 500, 21, false);
  const PointCloud all = readPointCloud(laz);
  const Eigen::Vector3d lo = all.xyz().colwise().minCoeff().transpose() + all.origin();
  const Eigen::Vector3d hi = all.xyz().colwise().maxCoeff().transpose() + all.origin();
  ReadOptions o;
  o.xy_box = Eigen::AlignedBox2d(lo.head<2>(), (0.5 * (lo + hi)).head<2>());
  std::vector<bool> inside(all.size());
  std::size_t expected = 0;
  for (std::size_t i = 0; i < all.size(); ++i) {
    inside[i] = o.xy_box.contains((all.point(i) + all.origin()).head<2>());
    if (inside[i]) ++expected;
  }
  ASSERT_GT(expected, 0u);
  ASSERT_LT(expected, all.size());
  ReadReport report;
  const PointCloud part = readPointCloud(laz, o, &report);
  expectSameCloud(part, all.select(inside));
  EXPECT_EQ(report.points_outside_box, all.size() - expected);
  expectSameCloud(readPointCloud(las, o), part);
  // A box away from the file: nothing decoded, a clear error for a whole read.
  o.xy_box = Eigen::AlignedBox2d(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1));
  EXPECT_THROW(readPointCloud(laz, o), IoError);
  auto reader = PointCloudReader::open(laz, o);
  PointCloud chunk;
  EXPECT_EQ(reader->readChunk(chunk, 1000), 0u);
}

TEST(Laz, CloudWriterWritesLazThatReadsBack) {
  TempDir dir;
  const std::string src = test::writeSyntheticLaz(dir.file("src.las"), 1, 0, 3000, 1000, 4, false);
  const PointCloud cloud = readPointCloud(src);
  for (int format : {1, 6}) {
    const std::string out = dir.file("w" + std::to_string(format) + ".laz");
    WriteOptions w;
    w.las_point_format = format;
    w.las_scale = Eigen::Vector3d::Constant(0.001);
    w.laz_chunk_size = 777;
    writePointCloud(out, cloud, w);
    EXPECT_EQ(detectFormat(out), CloudFormat::Laz);
    const PointCloud back = readPointCloud(out);
    ASSERT_EQ(back.size(), cloud.size());
    EXPECT_LT(((back.xyz().rowwise() + (back.origin() - cloud.origin()).transpose()) - cloud.xyz())
                  .cwiseAbs()
                  .maxCoeff(),
              1e-6);
    EXPECT_EQ(back.intensity, cloud.intensity);
    EXPECT_EQ(back.classification, cloud.classification);
    EXPECT_EQ(back.return_number, cloud.return_number);
    EXPECT_EQ(back.timestamp, cloud.timestamp);
  }
  WriteOptions bad;
  bad.las_point_format = 4;
  EXPECT_THROW(writePointCloud(dir.file("w4.laz"), cloud, bad), InvalidArgument);
}

TEST(Laz, ConvertToTextKeepsPointsAndRefusesItsOwnInput) {
  TempDir dir;
  const std::string laz = test::writeSyntheticLaz(dir.file("c.laz"), 1, 0, 500, 200, 8, true);
  std::uint64_t last_done = 0;
  const ConvertReport r = convertPointCloud(laz, dir.file("c.xyz"), {}, [&](std::uint64_t done, std::uint64_t total) {
    EXPECT_EQ(total, 500u);
    last_done = done;
  });
  EXPECT_FALSE(r.record_copy);
  EXPECT_EQ(r.points_written, 500u);
  EXPECT_EQ(last_done, 500u);
  EXPECT_EQ(readPointCloud(dir.file("c.xyz")).size(), 500u);
  EXPECT_THROW(convertPointCloud(laz, laz), InvalidArgument);
  EXPECT_THROW(convertPointCloud(laz, dir.file("c.unknown")), InvalidArgument);
}

}  // namespace
}  // namespace sylva::io
