// Forest world generation: determinism, Poisson statistics, layouts, ground truth, config errors.
#include <gtest/gtest.h>

#include <cmath>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/sim/forest_world.hpp"

using namespace sylva;
using namespace sylva::sim;

namespace {
ForestConfig smallConfig(std::int64_t seed, const std::string& layout = "uniform") {
  ForestConfig c;
  c.size_x_m = 30.0;
  c.size_y_m = 30.0;
  c.layout = layout;
  c.seed = seed;
  return c;
}
}  // namespace

TEST(ForestWorld, SameSeedSameWorldDifferentSeedDifferent) {
  const ForestWorld a = ForestWorld::generate(smallConfig(7, "alley"));
  const ForestWorld b = ForestWorld::generate(smallConfig(7, "alley"));
  const ForestWorld c = ForestWorld::generate(smallConfig(8, "alley"));
  ASSERT_EQ(a.trees().size(), b.trees().size());
  for (std::size_t i = 0; i < a.trees().size(); ++i) {
    EXPECT_EQ(a.trees()[i].position, b.trees()[i].position);
    EXPECT_EQ(a.trees()[i].dbh_m, b.trees()[i].dbh_m);
  }
  EXPECT_EQ(a.groundTruthJson(), b.groundTruthJson());
  EXPECT_NE(a.groundTruthJson(), c.groundTruthJson());
  EXPECT_EQ(a.terrainHeight(3.3, 4.4), b.terrainHeight(3.3, 4.4));
  EXPECT_NE(a.terrainHeight(3.3, 4.4), c.terrainHeight(3.3, 4.4));
}

TEST(ForestWorld, PoissonTreeCountMatchesDensity) {
  // Mean and variance of a Poisson count are both density * area.
  ForestConfig c = smallConfig(0);
  c.size_x_m = c.size_y_m = 20.0;
  c.density_trees_per_m2 = 0.1;
  c.applyClutterLevel("none");
  c.crown_foliage_density_per_m = 0.0;
  c.terrain.bump_components = 0;  // faster; terrain does not affect the count
  const double lambda = 0.1 * 400.0;
  const int runs = 50;
  double sum = 0.0, sum2 = 0.0;
  for (int s = 0; s < runs; ++s) {
    c.seed = s;
    const double n = static_cast<double>(ForestWorld::generate(c).trees().size());
    sum += n;
    sum2 += n * n;
  }
  const double mean = sum / runs;
  const double var = sum2 / runs - mean * mean;
  EXPECT_NEAR(mean, lambda, 4.0 * std::sqrt(lambda / runs));  // ~4 sigma
  EXPECT_GT(var, 0.4 * lambda);
  EXPECT_LT(var, 2.0 * lambda);
}

TEST(ForestWorld, AlleyIsFreeOfTrunksAndClutterAndWideEnough) {
  for (int seed = 0; seed < 5; ++seed) {
    ForestConfig c = smallConfig(seed, "alley");
    c.density_trees_per_m2 = 0.3;
    c.alley_width_m = 2.8;
    c.applyClutterLevel("high");
    const ForestWorld w = ForestWorld::generate(c);
    ASSERT_GT(w.trees().size(), 50u);
    const double yc = 0.5 * c.size_y_m;
    double closest = 1e9;
    for (const TreeTruth& t : w.trees()) {
      // Stem surface at the ground and at breast height stays outside the alley.
      const double r = 0.5 * t.dbh_m * (1.0 + t.ellipticity) * 1.15;
      closest = std::min(closest, std::abs(t.position.y() - yc) - r);
      closest = std::min(closest, std::abs(t.breast_height_center.y() - yc) - r);
    }
    EXPECT_GE(closest, 0.5 * 2.8 - 1e-9) << "seed " << seed;
    const mapping::GridMap g = w.groundTruthMap(0.1);
    const mapping::Layer& obstacle = g.get("obstacle");
    for (int iy = 0; iy < g.cellsY(); ++iy) {
      const double y = g.position(mapping::CellIndex(0, iy)).y();
      if (std::abs(y - yc) >= 1.4) continue;
      for (int ix = 0; ix < g.cellsX(); ++ix) ASSERT_EQ(obstacle(iy, ix), 0.0f) << "obstacle in alley at y=" << y;
    }
  }
}

