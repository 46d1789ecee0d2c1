#include <gtest/gtest.h>

#include <filesystem>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <algorithm>
#include <vector>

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
  EXPECT_EQ(header,
            "id,x,y,z,dbh_m,height_m,score,source,grasp_diameter_m,breast_height_x,breast_height_y,stem_top_m,class");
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

// A part of the stand (blocks of the detector's tiles, each from the points of its cores plus
// the overlap) detected separately and resolved together gives detect()'s trees: what a
// regional job relies on.
TEST(StandDetector, BlocksOfTilesResolvedTogetherEqualTheWholeDetection) {
  SynScene s = grid();
  PointCloud cloud = makeScene(s);
  cloud.setOrigin(Eigen::Vector3d(600000, 5200000, 400));
  StandDetectorConfig cfg;
  cfg.tile_size_m = 4.0;
  cfg.tile_anchor_xy_m = {600000.0, 5200000.0};
  const StandDetector det(cfg);
  const StandDetectionResult whole = det.detect(cloud);
  ASSERT_EQ(whole.trees.size(), s.stems.size());
  Eigen::Vector3d mn, mx;
  cloud.bounds(mn, mx);
  const StandTileGrid g = det.tileGrid(mn.head<2>(), mx.head<2>(), cloud.origin());
  EXPECT_EQ(g.min, Eigen::Vector2d::Zero());  // anchored on the origin, not on the points' corner
  ASSERT_GE(g.nx, 4);
  ASSERT_GE(g.ny, 4);
  std::vector<StandTileCandidate> cands;
  for (int r0 = 0; r0 < g.ny; r0 += 3)
    for (int c0 = 0; c0 < g.nx; c0 += 2) {
      const int c1 = std::min(g.nx, c0 + 2), r1 = std::min(g.ny, r0 + 3);
      // Only the block's points plus the overlap.
      std::vector<Eigen::Index> keep;
      for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(cloud.size()); ++i) {
        const double x = cloud.xyz()(i, 0), y = cloud.xyz()(i, 1);
        if (x >= c0 * 4.0 - 1.6 && x <= c1 * 4.0 + 1.6 && y >= r0 * 4.0 - 1.6 && y <= r1 * 4.0 + 1.6) keep.push_back(i);
      }
      PointMatrix part(static_cast<Eigen::Index>(keep.size()), 3);
      for (std::size_t k = 0; k < keep.size(); ++k) part.row(static_cast<Eigen::Index>(k)) = cloud.xyz().row(keep[k]);
      PointCloud block(std::move(part));
      block.setOrigin(cloud.origin());
      auto c = det.detectTiles(block, g, c0, c1, r0, r1, 1);
      cands.insert(cands.begin(), c.begin(), c.end());  // blocks in reverse order: the order does not matter
    }
  const auto trees = resolveStandBorders(cands, cfg.detector.merge_distance_m);
  ASSERT_EQ(trees.size(), whole.trees.size());
  for (std::size_t i = 0; i < trees.size(); ++i) {
    EXPECT_EQ(trees[i].position, whole.trees[i].position) << i;
    EXPECT_EQ(trees[i].dbh_m, whole.trees[i].dbh_m) << i;
  }
  EXPECT_THROW(det.detectTiles(cloud, g, 0, g.nx + 1, 0, 1), InvalidArgument);
  StandTileGrid other = g;
  other.size = 5.0;
  EXPECT_THROW(det.detectTiles(cloud, other, 0, 1, 0, 1), InvalidArgument);
  StandDetectorConfig bad;
  bad.tile_anchor_xy_m = {1.0};
  EXPECT_THROW(StandDetector{bad}, InvalidArgument);
}

