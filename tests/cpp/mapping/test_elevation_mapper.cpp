// Tests of ElevationMapper on synthetic clouds with known ground.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/io/point_cloud_io.hpp"
#include "sylva/mapping/elevation_mapper.hpp"

using namespace sylva;
using namespace sylva::mapping;

namespace {

/// Builds clouds point by point.
struct CloudBuilder {
  std::vector<Eigen::Vector3d> pts;
  std::mt19937 rng{42};
  std::normal_distribution<double> noise{0.0, 0.01};
  std::uniform_real_distribution<double> uni{0.0, 1.0};

  /// Ground z = g(x, y) + noise over a rectangle, `density` points per m^2, skipping `hole`.
  void ground(double x0, double y0, double x1, double y1, double density, const std::function<double(double, double)>& g,
              const std::function<bool(double, double)>& hole = {}) {
    const auto n = static_cast<int>((x1 - x0) * (y1 - y0) * density);
    for (int i = 0; i < n; ++i) {
      const double x = x0 + (x1 - x0) * uni(rng), y = y0 + (y1 - y0) * uni(rng);
      if (hole && hole(x, y)) continue;
      pts.emplace_back(x, y, g(x, y) + noise(rng));
    }
  }
  /// Vertical cylinder surface (a trunk), `per_m2` points per m^2 of bark.
  void trunk(double cx, double cy, double r, double z0, double z1, double per_m2) {
    const auto n = static_cast<int>(2.0 * M_PI * r * (z1 - z0) * per_m2);
    for (int i = 0; i < n; ++i) {
      const double a = 2.0 * M_PI * uni(rng), z = z0 + (z1 - z0) * uni(rng);
      const double rr = r + noise(rng);
      pts.emplace_back(cx + rr * std::cos(a), cy + rr * std::sin(a), z);
    }
  }
  /// Points filling an ellipsoid (a bush): centre, horizontal radius, vertical half-height.
  void bush(double cx, double cy, double cz, double r, double h, int n) {
    for (int k = 0; k < n;) {
      const double u = 2 * uni(rng) - 1, v = 2 * uni(rng) - 1, w = 2 * uni(rng) - 1;
      if (u * u + v * v + w * w > 1.0) continue;
      pts.emplace_back(cx + r * u, cy + r * v, cz + h * w);
      ++k;
    }
  }
  /// A horizontal layer (branches, crown bottom) at height z over a rectangle.
  void layer(double x0, double y0, double x1, double y1, double z, double density) {
    ground(x0, y0, x1, y1, density, [z](double, double) { return z; });
  }
  PointCloud cloud(const Eigen::Vector3d& origin = Eigen::Vector3d::Zero()) const {
    PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
    for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
    PointCloud c(std::move(m));
    c.setOrigin(origin);
    return c;
  }
};

float at(const GridMap& m, const std::string& layer, double x, double y) {
  return m.atPosition(layer, Eigen::Vector2d(x, y));
}

double flat(double, double) { return 0.0; }

ElevationMapperConfig defaults() { return ElevationMapperConfig{}; }

}  // namespace

TEST(ElevationMapper, SlopedGroundWithNoiseIsRecovered) {
  CloudBuilder b;
  auto g = [](double x, double y) { return 0.25 * x - 0.1 * y + 0.05 * std::sin(x); };
  b.ground(0, 0, 8, 6, 1500, g);
  ElevationReport rep;
  const GridMap m = ElevationMapper(defaults()).computeMap(b.cloud(), &rep);
  EXPECT_NEAR(m.resolution(), 0.1, 1e-12);
  for (const char* layer : {"elevation", "elevation_raw", "point_count", "min_z", "max_z", "cluster_count",
                            "ground_spread", "ground_repaired"})
    EXPECT_TRUE(m.has(layer)) << layer;
  double se = 0.0;
  int n = 0, repaired = 0;
  for (int iy = 1; iy < m.cellsY() - 1; ++iy)
    for (int ix = 1; ix < m.cellsX() - 1; ++ix) {
      const Eigen::Vector2d p = m.position({ix, iy});
      const float e = m.at("elevation", {ix, iy});
      ASSERT_FALSE(std::isnan(e)) << ix << "," << iy;
      const double d = static_cast<double>(e) - g(p.x(), p.y());
      se += d * d;
      ++n;
      repaired += m.at("ground_repaired", {ix, iy}) > 0.5f;
    }
  EXPECT_LT(std::sqrt(se / n), 0.02);
  EXPECT_EQ(repaired, 0);
  EXPECT_EQ(rep.points_in, b.pts.size());
  EXPECT_EQ(rep.cells, m.cellCount());
  EXPECT_GT(rep.cells_with_data, rep.cells * 9 / 10);
  EXPECT_GT(rep.peak_memory_bytes, 0u);
}