TEST(ForestWorld, ClearingIsFree) {
  ForestConfig c = smallConfig(3, "unstructured");
  c.density_trees_per_m2 = 0.3;
  c.applyClutterLevel("high");
  const ForestWorld w = ForestWorld::generate(c);
  const mapping::GridMap g = w.groundTruthMap(0.1);
  for (const TreeTruth& t : w.trees()) {
    const bool inside = std::abs(t.position.x() - 15.0) < 5.0 && std::abs(t.position.y() - 15.0) < 5.0;
    EXPECT_FALSE(inside);
  }
  int cells = 0;
  for (int iy = 0; iy < g.cellsY(); ++iy)
    for (int ix = 0; ix < g.cellsX(); ++ix) {
      const Eigen::Vector2d p = g.position(mapping::CellIndex(ix, iy));
      if (std::abs(p.x() - 15.0) < 5.0 && std::abs(p.y() - 15.0) < 5.0) {
        ++cells;
        EXPECT_EQ(g.get("obstacle")(iy, ix), 0.0f);
      }
    }
  EXPECT_EQ(cells, 100 * 100);
  // Outside the clearing, a dense stand has trunks.
  EXPECT_GT(w.trees().size(), 150u);
}

TEST(ForestWorld, GroundTruthMapLayers) {
  ForestConfig c = smallConfig(5, "alley");
  const ForestWorld w = ForestWorld::generate(c);
  const mapping::GridMap g = w.groundTruthMap(0.05);
  for (const char* name : {"terrain_height", "surface_class", "trunk_diameter", "tree_id", "obstacle", "object_height", "bush"})
    EXPECT_TRUE(g.has(name)) << name;
  // Terrain layer equals the height function at cell centres.
  const Eigen::Vector2d p = g.position(mapping::CellIndex(123, 77));
  EXPECT_NEAR(g.at("terrain_height", mapping::CellIndex(123, 77)), w.terrainHeight(p.x(), p.y()), 1e-5);
  // The cell at each trunk's breast-height centre is a trunk cell with that tree's DBH.
  ASSERT_FALSE(w.trees().empty());
  for (const TreeTruth& t : w.trees()) {
    mapping::CellIndex idx;
    if (!g.index(t.breast_height_center.head<2>(), idx)) continue;
    EXPECT_EQ(g.at("surface_class", idx), static_cast<float>(SurfaceClass::Trunk));
    EXPECT_FLOAT_EQ(g.at("trunk_diameter", idx), static_cast<float>(t.dbh_m));
    EXPECT_EQ(g.at("obstacle", idx), 1.0f);
  }
  // Stem geometry: DBH within the configured range, taper, lean bounded.
  for (const TreeTruth& t : w.trees()) {
    EXPECT_GE(t.dbh_m, 2.0 * c.trunk_radius_min_m);
    EXPECT_LE(t.dbh_m, 2.0 * c.trunk_radius_max_m);
    EXPECT_LT(t.stem_radius_m.back(), t.stem_radius_m[3]);
    EXPECT_LE(t.lean_rad, c.max_lean_deg * M_PI / 180.0 + 1e-12);
    EXPECT_NEAR(t.base_z, w.terrainHeight(t.position.x(), t.position.y()), 1e-12);
  }
  EXPECT_NO_THROW(w.groundTruthJson());
  EXPECT_NE(w.groundTruthJson().find("\"trees\""), std::string::npos);
}

