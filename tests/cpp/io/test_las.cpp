// LAS reader and writer: every version and point format from hand-built bytes, header
// errors with their byte offsets, origin handling, the writer round trip, real files.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "las_fixture.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace sylva::io {
namespace {

using test::FixturePoint;
using test::LasFixture;
using test::TempDir;

std::string realFile(const char* name) { return std::string(SYLVA_REAL_DATA_DIR) + "/" + name; }
bool exists(const std::string& p) { return static_cast<bool>(std::ifstream(p)); }

void expectIoError(const std::string& path, std::int64_t offset, const std::string& needle) {
  try {
    readPointCloud(path);
    ADD_FAILURE() << "no error for " << needle;
  } catch (const IoError& e) {
    EXPECT_EQ(e.byteOffset(), offset) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(Las, EveryVersionAndPointFormatDecodes) {
  TempDir dir;
  for (int format = 0; format <= 10; ++format) {
    for (int minor : {0, 1, 2, 3, 4}) {
      if (format >= 6 && minor < 4) continue;
      if (format >= 4 && minor < 3) continue;
      for (int extra : {0, 5}) {
        LasFixture f;
        f.minor = minor;
        f.format = format;
        f.extra_bytes = extra;
        f.scale[0] = 0.001;
        f.scale[2] = 0.0025;
        f.offset[0] = 500000.0;
        f.offset[1] = 5200000.0;
        f.offset[2] = 300.0;
        f.points = test::randomPoints(57, static_cast<unsigned>(format * 10 + minor), format >= 6 ? 255 : 31,
                                      format >= 6 ? 15 : 7);
        f.write_legacy_count_in_14 = format < 6;
        const std::string path = dir.file("f" + std::to_string(format) + "_" + std::to_string(minor) + ".las");
        test::writeBytes(path, f.bytes());
        ReadReport report;
        const PointCloud c = readPointCloud(path, {}, &report);
        SCOPED_TRACE("format " + std::to_string(format) + " LAS 1." + std::to_string(minor) + " extra " +
                     std::to_string(extra));
        ASSERT_EQ(c.size(), f.points.size());
        EXPECT_TRUE(report.warnings.empty()) << report.warnings.front();
        EXPECT_EQ(report.points_in_header, 57u);
        const bool gps = format == 1 || format >= 3;
        EXPECT_EQ(c.hasTimestamp(), gps);
        // Origin: header min corner floored to whole metres.
        for (int a = 0; a < 3; ++a) EXPECT_EQ(c.origin()[a], std::floor(c.origin()[a]));
        for (std::size_t i = 0; i < c.size(); ++i) {
          const FixturePoint& p = f.points[i];
          const double expect[3] = {p.X * f.scale[0] + f.offset[0], p.Y * f.scale[1] + f.offset[1],
                                    p.Z * f.scale[2] + f.offset[2]};
          for (int a = 0; a < 3; ++a) {
            ASSERT_NEAR(c.xyz()(static_cast<Eigen::Index>(i), a) + c.origin()[a], expect[a], 1e-7);
          }
          ASSERT_EQ(c.intensity[i], static_cast<float>(p.intensity));
          ASSERT_EQ(c.classification[i], p.classification);
          ASSERT_EQ(c.return_number[i], p.return_number);
          if (gps) {
            ASSERT_EQ(c.timestamp[i], p.gps_time);
          }
        }
      }
    }
  }
}

TEST(Las, Las14CountsAndWktFromVlrOrEvlr) {
  TempDir dir;
  LasFixture f;
  f.minor = 4;
  f.format = 6;
  f.write_legacy_count_in_14 = false;  // formats 6-10 keep the legacy count 0
  f.points = test::randomPoints(10, 3, 255, 15);
  f.evlr_wkt = "PROJCS[\"ETRS89 / UTM zone 32N\"]";
  const std::string path = dir.file("evlr.las");
  test::writeBytes(path, f.bytes());
  auto reader = PointCloudReader::open(path);
  EXPECT_EQ(reader->info().point_count, 10u);
  EXPECT_EQ(reader->info().crs_wkt, f.evlr_wkt);
  EXPECT_EQ(reader->info().las_version_minor, 4);
  EXPECT_EQ(reader->info().las_point_format, 6);
  EXPECT_TRUE(reader->report().warnings.empty());

  f.minor = 2;
  f.format = 1;
  f.evlr_wkt.clear();
  f.wkt = "GEOGCS[\"WGS 84\"]";
  f.extra_vlr_bytes = 33;
  test::writeBytes(path, f.bytes());
  EXPECT_EQ(PointCloudReader::open(path)->info().crs_wkt, f.wkt);
}

TEST(Las, HeaderErrorsNameTheByteOffset) {
  TempDir dir;
  LasFixture f;
  f.points = test::randomPoints(5, 1);
  const auto good = f.bytes();
  const std::string path = dir.file("bad.las");
  auto variant = [&](std::size_t at, std::vector<std::uint8_t> patch) {
    auto b = good;
    std::copy(patch.begin(), patch.end(), b.begin() + static_cast<long>(at));
    test::writeBytes(path, b);
  };
  variant(0, {'L', 'A', 'S', 'X'});
  expectIoError(path, 0, "wrong magic");
  variant(104, {11});
  expectIoError(path, 104, "unknown point data format 11");
  variant(104, {0x81});
  expectIoError(path, 104, "LAZ");
  variant(24, {2, 0});
  expectIoError(path, 24, "unsupported LAS version 2.0");
  variant(94, {200, 0});
  expectIoError(path, 94, "header size 200");
  variant(105, {10, 0});
  expectIoError(path, 105, "point record length 10");
  variant(131, {0, 0, 0, 0, 0, 0, 0, 0});
  expectIoError(path, 131, "scale factor of x");
  variant(96, {100, 0, 0, 0});
  expectIoError(path, 96, "offset to point data 100");
  // Header claims more points than the file holds.
  variant(107, {6, 0, 0, 0});
  expectIoError(path, static_cast<std::int64_t>(good.size()), "claims 6 points");
  // Truncated inside the records: the offset is where the data ends.
  test::writeBytes(path, std::vector<std::uint8_t>(good.begin(), good.end() - 3));
  expectIoError(path, static_cast<std::int64_t>(good.size() - 3), "after 4 complete points");
  test::writeBytes(path, std::vector<std::uint8_t>(good.begin(), good.begin() + 100));
  expectIoError(path, 100, "truncated LAS header");
}

TEST(Las, EmptyCloudIsAnErrorForReadButNotForStreaming) {
  TempDir dir;
  LasFixture f;
  const std::string path = dir.file("empty.las");
  test::writeBytes(path, f.bytes());
  auto reader = PointCloudReader::open(path);
  EXPECT_EQ(reader->info().point_count, 0u);
  PointCloud chunk;
  EXPECT_EQ(reader->readChunk(chunk, 100), 0u);
  expectIoError(path, IoError::kNoOffset, "empty cloud");
}

TEST(Las, TrailingBytesAndStaleBoundsAreCountedWarnings) {
  TempDir dir;
  LasFixture f;
  f.points = test::randomPoints(8, 2);
  auto b = f.bytes();
  // Shrink the header max x so points lie outside it, and append junk.
  double stale_max = -1e6;
  std::memcpy(b.data() + 179, &stale_max, 8);
  b.insert(b.end(), 13, 0x55);
  const std::string path = dir.file("warn.las");
  test::writeBytes(path, b);
  ReadReport report;
  // Bounds now have min > max for x: unusable, the origin falls back to the offset.
  const PointCloud c = readPointCloud(path, {}, &report);
  EXPECT_EQ(c.size(), 8u);
  ASSERT_EQ(report.warnings.size(), 2u);
  EXPECT_NE(report.warnings[0].find("13 bytes after"), std::string::npos) << report.warnings[0];
  EXPECT_NE(report.warnings[1].find("header bounds are not usable"), std::string::npos) << report.warnings[1];
  EXPECT_EQ(c.origin(), Eigen::Vector3d::Zero());
}

TEST(Las, WriterRoundTripsExactlyAtTheScaleAndKeepsTheOrigin) {
  TempDir dir;
  PointCloud cloud;
  const std::size_t n = 1000;
  cloud.xyz().resize(static_cast<Eigen::Index>(n), 3);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-50, 50);
  for (std::size_t i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) {
      // Values on the 1 mm grid survive exactly.
      cloud.xyz()(static_cast<Eigen::Index>(i), a) = std::round(u(rng) * 1000.0) / 1000.0;
    }
    cloud.intensity.push_back(static_cast<float>(i % 4000));
    cloud.classification.push_back(static_cast<std::uint8_t>(i % 20));
    cloud.return_number.push_back(static_cast<std::uint8_t>(1 + i % 3));
    cloud.timestamp.push_back(1000.0 + 0.001 * static_cast<double>(i));
  }
  cloud.setOrigin({612345.0, 5234567.0, 410.0});
  WriteOptions wo;
  wo.crs_wkt = "PROJCS[\"x\"]";
  const std::string path = dir.file("rt.las");
  writePointCloud(path, cloud, wo);
  ReadOptions ro;
  ReadReport report;
  const PointCloud back = readPointCloud(path, ro, &report);
  ASSERT_EQ(back.size(), n);
  EXPECT_TRUE(report.warnings.empty());
  auto reader = PointCloudReader::open(path);
  EXPECT_EQ(reader->info().las_point_format, 1);
  EXPECT_EQ(reader->info().las_version_minor, 2);
  EXPECT_EQ(reader->info().crs_wkt, wo.crs_wkt);
  EXPECT_EQ(reader->info().las_offset, cloud.origin());
  for (std::size_t i = 0; i < n; ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    for (int a = 0; a < 3; ++a) {
      ASSERT_NEAR(back.xyz()(r, a) + back.origin()[a], cloud.xyz()(r, a) + cloud.origin()[a], 1e-9);
    }
    ASSERT_EQ(back.intensity[i], cloud.intensity[i]);
    ASSERT_EQ(back.classification[i], cloud.classification[i]);
    ASSERT_EQ(back.return_number[i], cloud.return_number[i]);
    ASSERT_EQ(back.timestamp[i], cloud.timestamp[i]);
  }
  // Header bounds are those of the points.
  Eigen::Vector3d lo, hi;
  cloud.bounds(lo, hi);
  EXPECT_NEAR(reader->info().min.x(), lo.x() + cloud.origin().x(), 1e-6);
  EXPECT_NEAR(reader->info().max.z(), hi.z() + cloud.origin().z(), 1e-6);

  // Classification > 31 needs format 6 (LAS 1.4), chosen automatically.
  cloud.classification[5] = 64;
  writePointCloud(path, cloud);
  auto r6 = PointCloudReader::open(path);
  EXPECT_EQ(r6->info().las_point_format, 6);
  EXPECT_EQ(r6->info().las_version_minor, 4);
  EXPECT_EQ(readPointCloud(path).classification[5], 64);
  // ... and an explicit legacy format refuses it.
  wo.las_point_format = 1;
  EXPECT_THROW(writePointCloud(path, cloud, wo), InvalidArgument);
}

TEST(Las, StreamingWriterAndReaderAgreeWithWholeFileRead) {
  TempDir dir;
  const std::string path = dir.file("stream.las");
  LasWriter writer;
  WriteOptions wo;
  wo.las_point_format = 0;
  writer.open(path, wo, Eigen::Vector3d(1000, 2000, 0));
  for (int k = 0; k < 5; ++k) {
    PointCloud chunk(PointMatrix::Constant(100 + k, 3, 0.5 * k));
    chunk.setOrigin(Eigen::Vector3d(1000 + k, 2000, 10));  // reconciled with the writer's origin
    writer.write(chunk);
  }
  EXPECT_EQ(writer.pointsWritten(), 510u);
  writer.close();
  const PointCloud all = readPointCloud(path);
  ASSERT_EQ(all.size(), 510u);
  EXPECT_FALSE(all.hasTimestamp());  // format 0 has no GPS time
  EXPECT_NEAR(all.xyz()(0, 0) + all.origin()[0], 1000.0, 1e-9);
  EXPECT_NEAR(all.xyz()(509, 0) + all.origin()[0], 1004.0 + 2.0, 1e-9);
  EXPECT_NEAR(all.xyz()(509, 2) + all.origin()[2], 12.0, 1e-9);
  ReadOptions ro;
  ro.read_attributes = false;
  auto reader = PointCloudReader::open(path, ro);
  PointCloud chunk, joined;
  joined.setOrigin(reader->info().origin);
  std::size_t chunks = 0;
  while (reader->readChunk(chunk, 64) > 0) {
    EXPECT_FALSE(chunk.hasIntensity());
    joined.append(chunk);
    ++chunks;
  }
  EXPECT_EQ(chunks, 8u);
  EXPECT_EQ(reader->report().points_read, 510u);
  ASSERT_EQ(joined.size(), all.size());
  EXPECT_EQ((joined.xyz() - all.xyz()).cwiseAbs().maxCoeff(), 0.0);
}

TEST(Las, RecentreFalseKeepsAbsoluteCoordinates) {
  const std::string path = realFile("lidr_topography.las");
  if (!exists(path)) GTEST_SKIP() << "real data absent: " << path;
  ReadOptions ro;
  ro.recentre = false;
  const PointCloud abs = readPointCloud(path, ro);
  EXPECT_EQ(abs.origin(), Eigen::Vector3d::Zero());
  const PointCloud rel = readPointCloud(path);
  ASSERT_EQ(abs.size(), rel.size());
  EXPECT_EQ(rel.origin(), Eigen::Vector3d(273357.0, 5274357.0, 788.0));
  // Re-centred coordinates are small and agree with the absolute ones to far below a centimetre.
  EXPECT_LT(rel.xyz().cwiseAbs().maxCoeff(), 300.0);
  double worst = 0;
  for (Eigen::Index i = 0; i < abs.xyz().rows(); ++i) {
    worst = std::max(worst, (abs.xyz().row(i) - rel.xyz().row(i) - rel.origin().transpose()).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 1e-6);
}

TEST(Las, RealFilesReadWithTheirDocumentedFacts) {
  const std::string topo = realFile("lidr_topography.las");
  if (!exists(topo)) GTEST_SKIP() << "real data absent: " << topo;
  // Independent check against the raw integers at centimetre precision and better.
  const auto bytes = test::readBytes(topo);
  ReadReport report;
  const PointCloud c = readPointCloud(topo, {}, &report);
  EXPECT_EQ(c.size(), 73403u);
  EXPECT_TRUE(report.warnings.empty()) << report.warnings.front();
  std::uint32_t data_offset;
  std::memcpy(&data_offset, bytes.data() + 96, 4);
  for (std::size_t i : {std::size_t{0}, std::size_t{12345}, std::size_t{73402}}) {
    std::int32_t X;
    std::memcpy(&X, bytes.data() + data_offset + 28 * i, 4);
    const double x = X * 0.00025 + 270000.0;
    EXPECT_NEAR(c.xyz()(static_cast<Eigen::Index>(i), 0) + c.origin().x(), x, 1e-6);
    // In float after re-centring, still sub-centimetre.
    EXPECT_NEAR(static_cast<double>(static_cast<float>(c.xyz()(static_cast<Eigen::Index>(i), 0))) + c.origin().x(), x,
                1e-4);
  }
  EXPECT_EQ(std::count(c.classification.begin(), c.classification.end(), 2), 8159);
  EXPECT_EQ(*std::max_element(c.return_number.begin(), c.return_number.end()), 6);
  EXPECT_TRUE(c.hasTimestamp());

  struct Fact {
    const char* name;
    std::size_t points;
    int version_minor, format, extra;
  };
  for (const Fact& f : {Fact{"treels_pine_plot.las", 114024, 2, 0, 0}, Fact{"lidr_dbh_slice.las", 1369, 4, 1, 28},
                        Fact{"spanner_mls_sparse.las", 816998, 2, 3, 0}}) {
    const std::string p = realFile(f.name);
    auto reader = PointCloudReader::open(p);
    EXPECT_EQ(reader->info().point_count, f.points) << f.name;
    EXPECT_EQ(reader->info().las_version_minor, f.version_minor) << f.name;
    EXPECT_EQ(reader->info().las_point_format, f.format) << f.name;
    EXPECT_EQ(reader->info().las_extra_bytes, f.extra) << f.name;
    EXPECT_EQ(detectFormat(p), CloudFormat::Las);
  }
  const PointCloud sp = readPointCloud(realFile("spanner_mls_sparse.las"));
  EXPECT_EQ(std::count(sp.classification.begin(), sp.classification.end(), 2), 14544);
}

TEST(Las, ReadOptionsAreAConfig) {
  ReadOptions o;
  o.chunk_points = 0;
  EXPECT_THROW(o.validate(), InvalidArgument);
  const ReadOptions y = configFromYaml<ReadOptions>("recentre: false\nchunk_points: 1000\n");
  EXPECT_FALSE(y.recentre);
  EXPECT_EQ(y.chunk_points, 1000u);
  WriteOptions w;
  w.las_point_format = 11;
  EXPECT_THROW(w.validate(), InvalidArgument);
}

}  // namespace
}  // namespace sylva::io