TEST(StandDetector, RealPinePlotTreeLSAgainstItsLabelledStems) {
  const std::string dir = std::string(SYLVA_REAL_DATA_DIR);
  const std::string path = dir + "/treels_pine_plot.las", ref = dir + "/reference/treels_pine_plot_stems.csv";
  if (!std::filesystem::exists(path) || !std::filesystem::exists(ref)) GTEST_SKIP() << "real data not present: " << path;
  StandDetectionResult r = StandDetector().detectFile(path);
  for (auto& t : r.trees) t.breast_height_xy += r.origin.head<2>();
  // Hand-labelled stems (id,x,y,dbh_m,...,confidence,notes): certain and probable count.
  std::ifstream f(ref);
  std::string line;
  std::getline(f, line);
  std::vector<Eigen::Vector2d> xy;
  std::vector<double> dbh;
  while (std::getline(f, line)) {
    std::stringstream ss(line);
    std::string id, x, y, d, cov, pts, conf;
    std::getline(ss, id, ',');
    std::getline(ss, x, ',');
    std::getline(ss, y, ',');
    std::getline(ss, d, ',');
    std::getline(ss, cov, ',');
    std::getline(ss, pts, ',');
    std::getline(ss, conf, ',');
    if (conf == "doubtful") continue;
    xy.emplace_back(std::stod(x), std::stod(y));
    dbh.push_back(std::stod(d));
  }
  ASSERT_EQ(xy.size(), 16u);
  const StandScore s = scoreStand(r.trees, xy, dbh);
  std::printf("treels_pine_plot: %zu trees, TP %d FP %d FN %d, DBH RMSE %.3f m, %.2f s\n", r.trees.size(), s.tp, s.fp,
              s.fn, s.dbh_rmse_m, r.time_s);
  EXPECT_GE(s.recall(), 0.9);
  EXPECT_GE(s.precision(), 0.95);
  EXPECT_LE(s.dbh_rmse_m, 0.03);
}

TEST(StandDetector, UniformlySampledSparseStand) {
  // 40 points per m^2 of every surface (a mesh-sampling generator, no occlusion): a 10 cm
  // slice of a 0.15 m stem holds about 2 points, a 0.6 m slab about 11. The fine slices alone
  // (the detector without coarse slabs) find almost nothing; the coarse slabs find the stems.
  UniformStandOptions o;
  o.size_m = 24.0;
  o.points_per_m2 = 40.0;
  o.seed = 7;
  const UniformStand st = makeUniformStand(30, o);
  const StandScore s = scoreStand(StandDetector().detect(st.cloud).trees, st);
  std::printf("uniform 40 /m^2: TP %d FP %d FN %d, DBH RMSE %.3f m\n", s.tp, s.fp, s.fn, s.dbh_rmse_m);
  EXPECT_GE(s.recall(), 0.9);
  EXPECT_EQ(s.fp, 0);
  EXPECT_LE(s.dbh_rmse_m, 0.03);
  StandDetectorConfig fine_only;
  fine_only.detector.coarse_slice_thicknesses_m.clear();
  const StandScore f = scoreStand(StandDetector(fine_only).detect(st.cloud).trees, st);
  EXPECT_LT(f.recall(), 0.5) << "the fine slices alone found " << f.tp;
}

TEST(StandDetector, SteepGroundAndLeaningStems) {
  // A 35 % slope (and waves), stems leaning up to 15 deg, dense bark: every stem, the DBH of
  // the section perpendicular to the axis.
  UniformStandOptions o;
  o.size_m = 20.0;
  o.points_per_m2 = 300.0;
  o.slope = 0.35;
  o.seed = 11;
  const UniformStand st = makeUniformStand(16, o, 15.0);
  const StandScore s = scoreStand(StandDetector().detect(st.cloud).trees, st);
  std::printf("steep, leaning: TP %d FP %d FN %d, DBH RMSE %.4f m\n", s.tp, s.fp, s.fn, s.dbh_rmse_m);
  EXPECT_EQ(s.fn, 0);
  EXPECT_EQ(s.fp, 0);
  EXPECT_LE(s.dbh_rmse_m, 0.01);
}

