#include <gtest/gtest.h>

#include <string>

#include "sylva/core/error.hpp"
#include "sylva/mapping/cloud_profile.hpp"
#include "sylva/perception/stand_setup.hpp"
#include "synthetic_forest.hpp"

using namespace sylva;
using namespace sylva::perception;
using namespace sylva::perception::test;

namespace {
bool mentions(const std::vector<std::string>& lines, const std::string& word) {
  for (const auto& l : lines)
    if (l.find(word) != std::string::npos) return true;
  return false;
}
}  // namespace

TEST(StandSetup, GroundFromTheProfile) {
  UniformStandOptions o;
  o.size_m = 20.0;
  o.points_per_m2 = 150.0;
  o.seed = 3;
  const UniformStand sloped = makeUniformStand(12, o);
  const StandSetup a = standDetectorConfigFor(mapping::profileCloud(sloped.cloud));
  EXPECT_FALSE(a.config.z_is_height_above_ground);
  EXPECT_EQ(a.config.detector.ground_mode, "grid");
  EXPECT_DOUBLE_EQ(a.config.detector.ground_cell_m, 1.0);  // ~150 ground returns per m^2
  EXPECT_EQ(a.sensor, "ground");
  EXPECT_TRUE(mentions(a.choices, "ground_cell_m"));

  o.flat_ground = true;
  const UniformStand flat = makeUniformStand(12, o);
  const StandSetup b = standDetectorConfigFor(mapping::profileCloud(flat.cloud));
  EXPECT_TRUE(b.config.z_is_height_above_ground);
  EXPECT_TRUE(mentions(b.choices, "z = 0"));

  const StandSetup c = standDetectorConfigFor(mapping::profileCloud(sloped.cloud), {"tls"});
  EXPECT_EQ(c.sensor, "tls");
  EXPECT_FALSE(c.sensor_from_profile);
  EXPECT_THROW(standDetectorConfigFor(mapping::profileCloud(sloped.cloud), {"lidar"}), InvalidArgument);
}

TEST(StandSetup, UserYamlOverTheChoices) {
  UniformStandOptions o;
  o.size_m = 12.0;
  o.points_per_m2 = 100.0;
  o.flat_ground = true;
  const UniformStand st = makeUniformStand(4, o);
  StandSetup s = standDetectorConfigFor(mapping::profileCloud(st.cloud));
  applyConfigYaml(s.config, "tile_size_m: 30\ndetector:\n  merge_distance_m: 0.4\n", "user.yaml");
  EXPECT_DOUBLE_EQ(s.config.tile_size_m, 30.0);
  EXPECT_DOUBLE_EQ(s.config.detector.merge_distance_m, 0.4);
  EXPECT_TRUE(s.config.z_is_height_above_ground);  // not named: the choice stays
  try {
    applyConfigYaml(s.config, "tile_size: 30\n", "user.yaml");
    FAIL() << "unknown key accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("user.yaml"), std::string::npos) << e.what();
  }
}

TEST(StandSetup, DetectsAndSaysWhyWhenItFindsNothing) {
  UniformStandOptions o;
  o.size_m = 20.0;
  o.points_per_m2 = 150.0;
  o.seed = 4;
  const UniformStand st = makeUniformStand(12, o);
  const ProfiledStandDetection p = profileAndDetect(st.cloud);
  const StandScore s = scoreStand(p.result.trees, st);
  EXPECT_EQ(s.fn, 0);
  EXPECT_EQ(s.fp, 0);
  EXPECT_TRUE(p.warnings.empty()) << p.warnings.front();

  // The ground of the same stand only (no trunks): nothing found, and the reasons.
  const PointMatrix& all = st.cloud.xyz();
  std::vector<bool> low(static_cast<std::size_t>(all.rows()));
  for (Eigen::Index i = 0; i < all.rows(); ++i) low[static_cast<std::size_t>(i)] = all(i, 2) < 0.2 + 0.1 * all(i, 0) + 0.2;
  const ProfiledStandDetection q = profileAndDetect(st.cloud.select(low));
  EXPECT_TRUE(q.result.trees.empty());
  ASSERT_FALSE(q.warnings.empty());
  EXPECT_TRUE(mentions(q.warnings, "found 0 trees"));
  EXPECT_TRUE(mentions(q.warnings, "no trunks"));

  StandDetectionRequest bad;
  bad.config_yaml = "detector:\n  stem_max_lean_deg: 95\n";
  bad.config_source = "mine.yaml";
  EXPECT_THROW(profileAndDetect(st.cloud, bad), InvalidArgument);
}
