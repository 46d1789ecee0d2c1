// Tests of the cloud profile (cloud_profile.hpp) and of the parameters chosen from it
// (map_setup.hpp) on synthetic airborne-like and ground-based-like clouds.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/io/point_cloud_io.hpp"
#include "sylva/mapping/cloud_profile.hpp"
#include "sylva/mapping/map_setup.hpp"
#include "sylva/mapping/profile_and_map.hpp"

using namespace sylva;
using namespace sylva::mapping;

namespace {

double terrain(double x, double y) { return 0.3 * x + 0.5 * std::sin(y / 7.0); }

/// An airborne-like scan of a forest: `per_m2` pulses per m^2 over size x size m; a pulse
/// hits a crown (first return, 10-20 m up) with probability 0.6 and then the ground
/// (second return) with probability 0.5, else it hits the ground directly.
PointCloud airborne(double size, double per_m2, double z0, std::uint32_t seed = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector3d> pts;
  std::vector<std::uint8_t> ret;
  const auto n = static_cast<int>(size * size * per_m2);
  for (int i = 0; i < n; ++i) {
    const double x = size * u(rng), y = size * u(rng);
    if (u(rng) < 0.6) {
      pts.emplace_back(x, y, z0 + terrain(x, y) + 10.0 + 10.0 * u(rng));
      ret.push_back(1);
      if (u(rng) < 0.5) {
        pts.emplace_back(x + 0.05, y, z0 + terrain(x, y) + 0.02 * (u(rng) - 0.5));
        ret.push_back(2);
      }
    } else {
      pts.emplace_back(x, y, z0 + terrain(x, y) + 0.02 * (u(rng) - 0.5));
      ret.push_back(1);
    }
  }
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  PointCloud c(std::move(m));
  c.return_number = ret;
  return c;
}

/// A ground-based-like scan: dense ground (`ground_per_m2`) on flat terrain at z0 and
/// vertical trunks (bark sampled at 3000 points per m^2 up to 8 m) on a 3 m grid.
PointCloud groundBased(double size, double ground_per_m2, double z0, std::uint32_t seed = 2) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector3d> pts;
  const auto n = static_cast<int>(size * size * ground_per_m2);
  for (int i = 0; i < n; ++i) pts.emplace_back(size * u(rng), size * u(rng), z0 + 0.01 * (u(rng) - 0.5));
  for (double tx = 1.5; tx < size; tx += 3.0)
    for (double ty = 1.5; ty < size; ty += 3.0) {
      const double r = 0.15;
      const auto m = static_cast<int>(2.0 * M_PI * r * 8.0 * 3000.0);
      for (int k = 0; k < m; ++k) {
        const double a = 2.0 * M_PI * u(rng);
        pts.emplace_back(tx + r * std::cos(a), ty + r * std::sin(a), z0 + 8.0 * u(rng));
      }
    }
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  return PointCloud(std::move(m));
}

}  // namespace

TEST(CloudProfile, AirborneScanIsAirborneWithItsDensities) {
  const PointCloud cloud = airborne(200.0, 2.0, 800.0);
  const CloudProfile p = profileCloud(cloud);
  EXPECT_EQ(p.geometry, SensorGeometry::Airborne);
  EXPECT_EQ(p.points, cloud.size());
  // 2 pulses/m^2 give 2 * (0.6 * 1.5 + 0.4) = 2.6 returns/m^2, of which 2 * (0.3 + 0.4) on the ground.
  EXPECT_NEAR(p.points_per_m2, 2.6, 0.3);
  EXPECT_NEAR(p.ground_points_per_m2, 1.4, 0.35);
  EXPECT_TRUE(p.has_return_numbers);
  EXPECT_NEAR(p.multiple_return_fraction, 0.6 / 2.6, 0.03);
  EXPECT_FALSE(p.z_normalised);
  EXPECT_GT(p.relief_m, 50.0);  // 0.3 x 200 m of slope
  EXPECT_NEAR(p.slope_p50, 0.3, 0.15);
  EXPECT_LT(p.vertical_fraction, 0.1);
  EXPECT_FALSE(p.evidence.empty());
}

TEST(CloudProfile, GroundBasedScanSeesTrunksAndNormalisedHeights) {
  const CloudProfile p = profileCloud(groundBased(12.0, 2000.0, 0.0));
  EXPECT_EQ(p.geometry, SensorGeometry::Ground);
  EXPECT_GT(p.vertical_fraction, 0.5);
  EXPECT_TRUE(p.z_normalised);  // the ground lies at z = 0
  EXPECT_NEAR(p.ground_points_per_m2, 2000.0, 300.0);
  EXPECT_LT(p.relief_m, 0.1);
  const CloudProfile q = profileCloud(groundBased(12.0, 2000.0, 350.0));
  EXPECT_FALSE(q.z_normalised);
  EXPECT_EQ(q.geometry, SensorGeometry::Ground);
}

TEST(CloudProfile, FileProfileEqualsInMemoryProfile) {
  const PointCloud cloud = airborne(100.0, 3.0, 500.0, 7);
  const std::string path = ::testing::TempDir() + "profile_airborne.las";
  io::writePointCloud(path, cloud);
  const CloudProfile a = profileCloud(cloud), b = profileCloudFile(path);
  std::remove(path.c_str());
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.geometry, b.geometry);
  EXPECT_NEAR(a.points_per_m2, b.points_per_m2, 0.02 * a.points_per_m2);
  EXPECT_NEAR(a.relief_m, b.relief_m, 0.05);
  EXPECT_TRUE(b.has_return_numbers);
}

