#include <gtest/gtest.h>

#include <filesystem>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "sylva/core/error.hpp"
#include "sylva/io/point_cloud_io.hpp"
#include "sylva/perception/stand_detector.hpp"
#include "synthetic_forest.hpp"

using namespace sylva;
using namespace sylva::perception;
using namespace sylva::perception::test;

namespace {
SynScene grid() {
  SynScene s;
  s.extent = Eigen::Vector2d(16, 16);
  s.slope = 0.05;
  s.spacing_m = 0.03;
  // Stems on a 3 m grid: several sit exactly on or next to the 8 m tile borders.
  for (double x = 1.0; x < 16; x += 3.5)
    for (double y = 1.0; y < 16; y += 3.5) s.stems.push_back({{x + 0.1 * y, y}, 0.1 + 0.01 * x});
  s.stems.push_back({{8.0, 8.0}, 0.15});
  s.stems.push_back({{7.95, 12.0}, 0.15});
  return s;
}
}  // namespace

TEST(StandDetector, TilesReportEachTreeOnce) {
  SynScene s = grid();
  PointCloud cloud = makeScene(s);
  cloud.setOrigin(Eigen::Vector3d(600000, 5200000, 400));
  StandDetectorConfig cfg;
  cfg.tile_size_m = 8.0;
  StandDetectionResult r = StandDetector(cfg).detect(cloud);
  EXPECT_GE(r.tiles, 4);  // 16 m stand (stems lean out a little) in 8 m tiles
  EXPECT_EQ(r.trees.size(), s.stems.size());
  for (const auto& st : s.stems) {
    int n = 0;
    for (const auto& t : r.trees)
      if ((t.position.head<2>() - st.xy).norm() < 0.05) ++n;
    EXPECT_EQ(n, 1) << st.xy.transpose();
  }
  // Same trees with one big tile.
  cfg.tile_size_m = 40.0;
  EXPECT_EQ(StandDetector(cfg).detect(cloud).trees.size(), r.trees.size());

  const auto dir = std::filesystem::temp_directory_path() / "sylva_perception_stand";
  std::filesystem::create_directories(dir);
  writeTreesCsv((dir / "t.csv").string(), r.trees, r.origin);
  writeTreesGeoJson((dir / "t.geojson").string(), r.trees, r.origin, "LOCAL_CS[\"x\"]");
  std::ifstream f(dir / "t.csv");
  std::string header, line;
  std::getline(f, header);
  EXPECT_EQ(header, "id,x,y,z,dbh_m,height_m,score,source,grasp_diameter_m");
  std::getline(f, line);
  EXPECT_NE(line.find(",6000"), std::string::npos);  // absolute x = origin + stored
  EXPECT_THROW(writeTreesCsv("/nonexistent_dir/x.csv", r.trees), IoError);
}

TEST(StandDetector, StreamsFileInStrips) {
  SynScene s = grid();
  PointCloud cloud = makeScene(s);
  const auto path = (std::filesystem::temp_directory_path() / "sylva_perception_stand.las").string();
  io::writePointCloud(path, cloud);
  StandDetectorConfig cfg;
  cfg.tile_size_m = 4.0;
  cfg.max_points_in_memory = cloud.size() / 3;
  StandDetectionResult streamed = StandDetector(cfg).detectFile(path);
  EXPECT_GT(streamed.strips, 1);
  cfg.max_points_in_memory = cloud.size() * 2;
  StandDetectionResult whole = StandDetector(cfg).detectFile(path);
  EXPECT_EQ(whole.strips, 1);
  ASSERT_EQ(streamed.trees.size(), whole.trees.size());
  EXPECT_EQ(whole.trees.size(), s.stems.size());
  EXPECT_THROW(StandDetector(cfg).detectFile("/nonexistent.las"), IoError);
  StandDetectorConfig bad;
  bad.tile_overlap_m = 50;
  EXPECT_THROW(StandDetector{bad}, InvalidArgument);
}

TEST(StandDetector, RealPinePlotTreeLS) {
  const std::string path = std::string(SYLVA_REAL_DATA_DIR) + "/treels_pine_plot.las";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "real data not present: " << path;
  StandDetectionResult r = StandDetector().detectFile(path);
  int with_dbh = 0;
  for (const auto& t : r.trees) {
    if (std::isfinite(t.dbh_m)) ++with_dbh;
    std::printf("treels tree %.2f %.2f z %.2f dbh %.3f h %.1f score %.2f %s\n", t.position.x() + r.origin.x(),
                t.position.y() + r.origin.y(), t.position.z() + r.origin.z(), t.dbh_m, t.height_m, t.score,
                detectionSourceName(t.source));
  }
  std::printf("treels_pine_plot: %zu trees, %d with DBH, %.2f s\n", r.trees.size(), with_dbh, r.time_s);
  // About 13 stems are visible at breast height (data README).
  EXPECT_GE(r.trees.size(), 10u);
  EXPECT_LE(r.trees.size(), 16u);
  EXPECT_GE(with_dbh, 8);
}

// spanner_mls_sparse.las (817 k points) takes ~10-20 s here: it is run by `sylva detect` for
// docs/benchmarks.md (perception), not in the unit tests.