TEST(ElevationMapper, TrunkColumnStaysHigh) {
  CloudBuilder b;
  const double r = 0.25;
  b.ground(0, 0, 6, 6, 1500, flat, [&](double x, double y) { return std::hypot(x - 3.0, y - 3.0) < r; });
  b.trunk(3.0, 3.0, r, 0.0, 8.0, 3000);
  ElevationReport rep;
  const GridMap m = ElevationMapper(defaults()).computeMap(b.cloud(), &rep);
  // Every cell whose centre is inside the stem is an obstacle column (the unseen inside is
  // filled from the bark ring); cells beside the stem stay ground.
  int inside = 0, inside_high = 0, beside = 0, beside_ground = 0;
  for (int iy = 0; iy < m.cellsY(); ++iy)
    for (int ix = 0; ix < m.cellsX(); ++ix) {
      const Eigen::Vector2d p = m.position({ix, iy});
      const double d = std::hypot(p.x() - 3.0, p.y() - 3.0);
      const float e = m.at("elevation", {ix, iy});
      if (d < r - 0.02) {
        ++inside;
        inside_high += e > 1.0f;
      } else if (d > r + 0.08 && d < r + 0.5) {
        ++beside;
        beside_ground += std::fabs(e) < 0.05f;
      }
    }
  EXPECT_GE(inside, 12);
  EXPECT_EQ(inside_high, inside);
  EXPECT_EQ(beside_ground, beside);
  EXPECT_GT(rep.column_cells, 0u);
  EXPECT_GT(rep.hole_filled_cells, 0u);
  // The paper's plain centroid keeps bark cells high too, but leaves the inside unknown.
  ElevationMapperConfig c = defaults();
  c.ground_estimate = "centroid";
  c.fill_column_holes = false;
  const GridMap mc = ElevationMapper(c).computeMap(b.cloud());
  EXPECT_TRUE(std::isnan(at(mc, "elevation", 3.05, 3.05)));
}

TEST(ElevationMapper, FloatingBranchLayerIsRepaired) {
  CloudBuilder b;
  auto hole = [](double x, double y) { return x > 2.5 && x < 3.5 && y > 2.5 && y < 3.5; };
  auto g = [](double x, double) { return 0.1 * x; };
  b.ground(0, 0, 6, 6, 1500, g, hole);
  b.layer(2.5, 2.5, 3.5, 3.5, 2.5, 1500);  // branches/crown only, no ground return under them
  ElevationReport rep;
  const GridMap m = ElevationMapper(defaults()).computeMap(b.cloud(), &rep);
  EXPECT_NEAR(at(m, "elevation_raw", 3.0, 3.0), 2.5, 0.05);
  EXPECT_EQ(at(m, "ground_repaired", 3.0, 3.0), 1.0f);
  EXPECT_NEAR(at(m, "elevation", 3.0, 3.0), g(3.0, 3.0), 0.05);
  EXPECT_NEAR(at(m, "elevation", 2.55, 3.45), g(2.55, 3.45), 0.05);
  EXPECT_EQ(at(m, "ground_repaired", 1.0, 1.0), 0.0f);
  EXPECT_GE(rep.repaired_cells, 90u);
  EXPECT_LE(rep.repaired_cells, 110u);

  ElevationMapperConfig mark = defaults();
  mark.repair = "mark";
  const GridMap mm = ElevationMapper(mark).computeMap(b.cloud());
  EXPECT_TRUE(std::isnan(at(mm, "elevation", 3.0, 3.0)));
  EXPECT_EQ(at(mm, "ground_repaired", 3.0, 3.0), 1.0f);

  ElevationMapperConfig none = defaults();
  none.repair = "none";
  const GridMap mn = ElevationMapper(none).computeMap(b.cloud());
  EXPECT_NEAR(at(mn, "elevation", 3.0, 3.0), 2.5, 0.05);
  EXPECT_EQ(at(mn, "ground_repaired", 3.0, 3.0), 0.0f);
}