TEST(StandDetector, HeightsAboveGroundWithoutGroundPoints) {
  // z is height above ground and the ground returns were removed (a common export): the
  // lowest returns of a column are stem bases and crowns, which a ground grid takes for
  // ground; with z_is_height_above_ground the ground is z = 0.
  UniformStandOptions o;
  o.size_m = 20.0;
  o.points_per_m2 = 150.0;
  o.flat_ground = true;
  o.crown_base_m = 3.0;
  o.seed = 5;
  UniformStand st = makeUniformStand(14, o);
  const PointMatrix& all = st.cloud.xyz();
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < all.rows(); ++i)
    if (all(i, 2) > 0.1) keep.push_back(i);
  // Stored coordinates relative to an origin whose z is not 0: z = 0 of the source is the ground.
  const Eigen::Vector3d origin(500.0, 200.0, 30.0);
  PointMatrix m(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t k = 0; k < keep.size(); ++k) m.row(static_cast<Eigen::Index>(k)) = all.row(keep[k]) - origin.transpose();
  PointCloud cloud(std::move(m));
  cloud.setOrigin(origin);
  StandDetectorConfig cfg;
  cfg.z_is_height_above_ground = true;
  StandDetectionResult r = StandDetector(cfg).detect(cloud);
  for (auto& t : r.trees) t.breast_height_xy += r.origin.head<2>();
  const StandScore s = scoreStand(r.trees, st);
  std::printf("normalised, no ground: TP %d FP %d FN %d, DBH RMSE %.4f m\n", s.tp, s.fp, s.fn, s.dbh_rmse_m);
  EXPECT_GE(s.recall(), 0.9);
  EXPECT_EQ(s.fp, 0);
  EXPECT_LE(s.dbh_rmse_m, 0.015);
}

// spanner_mls_sparse.las (817 k points) takes ~10-20 s here: it is run by `sylva detect` for
// docs/benchmarks.md (perception), not in the unit tests.

// The tile grid and the tiles' ground cells lie on the source frame's lattice: a stand's trees
// do not depend on where its file's bounding box starts (here: the same stand with a strip of
// ground 0.2-2.7 m beyond its west edge, so that the box starts 2.6 m further west, off the
// lattice of 8 m tiles and 1 m ground cells).
TEST(StandDetector, TreesDoNotDependOnWhereTheBoundingBoxStarts) {
  SynScene s = grid();
  const PointCloud cloud = makeScene(s);
  std::vector<Eigen::RowVector3d> strip;
  for (double x = -2.7; x < -0.2; x += 0.05)
    for (double y = 0.0; y <= 16.0; y += 0.05) strip.emplace_back(x, y, groundZ(s, x));
  PointMatrix wider(static_cast<Eigen::Index>(cloud.size() + strip.size()), 3);
  wider.topRows(static_cast<Eigen::Index>(cloud.size())) = cloud.xyz();
  for (std::size_t i = 0; i < strip.size(); ++i) wider.row(static_cast<Eigen::Index>(cloud.size() + i)) = strip[i];
  for (const Eigen::Vector3d origin : {Eigen::Vector3d(600000, 5200000, 400), Eigen::Vector3d(600003.37, 5200001.61, 0)}) {
    SCOPED_TRACE("origin " + std::to_string(origin.x()) + ", " + std::to_string(origin.y()));
    PointCloud a = cloud, b{PointMatrix(wider)};
    a.setOrigin(origin);
    b.setOrigin(origin);
    StandDetectorConfig cfg;
    cfg.tile_size_m = 8.0;
    const StandDetector det(cfg);
    Eigen::Vector3d mn, mx;
    b.bounds(mn, mx);
    const StandTileGrid g = det.tileGrid(mn.head<2>(), mx.head<2>(), origin);
    // Borders at multiples of 8 m in source coordinates, whatever the stored frame.
    EXPECT_NEAR(std::remainder(g.min.x() + origin.x(), 8.0), 0.0, 1e-6);
    EXPECT_NEAR(std::remainder(g.min.y() + origin.y(), 8.0), 0.0, 1e-6);
    const StandDetectionResult ra = det.detect(a), rb = det.detect(b);
    ASSERT_EQ(ra.trees.size(), s.stems.size());
    int compared = 0;
    for (const auto& t : ra.trees) {
      if (t.position.x() < 3.0) continue;  // next to the added strip: its ground cells change
      const TreeDetection* same = nullptr;
      for (const auto& u : rb.trees)
        if ((u.position - t.position).norm() < 1e-9) same = &u;
      ASSERT_NE(same, nullptr) << t.position.transpose();
      EXPECT_EQ(same->dbh_m, t.dbh_m);
      EXPECT_EQ(same->height_m, t.height_m);
      ++compared;
    }
    EXPECT_GE(compared, 20);
  }
}
