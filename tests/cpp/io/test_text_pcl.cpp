// XYZ/CSV text and PCD/PLY (through PCL): parsing, NaN handling, errors with line numbers
// and byte offsets, format detection by content, write/read round trips.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "las_fixture.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace sylva::io {
namespace {

using test::TempDir;

void writeText(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

PointCloud sampleCloud(std::size_t n, bool attributes) {
  PointCloud c;
  c.xyz().resize(static_cast<Eigen::Index>(n), 3);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i);
    c.xyz().row(static_cast<Eigen::Index>(i)) << 0.125 * t, -0.5 * t + 3.0, std::sin(t);
    if (attributes) {
      c.intensity.push_back(static_cast<float>(i * 7 % 1000));
      c.classification.push_back(static_cast<std::uint8_t>(i % 10));
      c.return_number.push_back(static_cast<std::uint8_t>(1 + i % 4));
      c.timestamp.push_back(5000.0 + 0.25 * t);
    }
  }
  c.setOrigin({400000.0, 5600000.0, 100.0});
  return c;
}

TEST(Text, XyzWithCommentsHeaderAndNamedIntensity) {
  TempDir dir;
  const std::string path = dir.file("a.xyz");
  writeText(path, "# exported by a scanner\n\nX Y Z Intensity other\n"
                  "100.5 200.25 10 17 9\n// comment\n101.5\t201.25  11 18 9\n102.5 202.25 12 19 9");
  ReadReport report;
  const PointCloud c = readPointCloud(path, {}, &report);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(report.format, CloudFormat::Xyz);
  EXPECT_EQ(c.origin(), Eigen::Vector3d(100, 200, 10));
  EXPECT_DOUBLE_EQ(c.xyz()(1, 0), 1.5);
  EXPECT_DOUBLE_EQ(c.xyz()(2, 2), 2.0);
  ASSERT_TRUE(c.hasIntensity());
  EXPECT_EQ(c.intensity[2], 19.0f);
  EXPECT_FALSE(c.hasClassification());
  ReadOptions abs;
  abs.recentre = false;
  EXPECT_DOUBLE_EQ(readPointCloud(path, abs).xyz()(2, 1), 202.25);
}

TEST(Text, CsvWithoutHeaderUsesTheFirstThreeColumns) {
  TempDir dir;
  const std::string path = dir.file("b.txt");  // extension says xyz, content says csv
  writeText(path, "1,2,3,99\n4, 5 ,6,99\r\n");
  EXPECT_EQ(detectFormat(path), CloudFormat::Csv);
  ReadOptions o;
  o.recentre = false;
  const PointCloud c = readPointCloud(path, o);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.xyz()(1, 1), 5.0);
  EXPECT_FALSE(c.hasIntensity());  // an unnamed fourth column is not guessed
}

TEST(Text, NonFinitePointsAreDroppedAndCounted) {
  TempDir dir;
  const std::string path = dir.file("n.xyz");
  writeText(path, "x y z\n1 2 3\nnan 2 3\n4 inf 6\n7 8 -inf\n9 9 9\n");
  ReadReport report;
  const PointCloud c = readPointCloud(path, {}, &report);
  EXPECT_EQ(c.size(), 2u);
  EXPECT_EQ(report.points_read, 2u);
  EXPECT_EQ(report.points_dropped_nonfinite, 3u);
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_NE(report.warnings[0].find("3 points with NaN/inf"), std::string::npos);
  writeText(path, "nan 1 1\n1 nan 1\n");
  try {
    readPointCloud(path);
    FAIL();
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("all 2 points have non-finite"), std::string::npos) << e.what();
  }
}