TEST(CloudProfile, BadInputIsAnError) {
  EXPECT_THROW(profileCloud(PointCloud()), InvalidArgument);
  EXPECT_THROW(profileCloudFile("/nonexistent/cloud.las"), IoError);
  CloudProfileConfig c;
  c.max_sample_points = 10;
  EXPECT_THROW(profileCloud(airborne(10.0, 1.0, 0.0), c), InvalidArgument);
}

TEST(MapSetup, AirborneCloudGetsSparseParameters) {
  const CloudProfile p = profileCloud(airborne(200.0, 1.0, 800.0));
  const MapSetup s = mapConfigFor(p);
  EXPECT_EQ(s.sensor, "als");
  EXPECT_TRUE(s.sensor_from_profile);
  EXPECT_DOUBLE_EQ(s.config.elevation.resolution_m, 1.0);
  EXPECT_EQ(s.config.elevation.min_points_per_cell, 1);
  // Isolated ground returns under a canopy are no strays: the ground filter tests outliers itself.
  EXPECT_EQ(s.config.elevation.outlier_removal, "none");
  EXPECT_EQ(s.config.elevation.ground_filter, "smrf");
  // Mapped as ground-based at 1 m, 0.7 ground points/m^2: 8 neighbours need a radius of
  // sqrt(8 / (pi 0.7)) = 1.9 m, within 2 cells.
  const MapSetup ground = mapConfigFor(p, MapSetupRequest{"mls", 1.0});
  EXPECT_EQ(ground.config.elevation.outlier_removal, "radius");
  EXPECT_NEAR(ground.config.elevation.outlier_radius_m, std::sqrt(8.0 / (M_PI * p.ground_points_per_m2)), 0.011);
  EXPECT_FALSE(s.config.elevation.stem_fit);
  // Ground returns 1.2 m apart: gaps up to 2 spacings are filled.
  EXPECT_NEAR(s.config.hole_filling.max_distance_m, 2.0 * p.ground_spacing_m, 0.1);
  EXPECT_FALSE(s.choices.empty());
  // 0.2 ground points/m^2 would need 3.6 m: no stray can be told from the sampling, filter off.
  const MapSetup sparse = mapConfigFor(profileCloud(airborne(200.0, 0.3, 800.0)), MapSetupRequest{"mls", 1.0});
  EXPECT_EQ(sparse.config.elevation.outlier_removal, "none");
}

TEST(MapSetup, SensorAndResolutionOverrides) {
  const CloudProfile p = profileCloud(airborne(100.0, 1.0, 0.0));
  const MapSetup s = mapConfigFor(p, MapSetupRequest{"tls", 0.5});
  EXPECT_EQ(s.sensor, "tls");
  EXPECT_FALSE(s.sensor_from_profile);
  EXPECT_EQ(s.geometry, SensorGeometry::Ground);
  EXPECT_TRUE(s.config.elevation.stem_fit);
  EXPECT_DOUBLE_EQ(s.config.elevation.resolution_m, 0.5);
  EXPECT_THROW(mapConfigFor(p, MapSetupRequest{"radar", 0.0}), InvalidArgument);
  EXPECT_THROW(mapConfigFor(p, MapSetupRequest{"auto", -1.0}), InvalidArgument);
}

TEST(MapSetup, YamlOverridesTheChosenValuesOnly) {
  MapSetup s = mapConfigFor(profileCloud(airborne(100.0, 1.0, 0.0)));
  applyConfigYaml(s.config, "elevation:\n  outlier_removal: radius\n");
  EXPECT_EQ(s.config.elevation.outlier_removal, "radius");
  EXPECT_EQ(s.config.elevation.min_points_per_cell, 1);  // kept
  EXPECT_THROW(applyConfigYaml(s.config, "elevation:\n  no_such_key: 1\n", "my.yaml"), InvalidArgument);
}

TEST(MapSetup, GroundBasedDenseCloudKeepsThePapersDefaults) {
  const MapSetup s = mapConfigFor(profileCloud(groundBased(12.0, 2000.0, 0.0)));
  const ElevationMapperConfig d;
  EXPECT_EQ(s.sensor, "ground");
  EXPECT_DOUBLE_EQ(s.config.elevation.resolution_m, d.resolution_m);
  EXPECT_EQ(s.config.elevation.min_points_per_cell, d.min_points_per_cell);
  EXPECT_EQ(s.config.elevation.outlier_removal, d.outlier_removal);
  EXPECT_DOUBLE_EQ(s.config.elevation.outlier_radius_m, d.outlier_radius_m);
  EXPECT_TRUE(s.config.elevation.stem_fit);
}

TEST(DiagnoseMap, EmptyMapOfSparseCloudNamesTheOutlierFilter) {
  const PointCloud cloud = airborne(150.0, 0.8, 800.0);
  MapPipelineConfig config;  // the dense-cloud defaults
  config.elevation.resolution_m = 1.0;
  const MapPipelineResult r = MapPipeline(config).run(cloud);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.front().find("outlier filter removed"), std::string::npos) << r.warnings.front();
  const CloudProfile p = profileCloud(cloud);
  const std::vector<std::string> w = diagnoseMap(r, config, &p);
  ASSERT_FALSE(w.empty());
  EXPECT_NE(w.front().find("--sensor als"), std::string::npos) << w.front();
}

TEST(ProfileAndMap, AirborneCloudGetsAFullMapWithoutWarnings) {
  const PointCloud cloud = airborne(150.0, 0.8, 800.0);
  const ProfiledMap m = profileAndMap(cloud);
  EXPECT_EQ(m.setup.sensor, "als");
  EXPECT_TRUE(m.result.warnings.empty()) << m.result.warnings.front();
  EXPECT_GT(static_cast<double>(m.result.elevation.cells_with_data), 0.9 * static_cast<double>(m.result.elevation.cells_with_points));
}