TEST(ElevationMapper, BushOnGroundDoesNotLiftGround) {
  CloudBuilder b;
  b.ground(0, 0, 6, 6, 1500, flat);
  b.bush(3.0, 3.0, 0.6, 0.6, 0.6, 60000);  // 1.2 m tall bush standing on the ground
  const GridMap m = ElevationMapper(defaults()).computeMap(b.cloud());
  double worst = 0.0;
  for (double y = 2.65; y < 3.4; y += 0.1)
    for (double x = 2.65; x < 3.4; x += 0.1) worst = std::max(worst, std::fabs(double(at(m, "elevation", x, y))));
  EXPECT_LT(worst, 0.05);
  EXPECT_EQ(at(m, "ground_repaired", 3.0, 3.0), 0.0f);
  // The paper's centroid would lift it: the test is sensitive to the estimate.
  ElevationMapperConfig c = defaults();
  c.ground_estimate = "centroid";
  const GridMap mc = ElevationMapper(c).computeMap(b.cloud());
  EXPECT_GT(at(mc, "elevation", 3.0, 3.0), 0.2f);
}

TEST(ElevationMapper, StumpTopIsKeptNotRepaired) {
  CloudBuilder b;
  const double r = 0.35, h = 0.6;
  b.ground(0, 0, 5, 5, 1500, flat, [&](double x, double y) { return std::hypot(x - 2.5, y - 2.5) < r; });
  b.trunk(2.5, 2.5, r, 0.0, h, 3000);  // side wall
  for (int i = 0; i < 3000; ++i) {     // top disk
    const double rr = r * std::sqrt(b.uni(b.rng)), a = 2 * M_PI * b.uni(b.rng);
    b.pts.emplace_back(2.5 + rr * std::cos(a), 2.5 + rr * std::sin(a), h + b.noise(b.rng));
  }
  const GridMap m = ElevationMapper(defaults()).computeMap(b.cloud());
  EXPECT_NEAR(at(m, "elevation", 2.55, 2.55), h, 0.05);
  EXPECT_EQ(at(m, "ground_repaired", 2.55, 2.55), 0.0f);
}

TEST(ElevationMapper, ClusterChoice) {
  CloudBuilder b;
  b.ground(0, 0, 3, 3, 1500, flat);
  b.layer(1.0, 1.0, 2.0, 2.0, 3.0, 600);  // fewer points than the ground below
  ElevationMapperConfig c = defaults();
  c.repair = "none";
  c.ground_cluster = "lowest";
  EXPECT_NEAR(at(ElevationMapper(c).computeMap(b.cloud()), "elevation", 1.55, 1.55), 0.0, 0.03);
  c.ground_cluster = "highest";
  EXPECT_NEAR(at(ElevationMapper(c).computeMap(b.cloud()), "elevation", 1.55, 1.55), 3.0, 0.03);
  c.ground_cluster = "largest";
  EXPECT_NEAR(at(ElevationMapper(c).computeMap(b.cloud()), "elevation", 1.55, 1.55), 0.0, 0.03);
  b.layer(1.0, 1.0, 2.0, 2.0, 3.0, 3000);  // now the layer is the larger cluster
  const GridMap m = ElevationMapper(c).computeMap(b.cloud());
  EXPECT_NEAR(at(m, "elevation", 1.55, 1.55), 3.0, 0.03);
  EXPECT_EQ(at(m, "cluster_count", 1.55, 1.55), 2.0f);
  EXPECT_NEAR(at(m, "max_z", 1.55, 1.55), 3.0, 0.05);
  EXPECT_NEAR(at(m, "min_z", 1.55, 1.55), 0.0, 0.05);
}

TEST(ElevationMapper, OutliersBelowGroundAreRemoved) {
  CloudBuilder b;
  b.ground(0, 0, 3, 3, 1500, flat);
  b.pts.emplace_back(1.53, 1.53, -1.0);  // a pair of stray returns 1 m below the ground
  b.pts.emplace_back(1.56, 1.56, -1.03);
  ElevationMapperConfig c = defaults();
  c.repair = "none";
  const GridMap m = ElevationMapper(c).computeMap(b.cloud());
  EXPECT_NEAR(at(m, "elevation", 1.55, 1.55), 0.0, 0.03);
  c.outlier_removal = "none";
  EXPECT_NEAR(at(ElevationMapper(c).computeMap(b.cloud()), "elevation", 1.55, 1.55), -1.015, 0.03);
  c.outlier_removal = "statistical";
  EXPECT_NEAR(at(ElevationMapper(c).computeMap(b.cloud()), "elevation", 1.55, 1.55), 0.0, 0.03);
}