TEST(Text, MalformedLinesNameLineAndByteOffset) {
  TempDir dir;
  const std::string path = dir.file("m.xyz");
  const std::string good = "x y z\n1 2 3\n";
  writeText(path, good + "4 5 abc\n");
  try {
    readPointCloud(path);
    FAIL();
  } catch (const IoError& e) {
    EXPECT_EQ(e.byteOffset(), static_cast<std::int64_t>(good.size() + 4));  // the bad token
    EXPECT_NE(std::string(e.what()).find("line 3"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'abc'"), std::string::npos) << e.what();
  }
  writeText(path, good + "1 2 3\n4 5\n");
  try {
    readPointCloud(path);
    FAIL();
  } catch (const IoError& e) {
    EXPECT_EQ(e.byteOffset(), static_cast<std::int64_t>(good.size() + 6));
    EXPECT_NE(std::string(e.what()).find("line 4: expected at least 3 columns, found 2"), std::string::npos)
        << e.what();
  }
  writeText(path, "a b c\n1 2 3\n");
  EXPECT_THROW(readPointCloud(path), IoError);  // a header without x, y, z
  writeText(path, "x y z classification\n1 2 3 2.5\n");
  EXPECT_THROW(readPointCloud(path), IoError);  // classification must be an integer
  writeText(path, "# only a comment\n");
  EXPECT_THROW(readPointCloud(path), IoError);  // empty cloud
}

TEST(Text, WriteReadRoundTripIsExact) {
  TempDir dir;
  const PointCloud c = sampleCloud(50, true);
  for (const char* name : {"r.xyz", "r.csv"}) {
    const std::string path = dir.file(name);
    writePointCloud(path, c);
    const PointCloud back = readPointCloud(path);
    ASSERT_EQ(back.size(), c.size());
    for (Eigen::Index i = 0; i < 50; ++i) {
      for (int a = 0; a < 3; ++a) {
        // Shortest round-trip text of the absolute value: exact in absolute terms.
        ASSERT_EQ(back.xyz()(i, a) + back.origin()[a], c.xyz()(i, a) + c.origin()[a]);
      }
    }
    EXPECT_EQ(back.intensity, c.intensity);
    EXPECT_EQ(back.classification, c.classification);
    EXPECT_EQ(back.return_number, c.return_number);
    EXPECT_EQ(back.timestamp, c.timestamp);
  }
}

TEST(Text, StreamingChunksCoverTheFile) {
  TempDir dir;
  const std::string path = dir.file("s.xyz");
  std::string text;
  for (int i = 0; i < 1000; ++i) text += std::to_string(i) + " 0 0\n";
  writeText(path, text);
  auto reader = PointCloudReader::open(path);
  EXPECT_FALSE(reader->info().point_count_known);
  PointCloud chunk;
  std::size_t total = 0;
  double last = -1;
  while (std::size_t n = reader->readChunk(chunk, 300)) {
    EXPECT_LE(n, 300u);
    EXPECT_GT(chunk.xyz()(0, 0) + chunk.origin()[0], last);
    last = chunk.xyz()(static_cast<Eigen::Index>(n) - 1, 0) + chunk.origin()[0];
    total += n;
  }
  EXPECT_EQ(total, 1000u);
  EXPECT_EQ(last, 999.0);
}

TEST(Pcl, PcdAndPlyRoundTripInDoubleWithAttributes) {
  TempDir dir;
  const PointCloud c = sampleCloud(200, true);
  for (const char* name : {"r.pcd", "r.ply"}) {
    const std::string path = dir.file(name);
    writePointCloud(path, c);
    EXPECT_EQ(detectFormat(path), std::string(name) == "r.pcd" ? CloudFormat::Pcd : CloudFormat::Ply);
    ReadReport report;
    const PointCloud back = readPointCloud(path, {}, &report);
    ASSERT_EQ(back.size(), c.size()) << name;
    EXPECT_EQ(report.points_in_header, 200u);
    // Origin = floored min of the points.
    EXPECT_EQ(back.origin(), Eigen::Vector3d(400000, 5599903, 99));
    double worst = 0;
    for (Eigen::Index i = 0; i < 200; ++i) {
      worst = std::max(worst, (back.xyz().row(i) + back.origin().transpose() - c.xyz().row(i) -
                               c.origin().transpose()).cwiseAbs().maxCoeff());
    }
    EXPECT_LT(worst, 1e-8) << name;  // stored as double: projected coordinates keep precision
    EXPECT_EQ(back.intensity, c.intensity) << name;
    EXPECT_EQ(back.classification, c.classification) << name;
    EXPECT_EQ(back.return_number, c.return_number) << name;
    EXPECT_EQ(back.timestamp, c.timestamp) << name;
  }
}

TEST(Pcl, PcdNanPointsAreDroppedAndBadFilesAreIoErrors) {
  TempDir dir;
  const std::string path = dir.file("n.pcd");
  writeText(path,
            "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4\nHEIGHT 1\n"
            "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA ascii\n1 2 3\nnan nan nan\n4 5 6\n7 8 9\n");
  ReadReport report;
  const PointCloud c = readPointCloud(path, {}, &report);
  EXPECT_EQ(c.size(), 3u);
  EXPECT_EQ(report.points_dropped_nonfinite, 1u);
  EXPECT_EQ(report.warnings.size(), 1u);
  // A binary PCD cut short.
  const std::string bin = dir.file("b.pcd");
  writePointCloud(bin, sampleCloud(100, false));
  auto bytes = test::readBytes(bin);
  // PCL pads binary PCD files to whole pages: cut inside the 2400 bytes of point data.
  bytes.resize(1200);
  const std::string cut = dir.file("cut.pcd");
  test::writeBytes(cut, bytes);
  try {
    readPointCloud(cut);
    ADD_FAILURE() << "truncated PCD accepted";
  } catch (const IoError& e) {
    EXPECT_EQ(e.byteOffset(), 1200);
    EXPECT_NE(std::string(e.what()).find("declares 100 points of 24 bytes"), std::string::npos) << e.what();
  }
  // A binary PLY cut short.
  writePointCloud(dir.file("b.ply"), sampleCloud(100, false));
  bytes = test::readBytes(dir.file("b.ply"));
  bytes.resize(bytes.size() - 10);
  test::writeBytes(dir.file("cut.ply"), bytes);
  EXPECT_THROW(readPointCloud(dir.file("cut.ply")), IoError);
  // Garbage after a ply magic.
  const std::string ply = dir.file("g.ply");
  writeText(ply, "ply\nformat binary_little_endian 1.0\nelement vertex 1000\nproperty float x\nend_header\n\x01\x02");
  EXPECT_THROW(readPointCloud(ply), IoError);
}

TEST(Detect, ContentWinsOverTheExtension) {
  TempDir dir;
  const std::string las_named_xyz = dir.file("looks.xyz");
  test::LasFixture f;
  f.points = test::randomPoints(3, 1);
  test::writeBytes(las_named_xyz, f.bytes());
  EXPECT_EQ(detectFormat(las_named_xyz), CloudFormat::Las);
  EXPECT_EQ(readPointCloud(las_named_xyz).size(), 3u);
  const std::string text_named_las = dir.file("text.las");
  writeText(text_named_las, "1 2 3\n");
  EXPECT_EQ(detectFormat(text_named_las), CloudFormat::Xyz);
  const std::string empty_las = dir.file("empty.las");
  writeText(empty_las, "");
  EXPECT_EQ(detectFormat(empty_las), CloudFormat::Las);  // extension breaks the tie
  EXPECT_THROW(readPointCloud(empty_las), IoError);
  const std::string binary = dir.file("blob.bin");
  test::writeBytes(binary, {0x00, 0x01, 0x02, 0xFF});
  EXPECT_EQ(detectFormat(binary), CloudFormat::Unknown);
  EXPECT_THROW(readPointCloud(binary), IoError);
  EXPECT_THROW(readPointCloud(dir.file("missing.las")), IoError);
  EXPECT_THROW(writePointCloud(dir.file("x.unknown"), sampleCloud(3, false)), InvalidArgument);
  EXPECT_THROW(writePointCloud(dir.file("x.las"), PointCloud()), InvalidArgument);
}

}  // namespace
}  // namespace sylva::io