TEST(ForestWorld, TerrainGradientMatchesFiniteDifferences) {
  ForestConfig c = smallConfig(11);
  c.terrain.slope_deg = 10.0;
  c.terrain.ditch_count = 3;
  const ForestWorld w = ForestWorld::generate(c);
  for (double x = 1.0; x < 29.0; x += 2.7)
    for (double y = 1.0; y < 29.0; y += 3.1) {
      const double e = 1e-5;
      const Eigen::Vector2d g = w.terrain().gradient(x, y);
      EXPECT_NEAR(g.x(), (w.terrainHeight(x + e, y) - w.terrainHeight(x - e, y)) / (2 * e), 1e-5);
      EXPECT_NEAR(g.y(), (w.terrainHeight(x, y + e) - w.terrainHeight(x, y - e)) / (2 * e), 1e-5);
      EXPECT_LE(g.norm(), w.terrain().lipschitz() + 1e-9);
    }
  EXPECT_NEAR(w.terrainHeight(15.0, 15.0), 0.0, 1e-12);
  // The separable grid sampling equals the pointwise function.
  const std::vector<double> grid = w.terrain().sampleGrid({-1.0, 2.0}, 0.37, 50, 40);
  for (int j = 0; j < 40; j += 7)
    for (int i = 0; i < 50; i += 9)
      EXPECT_NEAR(grid[static_cast<std::size_t>(j * 50 + i)], w.terrainHeight(-1.0 + 0.37 * i, 2.0 + 0.37 * j), 1e-12);
}

TEST(ForestWorld, ClutterLevels) {
  ForestConfig c = smallConfig(2);
  c.applyClutterLevel("none");
  const ForestWorld none = ForestWorld::generate(c);
  EXPECT_TRUE(none.logs().empty());
  EXPECT_TRUE(none.bushes().empty());
  EXPECT_TRUE(none.stumps().empty());
  EXPECT_TRUE(none.branches().empty());
  c.applyClutterLevel("high");
  const ForestWorld high = ForestWorld::generate(c);
  EXPECT_GT(high.logs().size(), 2u);
  EXPECT_GT(high.bushes().size(), 20u);
  EXPECT_GT(high.stumps().size(), 5u);
  EXPECT_GT(high.rocks().size(), 2u);
  EXPECT_GT(high.branches().size(), high.trees().size());
  EXPECT_THROW(c.applyClutterLevel("lots"), InvalidArgument);
}

TEST(ForestWorld, ConfigValidationNamesTheField) {
  const auto expectError = [](const std::function<void(ForestConfig&)>& edit, const std::string& field) {
    ForestConfig c;
    edit(c);
    try {
      c.validate();
      ADD_FAILURE() << "no error for " << field;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  expectError([](ForestConfig& c) { c.alley_width_m = 2.0; }, "alley_width_m");
  expectError([](ForestConfig& c) { c.layout = "grid"; }, "layout");
  expectError([](ForestConfig& c) { c.density_trees_per_m2 = -0.1; }, "density_trees_per_m2");
  expectError([](ForestConfig& c) { c.size_x_m = 0.0; }, "size_x_m");
  expectError([](ForestConfig& c) { c.trunk_radius_min_m = 0.3; }, "trunk_radius_min_m");
  expectError([](ForestConfig& c) { c.terrain.slope_deg = 80.0; }, "slope_deg");
  expectError([](ForestConfig& c) { c.layout = "unstructured"; c.clearing_size_m = 50.0; }, "clearing_size_m");
  EXPECT_THROW(ForestWorld::generate([] { ForestConfig c; c.seed = -1; return c; }()), InvalidArgument);
}

TEST(ForestWorld, ConfigYamlRoundTrip) {
  ForestConfig c;
  c.density_trees_per_m2 = 0.05;
  c.layout = "unstructured";
  c.terrain.slope_deg = 12.5;
  c.seed = 42;
  const ForestConfig d = configFromYaml<ForestConfig>(configToYaml(c));
  EXPECT_EQ(d.density_trees_per_m2, 0.05);
  EXPECT_EQ(d.layout, "unstructured");
  EXPECT_EQ(d.terrain.slope_deg, 12.5);
  EXPECT_EQ(d.seed, 42);
  EXPECT_THROW(configFromYaml<ForestConfig>("densty_trees_per_m2: 0.1\n"), InvalidArgument);
}