TEST(ElevationMapper, DownsamplingReducesPointsNotAccuracy) {
  CloudBuilder b;
  b.ground(0, 0, 2, 2, 40000, flat);
  ElevationReport rep;
  const GridMap m = ElevationMapper(defaults()).computeMap(b.cloud(), &rep);
  EXPECT_LT(rep.points_after_downsampling, rep.points_in / 4);
  EXPECT_LE(rep.points_after_filtering, rep.points_after_downsampling);
  EXPECT_NEAR(at(m, "elevation", 1.05, 1.05), 0.0, 0.02);
  EXPECT_GT(at(m, "point_count", 1.05, 1.05), 10.0f);
}

TEST(ElevationMapper, BoundsAndOrigin) {
  CloudBuilder b;
  b.ground(0, 0, 4, 4, 1000, [](double, double) { return 5.0; });
  const Eigen::Vector3d origin(600000.0, 5200000.0, 400.0);
  ElevationMapperConfig c = defaults();
  c.bounds_m = {origin.x() + 1.0, origin.y() + 1.0, origin.x() + 2.0, origin.y() + 3.0};
  ElevationReport rep;
  const GridMap m = ElevationMapper(c).computeMap(b.cloud(origin), &rep);
  EXPECT_EQ(m.geoOrigin(), origin);
  EXPECT_NEAR(m.minCorner().x(), 1.0, 1e-9);
  EXPECT_NEAR(m.minCorner().y(), 1.0, 1e-9);
  EXPECT_GE(m.cellsX(), 10);
  EXPECT_LE(m.cellsX(), 11);
  EXPECT_LT(rep.points_in_bounds, rep.points_in / 4);
  EXPECT_NEAR(at(m, "elevation", 1.55, 2.05), 5.0, 0.03);  // map-frame z
  // Without bounds: the cloud's extent.
  const GridMap full = ElevationMapper(defaults()).computeMap(b.cloud(origin));
  EXPECT_NEAR(full.minCorner().x(), 0.0, 0.01);
  EXPECT_GE(full.cellsX(), 39);
}

TEST(ElevationMapper, DeterministicAcrossThreadCounts) {
  CloudBuilder b;
  b.ground(0, 0, 12, 10, 800, [](double x, double y) { return 0.2 * x + 0.1 * std::sin(y); },
           [](double x, double y) { return x > 6 && x < 7 && y > 6 && y < 7; });
  b.trunk(3.0, 3.0, 0.2, 0.0, 6.0, 1500);
  b.bush(8.0, 2.0, 0.5, 0.7, 0.5, 20000);
  b.layer(6.0, 6.0, 7.0, 7.0, 3.0, 1200);
  b.pts.emplace_back(5.0, 5.0, -3.0);
  const PointCloud cloud = b.cloud();
  ElevationMapperConfig c1 = defaults(), c2 = defaults();
  c1.num_threads = 1;
  c2.num_threads = 2;
  ElevationReport r1, r2;
  const GridMap m1 = ElevationMapper(c1).computeMap(cloud, &r1);
  const GridMap m2 = ElevationMapper(c2).computeMap(cloud, &r2);
  EXPECT_EQ(r1.threads, 1);
  EXPECT_EQ(r2.threads, 2);
  ASSERT_TRUE(m1.sameGeometry(m2));
  ASSERT_EQ(m1.layerNames(), m2.layerNames());
  for (const std::string& name : m1.layerNames()) {
    const Layer& a = m1.get(name);
    const Layer& bb = m2.get(name);
    EXPECT_EQ(0, std::memcmp(a.data(), bb.data(), sizeof(float) * static_cast<std::size_t>(a.size()))) << name;
  }
  EXPECT_EQ(r1.repaired_cells, r2.repaired_cells);
  EXPECT_GT(r1.repaired_cells, 0u);
}

TEST(ElevationMapper, EmptyAndBadClouds) {
  const ElevationMapper mapper(defaults());
  try {
    mapper.computeMap(PointCloud());
    FAIL() << "empty cloud accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("empty"), std::string::npos) << e.what();
  }
  PointMatrix m(2, 3);
  m << 0, 0, 0, 1, std::nan(""), 0;
  EXPECT_THROW(mapper.computeMap(PointCloud(m)), InvalidArgument);
  ElevationMapperConfig c = defaults();
  c.bounds_m = {100, 100, 101, 101};
  PointMatrix one(3, 3);
  one << 0, 0, 0, 0.01, 0, 0, 0, 0.01, 0;
  try {
    ElevationMapper(c).computeMap(PointCloud(one));
    FAIL() << "cloud outside bounds accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("bounds"), std::string::npos) << e.what();
  }
}

TEST(ElevationMapperConfig, BadValuesNameTheField) {
  struct Case {
    const char* field;
    std::function<void(ElevationMapperConfig&)> set;
  };
  const std::vector<Case> cases = {
      {"resolution_m", [](ElevationMapperConfig& c) { c.resolution_m = 0.0; }},
      {"resolution_m", [](ElevationMapperConfig& c) { c.resolution_m = std::nan(""); }},
      {"bounds_m", [](ElevationMapperConfig& c) { c.bounds_m = {0, 0, 1}; }},
      {"bounds_m", [](ElevationMapperConfig& c) { c.bounds_m = {0, 0, -1, 1}; }},
      {"min_points_per_cell", [](ElevationMapperConfig& c) { c.min_points_per_cell = 0; }},
      {"downsample_voxel_m", [](ElevationMapperConfig& c) { c.downsample_voxel_m = -0.1; }},
      {"downsample_voxel_m", [](ElevationMapperConfig& c) { c.downsample_voxel_m = 1.0; }},
      {"outlier_removal", [](ElevationMapperConfig& c) { c.outlier_removal = "median"; }},
      {"outlier_radius_m", [](ElevationMapperConfig& c) { c.outlier_radius_m = 0.0; }},
      {"outlier_min_neighbors", [](ElevationMapperConfig& c) { c.outlier_min_neighbors = 0; }},
      {"outlier_mean_k", [](ElevationMapperConfig& c) { c.outlier_mean_k = 0; }},
      {"outlier_stddev_mul", [](ElevationMapperConfig& c) { c.outlier_stddev_mul = -1.0; }},
      {"cluster_tolerance_m", [](ElevationMapperConfig& c) { c.cluster_tolerance_m = 0.0; }},
      {"min_cluster_size", [](ElevationMapperConfig& c) { c.min_cluster_size = 0; }},
      {"max_cluster_size", [](ElevationMapperConfig& c) { c.max_cluster_size = 1; c.min_cluster_size = 2; }},
      {"ground_cluster", [](ElevationMapperConfig& c) { c.ground_cluster = "middle"; }},
      {"ground_estimate", [](ElevationMapperConfig& c) { c.ground_estimate = "median"; }},
      {"low_band_m", [](ElevationMapperConfig& c) { c.low_band_m = 0.0; }},
      {"column_min_height_m", [](ElevationMapperConfig& c) { c.column_min_height_m = -1.0; }},
      {"column_max_gap_m", [](ElevationMapperConfig& c) { c.column_max_gap_m = 0.0; }},
      {"repair", [](ElevationMapperConfig& c) { c.repair = "yes"; }},
      {"repair_max_slope", [](ElevationMapperConfig& c) { c.repair_max_slope = 0.0; }},
      {"repair_gap_m", [](ElevationMapperConfig& c) { c.repair_gap_m = -0.1; }},
      {"repair_support_tolerance_m", [](ElevationMapperConfig& c) { c.repair_support_tolerance_m = -1.0; }},
      {"num_threads", [](ElevationMapperConfig& c) { c.num_threads = -1; }},
      {"file_chunk_points", [](ElevationMapperConfig& c) { c.file_chunk_points = 0; }},
  };
  for (const Case& k : cases) {
    ElevationMapperConfig c;
    k.set(c);
    try {
      ElevationMapper mapper(c);
      ADD_FAILURE() << "accepted bad " << k.field;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(k.field), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(ElevationMapperConfig().validate());
}

TEST(ElevationMapperConfig, YamlRoundTrip) {
  ElevationMapperConfig c;
  c.cluster_tolerance_m = 0.15;
  c.ground_cluster = "largest";
  c.bounds_m = {1, 2, 3, 4};
  c.num_threads = 2;
  c.sparse_ground = false;
  const std::string yaml = configToYaml(c);
  const auto back = configFromYaml<ElevationMapperConfig>(yaml);
  EXPECT_EQ(back.cluster_tolerance_m, 0.15);
  EXPECT_EQ(back.ground_cluster, "largest");
  EXPECT_EQ(back.bounds_m, c.bounds_m);
  EXPECT_EQ(back.num_threads, 2);
  EXPECT_FALSE(back.sparse_ground);
  EXPECT_THROW(configFromYaml<ElevationMapperConfig>("cluster_tolerance: 0.1\n"), InvalidArgument);
  EXPECT_THROW(configFromYaml<ElevationMapperConfig>("ground_cluster: top\n"), InvalidArgument);
}

TEST(ElevationMapper, FromFileMatchesInMemory) {
  CloudBuilder b;
  b.ground(0, 0, 5, 4, 1200, [](double x, double) { return 0.1 * x; });
  b.trunk(2.0, 2.0, 0.15, 0.0, 5.0, 2000);
  const Eigen::Vector3d origin(2600000.0, 1200000.0, 500.0);
  const PointCloud cloud = b.cloud(origin);
  const std::string path = ::testing::TempDir() + "/sylva_elevation_test.las";
  io::writePointCloud(path, cloud);
  ElevationMapperConfig c = defaults();
  c.file_chunk_points = 5000;  // several chunks
  ElevationReport rep;
  const GridMap from_file = ElevationMapper(c).computeFromFile(path, &rep);
  const GridMap in_memory = ElevationMapper(c).computeMap(cloud);
  std::remove(path.c_str());
  EXPECT_EQ(rep.points_in, cloud.size());
  // Same map in source coordinates (the LAS stores mm, so compare within a few mm).
  const Eigen::Vector3d o_file = from_file.geoOrigin();
  int compared = 0;
  for (double y = 0.25; y < 3.8; y += 0.5)
    for (double x = 0.25; x < 4.8; x += 0.5) {
      const Eigen::Vector2d src(x + origin.x(), y + origin.y());
      const float a = from_file.atPosition("elevation", src - o_file.head<2>());
      const float e = in_memory.atPosition("elevation", src - origin.head<2>());
      ASSERT_FALSE(std::isnan(a));
      EXPECT_NEAR(static_cast<double>(a) + o_file.z(), static_cast<double>(e) + origin.z(), 0.01);
      ++compared;
    }
  EXPECT_GT(compared, 50);
  EXPECT_THROW(ElevationMapper(c).computeFromFile("/nonexistent/cloud.las"), IoError);
}

TEST(ElevationMapper, StemFitGivesFootprintAndGroundBesideIt) {
  // Two stems 0.2 m apart (bark to bark), one of them thick, with the bark sampled on the
  // side facing a scanner only over 270 deg; ground everywhere outside the stems.
  CloudBuilder b;
  const double r1 = 0.27, r2 = 0.12;
  const double c1x = 3.03, c1y = 3.01, c2x = c1x + r1 + 0.2 + r2, c2y = 3.04;
  b.ground(0, 0, 6, 6, 2500, flat, [&](double x, double y) {
    return std::hypot(x - c1x, y - c1y) < r1 || std::hypot(x - c2x, y - c2y) < r2;
  });
  const std::size_t before = b.pts.size();
  b.trunk(c1x, c1y, r1, 0.0, 6.0, 3000);
  b.trunk(c2x, c2y, r2, 0.0, 6.0, 3000);
  // Drop a quarter of the first stem's bark (occluded from the walk).
  std::vector<Eigen::Vector3d> kept(b.pts.begin(), b.pts.begin() + static_cast<std::ptrdiff_t>(before));
  for (std::size_t i = before; i < b.pts.size(); ++i) {
    const Eigen::Vector3d& p = b.pts[i];
    if (std::hypot(p.x() - c1x, p.y() - c1y) < r1 + 0.05 && p.x() < c1x && p.y() < c1y) continue;
    kept.push_back(p);
  }
  b.pts = kept;
  ElevationReport rep;
  const GridMap m = ElevationMapper(defaults()).computeMap(b.cloud(), &rep);
  ASSERT_EQ(rep.stems_fitted, 2u);
  ASSERT_EQ(rep.stems.size(), 2u);
  // Fits in map frame (the cloud's origin is 0): find each.
  const std::vector<std::tuple<double, double, double>> truth = {{c1x, c1y, r1}, {c2x, c2y, r2}};
  for (const auto& [cx, cy, r] : truth) {
    bool found = false;
    for (const StemFootprint& s : rep.stems) {
      if ((s.center_m - Eigen::Vector2d(cx, cy)).norm() > 0.03) continue;
      found = true;
      EXPECT_NEAR(s.radius_m, r, 0.02);
      EXPECT_NEAR(s.base_z_m, 0.0, 0.03);
      EXPECT_GE(s.inliers, 15u);
      EXPECT_GE(s.arc_deg, 180.0);
    }
    EXPECT_TRUE(found) << "no fit near (" << cx << ", " << cy << ")";
  }
  // Every cell whose centre is inside a stem is high and flagged; every cell outside both
  // stems, including the ones the bark crosses, is ground.
  int inside = 0, inside_ok = 0, beside = 0, beside_ok = 0;
  for (int iy = 0; iy < m.cellsY(); ++iy)
    for (int ix = 0; ix < m.cellsX(); ++ix) {
      const Eigen::Vector2d p = m.position({ix, iy});
      const double d1 = std::hypot(p.x() - c1x, p.y() - c1y) - r1, d2 = std::hypot(p.x() - c2x, p.y() - c2y) - r2;
      const float e = m.at("elevation", {ix, iy});
      if (d1 < -0.015 || d2 < -0.015) {
        ++inside;
        inside_ok += e > 1.0f && m.at("stem", {ix, iy}) == 1.0f;
      } else if (d1 > 0.015 && d2 > 0.015 && std::min(d1, d2) < 0.4) {
        ++beside;
        beside_ok += std::fabs(e) < 0.05f && m.at("stem", {ix, iy}) == 0.0f;
      }
    }
  EXPECT_GE(inside, 20);  // pi (0.255^2 + 0.105^2) / 0.01 = 24 cells
  EXPECT_EQ(inside_ok, inside);
  EXPECT_GT(beside, 100);
  EXPECT_EQ(beside_ok, beside);
}

TEST(ElevationMapper, StemFitConfigIsValidated) {
  ElevationMapperConfig c = defaults();
  c.stem_fit_max_height_m = 0.1;  // below the minimum height
  EXPECT_THROW({ ElevationMapper mm(c); }, InvalidArgument);
  c = defaults();
  c.stem_max_radius_m = 0.01;
  try {
    ElevationMapper mm(c);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("stem_max_radius_m"), std::string::npos);
  }
  c = defaults();
  c.stem_fit_min_arc_deg = 400.0;
  EXPECT_THROW({ ElevationMapper mm(c); }, InvalidArgument);
}

namespace {

/// One ground return at each cell centre of [x0, x1) x [y0, y1) (0.1 m cells): the sparse
/// ground a handheld scanner leaves under an overhang, a branch or a bush.
void sparseGround(CloudBuilder& b, double x0, double y0, double x1, double y1) {
  for (double y = y0 + 0.05; y < y1; y += 0.1)
    for (double x = x0 + 0.05; x < x1; x += 0.1) b.pts.emplace_back(x, y, 0.003 * b.noise(b.rng) / 0.01);
}

/// The cloud of the worst cells of simulated stands: a stem leaning 10 deg in +x over ground that holds
/// one return per cell beside the stem base, and no return at all farther out.
CloudBuilder leaningStemScene() {
  CloudBuilder b;
  auto sparse = [](double x, double y) {
    return (x > 2.8 && x < 4.6 && y > 2.6 && y < 3.4) || std::hypot(x - 2.5, y - 3.0) < 0.15;  // or in the stem
  };
  b.ground(0, 0, 6, 6, 1500, flat, sparse);
  sparseGround(b, 2.8, 2.6, 4.0, 3.4);  // x in [4.0, 4.6): no ground return
  const double lean = 10.0 * M_PI / 180.0, r = 0.15;
  const Eigen::Vector3d base(2.5, 3.0, 0.0), axis(std::sin(lean), 0.0, std::cos(lean));
  const Eigen::Vector3d u(std::cos(lean), 0.0, -std::sin(lean)), v(0.0, 1.0, 0.0);
  for (int i = 0; i < 90000; ++i) {
    const double s = 12.0 * b.uni(b.rng), a = 2.0 * M_PI * b.uni(b.rng);
    const Eigen::Vector3d p = base + s * axis + (r + b.noise(b.rng)) * (std::cos(a) * u + std::sin(a) * v);
    if (p.z() >= 0.0) b.pts.push_back(p);
  }
  return b;
}

}  // namespace

TEST(ElevationMapper, SparseGroundUnderLeaningStemIsGround) {
  const CloudBuilder b = leaningStemScene();
  ElevationReport rep;
  const GridMap m = ElevationMapper(defaults()).computeMap(b.cloud(), &rep);
  ElevationMapperConfig off = defaults();
  off.sparse_ground = false;
  const GridMap mo = ElevationMapper(off).computeMap(b.cloud());
  int cells = 0, good = 0, measured = 0, measured_without = 0;
  for (double y = 2.85; y < 3.2; y += 0.1)
    for (double x = 3.05; x < 4.0; x += 0.1) {
      ++cells;
      good += std::fabs(at(m, "elevation", x, y)) < 0.05f;
      measured += at(m, "ground_repaired", x, y) == 0.0f;
      measured_without += at(mo, "ground_repaired", x, y) == 0.0f;
    }
  // The ground comes from the cell's own return, not from an interpolation of neighbours
  // (which is what is left without sparse ground: the overhang floats and gets repaired).
  EXPECT_EQ(good, cells);
  EXPECT_EQ(measured, cells);
  EXPECT_LT(measured_without, cells / 4) << "the scene no longer shows the overhang cells";
  EXPECT_GT(rep.sparse_ground_cells, 0u);
}

// A fillColumnHoles that counts the floating bark chains of the overhang as a stem's bark
// fills the cells under it with the stem's height (~10 m here).
TEST(ElevationMapper, OverhangWithoutGroundReturnIsRepairedNotFilledAsStem) {
  const CloudBuilder b = leaningStemScene();
  const GridMap m = ElevationMapper(defaults()).computeMap(b.cloud());
  int cells = 0, ground = 0, repaired = 0;
  for (double y = 2.65; y < 3.4; y += 0.1)
    for (double x = 4.05; x < 4.6; x += 0.1) {
      if (!(at(m, "elevation_raw", x, y) > 5.0f)) continue;  // the overhang, no ground return under it
      ++cells;
      ground += std::fabs(at(m, "elevation", x, y)) < 0.1f;
      repaired += at(m, "ground_repaired", x, y) == 1.0f;
    }
  EXPECT_GT(cells, 15);
  EXPECT_EQ(ground, cells);
  EXPECT_EQ(repaired, cells);
}

TEST(ElevationMapper, SingleGroundReturnUnderBushIsGround) {
  CloudBuilder b;
  auto under = [](double x, double y) { return std::hypot(x - 3.0, y - 3.0) < 0.6; };
  b.ground(0, 0, 6, 6, 1500, flat, under);
  for (double y = 2.45; y < 3.6; y += 0.1)
    for (double x = 2.45; x < 3.6; x += 0.1)
      if (under(x, y)) b.pts.emplace_back(x, y, 0.0);
  b.bush(3.0, 3.0, 0.8, 0.6, 0.45, 40000);  // its lowest leaves 0.35 m above the ground
  const GridMap m = ElevationMapper(defaults()).computeMap(b.cloud());
  ElevationMapperConfig off = defaults();
  off.sparse_ground = false;
  const GridMap mo = ElevationMapper(off).computeMap(b.cloud());
  int cells = 0, good = 0, lifted_without = 0;
  for (double y = 2.75; y < 3.3; y += 0.1)
    for (double x = 2.75; x < 3.3; x += 0.1) {
      ++cells;
      good += std::fabs(at(m, "elevation", x, y)) < 0.05f;
      lifted_without += at(mo, "elevation", x, y) > 0.25f;
    }
  EXPECT_EQ(good, cells);
  EXPECT_GT(lifted_without, cells / 2) << "the scene no longer shows the bush failure";
}

// A 200 deg bark-like wall (radius 0.35 m, 3 m tall) open on one side: with the ground inside
// it scanned through the opening it is no stem (such a false circle put tens of ground cells
// at the stem's height); with no return inside, as for a real stem, it is fitted.
TEST(ElevationMapper, StemFitRejectsCircleOverGroundReturns) {
  auto scene = [](bool ground_inside) {
    CloudBuilder b;
    const double cx = 2.5, cy = 2.5, r = 0.35;
    b.ground(0, 0, 5, 5, 2500, flat,
             [&](double x, double y) { return !ground_inside && std::hypot(x - cx, y - cy) < r + 0.02; });
    for (int i = 0; i < 30000; ++i) {
      const double a = (-100.0 + 200.0 * b.uni(b.rng)) * M_PI / 180.0 + M_PI, z = 3.0 * b.uni(b.rng);
      const double rr = r + 0.005 * b.noise(b.rng) / 0.01;
      b.pts.emplace_back(cx + rr * std::cos(a), cy + rr * std::sin(a), z);
    }
    return b;
  };
  ElevationReport hollow, open;
  const GridMap mh = ElevationMapper(defaults()).computeMap(scene(false).cloud(), &hollow);
  const GridMap mo = ElevationMapper(defaults()).computeMap(scene(true).cloud(), &open);
  EXPECT_EQ(hollow.stems_fitted, 1u);
  EXPECT_GE(open.stem_groups, 1u);
  EXPECT_EQ(open.stems_fitted, 0u);
  EXPECT_EQ(at(mo, "stem", 2.55, 2.55), 0.0f);
  EXPECT_NEAR(at(mo, "elevation", 2.55, 2.55), 0.0, 0.05);
  // Control: without the interior test the open wall is fitted (no band return lies inside
  // it, so the ground returns are what rejects it).
  ElevationMapperConfig loose = defaults();
  loose.stem_fit_max_interior_fraction = 1e9;
  ElevationReport open_loose;
  (void)ElevationMapper(loose).computeMap(scene(true).cloud(), &open_loose);
  EXPECT_EQ(open_loose.stems_fitted, 1u);
}
