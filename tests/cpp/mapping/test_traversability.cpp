#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mapping/map_corrections.hpp"
#include "sylva/mapping/occupancy.hpp"
#include "sylva/mapping/traversability.hpp"

using namespace sylva;
using namespace sylva::mapping;

namespace {

constexpr double kDeg = M_PI / 180.0;

GridMap planeMap(double slope_deg, int n = 40, double res = 0.1) {
  GridMap g({0, 0}, res, n, n);
  Layer& e = g.add("elevation", 0.0f);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const Eigen::Vector2d p = g.position(CellIndex(x, y));
      // Slope along a diagonal direction, so both x and y vary.
      e(y, x) = static_cast<float>(std::tan(slope_deg * kDeg) * (0.6 * p.x() + 0.8 * p.y()) + 100.0);
    }
  return g;
}

struct Tree {
  Eigen::Vector2d centre;
  double radius_m;
};

// Synthetic stand: 15 deg slope with bumps and noise, trunks as 3 m columns.
GridMap forest(std::vector<Tree>& trees, bool hollow_trunks, double res = 0.1) {
  const int n = static_cast<int>(std::lround(20.0 / res));
  GridMap g({0, 0}, res, n, n);  // 20 m x 20 m (the target cells are 0.1 m)
  Layer& e = g.add("elevation");
  std::mt19937 rng(42);
  std::normal_distribution<double> noise(0.0, 0.01);
  const double slope = std::tan(15.0 * kDeg);
  auto ground = [&](const Eigen::Vector2d& p) {
    return slope * p.x() + 0.06 * std::sin(p.x() * 4.2) * std::cos(p.y() * 3.1) + 0.04 * std::sin(1.7 * p.y());
  };
  trees.clear();
  std::uniform_real_distribution<double> u(1.5, 18.5), ur(0.1, 0.3);
  while (trees.size() < 25) {
    Tree t{{u(rng), u(rng)}, ur(rng)};
    bool ok = true;
    for (const Tree& o : trees) ok = ok && (o.centre - t.centre).norm() > o.radius_m + t.radius_m + 1.0;
    if (ok) trees.push_back(t);
  }
  for (int y = 0; y < g.cellsY(); ++y)
    for (int x = 0; x < g.cellsX(); ++x) {
      const Eigen::Vector2d p = g.position(CellIndex(x, y));
      double z = ground(p) + noise(rng);
      for (const Tree& t : trees) {
        const double d = (p - t.centre).norm();
        if (d <= t.radius_m) {
          z = ground(t.centre) + 3.0;
          // A scanner sees the bark, not the inside: leave the inner cells unknown.
          if (hollow_trunks && d < t.radius_m - 0.1) z = NAN;
        }
      }
      e(y, x) = static_cast<float>(z);
    }
  return g;
}

void checkForestTargets(bool hollow, double res = 0.1) {
  std::vector<Tree> trees;
  GridMap g = forest(trees, hollow, res);
  Traversability trav;
  trav.compute(g);
  Occupancy().compute(g);
  const Layer& occ = g.get("occupancy");
  std::size_t trunk = 0, trunk_obstacle = 0, open = 0, open_free = 0;
  for (int y = 0; y < g.cellsY(); ++y)
    for (int x = 0; x < g.cellsX(); ++x) {
      const Eigen::Vector2d p = g.position(CellIndex(x, y));
      double clearance = 1e9;
      bool in_trunk = false;
      for (const Tree& t : trees) {
        const double d = (p - t.centre).norm();
        in_trunk = in_trunk || d <= t.radius_m;
        clearance = std::min(clearance, d - t.radius_m);
      }
      if (in_trunk) {
        ++trunk;
        trunk_obstacle += occ(y, x) == 1.0f ? 1u : 0u;
        // Obstacle by geometry, not just by the unknown rule of the occupancy.
        EXPECT_LT(g.get("traversability")(y, x), 0.5f);
      } else if (clearance > 0.8 + res) {  // beyond the patch radius + step windows
        ++open;
        open_free += occ(y, x) == 0.0f ? 1u : 0u;
      }
    }
  ASSERT_GT(trunk, 50u);
  ASSERT_GT(static_cast<double>(open), 0.5 * g.cellsX() * g.cellsY());
  EXPECT_GE(static_cast<double>(trunk_obstacle) / static_cast<double>(trunk), 0.99);
  EXPECT_GE(static_cast<double>(open_free) / static_cast<double>(open), 0.98);
}

}  // namespace

TEST(Traversability, FlatGroundIsFullyTraversable) {
  GridMap g = planeMap(0.0);
  const TraversabilityResult r = Traversability().compute(g);
  EXPECT_EQ(r.cells, g.cellCount());
  EXPECT_EQ(r.cells_known, g.cellCount());
  for (const char* name : {"slope", "roughness", "step_height"}) {
    EXPECT_LT(g.get(name).cwiseAbs().maxCoeff(), 1e-4f) << name;
  }
  EXPECT_NEAR(g.get("traversability").minCoeff(), 1.0f, 1e-5f);
}

TEST(Traversability, SlopeOfAPlaneIsItsInclination) {
  for (double deg : {5.0, 15.0, 20.0, 35.0}) {
    GridMap g = planeMap(deg);
    Traversability().compute(g);
    const Layer& slope = g.get("slope");
    const Layer& rough = g.get("roughness");
    for (int y = 0; y < g.cellsY(); ++y)
      for (int x = 0; x < g.cellsX(); ++x) {
        ASSERT_NEAR(slope(y, x), deg * kDeg, 1e-3) << deg << " deg at " << x << "," << y;
        ASSERT_LT(rough(y, x), 2e-3f);
      }
    // A smooth plane has no cell above the critical step, so the second pass (Wermelinger)
    // leaves no step: only the slope term lowers the score.
    const float t = g.get("traversability")(20, 20);
    EXPECT_EQ(g.get("step_height")(20, 20), 0.0f);
    const double expected = 0.2 * std::max(0.0, 1.0 - deg / 30.0) + 0.8;
    EXPECT_NEAR(t, expected, 1e-4);
    if (deg <= 20.0) {
      EXPECT_GT(t, 0.5f) << deg;  // the chassis handles moderate slopes
    }
  }
}

TEST(Traversability, RoughnessIsTheStdDevAboutThePlane) {
  GridMap g({0, 0}, 0.1, 30, 30);
  Layer& e = g.add("elevation");
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 30; ++x) e(y, x) = ((x + y) % 2 == 0) ? 0.05f : -0.05f;  // checkerboard +-5 cm
  Traversability().compute(g);
  // Mean 0 ~ plane z = const; residuals +-0.05 -> std-dev ~0.05 (n/(n-1) correction).
  EXPECT_NEAR(g.get("roughness")(15, 15), 0.05 * std::sqrt(29.0 / 28.0), 2e-3);
  EXPECT_NEAR(g.get("slope")(15, 15), 0.0, 0.05);
}

TEST(Traversability, StepLedgeIsAnObstacleNearItsEdgeOnly) {
  GridMap g({0, 0}, 0.1, 60, 30);
  Layer& e = g.add("elevation");
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 60; ++x) e(y, x) = x < 30 ? 0.0f : 0.5f;
  Traversability().compute(g);
  Occupancy().compute(g);
  const Layer& occ = g.get("occupancy");
  EXPECT_EQ(occ(15, 29), 1.0f);
  EXPECT_EQ(occ(15, 30), 1.0f);
  EXPECT_EQ(occ(15, 10), 0.0f);
  EXPECT_EQ(occ(15, 50), 0.0f);
  EXPECT_NEAR(g.get("step_height")(15, 30), 0.5f, 1e-5f);
}

TEST(Traversability, SingleSpikeIsDampedBySecondPass) {
  GridMap g = planeMap(0.0);
  g.get("elevation")(20, 20) += 0.45f;  // one cell, just over the critical step
  TraversabilityConfig c;
  c.step_first_radius_m = 0.1;  // 4-neighbourhood: 5 cells exceed
  c.step_critical_cells = 10;
  Traversability(c).compute(g);
  // 5 cells above critical out of 10 needed: the step is halved.
  EXPECT_NEAR(g.get("step_height")(20, 20), 0.5 * 0.45, 1e-4);
}

TEST(Traversability, TrunksAreObstaclesAndOpenGroundIsFree) { checkForestTargets(false); }

// At 0.2 m cells (the CI mission stand) the default 0.15 m first step window would hold only
// the centre cell, so no step would ever be seen and no trunk would be an obstacle.
TEST(Traversability, TrunksAreObstaclesAtCoarseCells) { checkForestTargets(false, 0.2); }

TEST(Traversability, HollowTrunksWithUnknownInsideAreStillObstacles) { checkForestTargets(true); }

TEST(Traversability, UnknownPolicies) {
  GridMap base = planeMap(0.0, 30);
  for (int y = 10; y < 20; ++y)
    for (int x = 10; x < 20; ++x) base.get("elevation")(y, x) = NAN;  // 1 m x 1 m hole
  {
    GridMap g = base;
    TraversabilityConfig c;
    c.unknown_policy = "obstacle";
    Traversability(c).compute(g);
    EXPECT_EQ(g.get("traversability")(15, 15), 0.0f);
    EXPECT_EQ(g.get("traversability")(15, 8), 0.0f);  // patch reaches into the hole
    EXPECT_GT(g.get("traversability")(15, 5), 0.99f);
  }
  {
    GridMap g = base;
    TraversabilityConfig c;
    c.unknown_policy = "free";
    Traversability(c).compute(g);
    EXPECT_EQ(g.get("traversability")(15, 15), 1.0f);
    EXPECT_GT(g.get("traversability")(15, 10), 0.99f);  // evaluated from its known neighbours
    EXPECT_TRUE(std::isnan(g.get("slope")(15, 15)));
  }
  {
    GridMap g = base;
    Traversability().compute(g);  // default "ignore", min_known_fraction 0.5
    EXPECT_TRUE(std::isnan(g.get("traversability")(15, 15)));
    EXPECT_TRUE(std::isnan(g.get("traversability")(15, 10)));  // hole's edge cell: 12 of 29 known
    EXPECT_GT(g.get("traversability")(15, 9), 0.99f);          // beside the hole: 17 of 29 known
    EXPECT_GT(g.get("traversability")(15, 5), 0.99f);
    Occupancy().compute(g);
    EXPECT_EQ(g.get("occupancy")(15, 15), 1.0f);  // unknown is an obstacle for planners
  }
}

TEST(Traversability, DeterministicAndRepeatable) {
  std::vector<Tree> trees;
  GridMap a = forest(trees, true);
  GridMap b = a;
  Traversability().compute(a);
  Traversability().compute(b);
  for (const char* name : {"slope", "roughness", "step_height", "traversability"}) {
    EXPECT_EQ(std::memcmp(a.get(name).data(), b.get(name).data(), sizeof(float) * a.cellCount()), 0) << name;
  }
}

TEST(Traversability, CorrectionsSurviveRecomputation) {
  GridMap g = planeMap(0.0);
  g.setGeoOrigin({1000.0, 2000.0, 300.0});
  // A false obstacle (a bush) in the middle.
  for (int y = 18; y < 22; ++y)
    for (int x = 18; x < 22; ++x) g.get("elevation")(y, x) += 1.0f;
  MapCorrections corr;
  // Source coordinates: the map's (1.5..2.5) square shifted by the geo origin.
  corr.add(Polygon2({{1001.5, 2001.5}, {1002.5, 2001.5}, {1002.5, 2002.5}, {1001.5, 2002.5}}),
           CorrectionMode::Traversable, "bush");
  corr.add(Polygon2({{1000.0, 2000.0}, {1000.32, 2000.0}, {1000.32, 2000.32}, {1000.0, 2000.32}}),
           CorrectionMode::NotTraversable);
  const TraversabilityResult r = Traversability().compute(g, &corr);
  EXPECT_EQ(r.corrected_cells, 100u + 9u);
  EXPECT_EQ(g.get("traversability")(20, 20), 1.0f);
  EXPECT_EQ(g.get("traversability")(1, 1), 0.0f);
  // A new elevation (new cloud) with the bush moved a little: the correction still applies.
  g.get("elevation")(19, 17) += 1.0f;
  Traversability().compute(g, &corr);
  EXPECT_EQ(g.get("traversability")(19, 17), 1.0f);
  Traversability().compute(g);
  EXPECT_LT(g.get("traversability")(20, 20), 0.5f);  // without them the false obstacle is back
}

TEST(Traversability, ConfigYamlAndValidation) {
  TraversabilityConfig c;
  c.critical_step_m = 0.35;
  c.unknown_policy = "obstacle";
  const TraversabilityConfig back = configFromYaml<TraversabilityConfig>(configToYaml(c));
  EXPECT_EQ(back.critical_step_m, 0.35);
  EXPECT_EQ(back.unknownPolicy(), UnknownPolicy::Obstacle);
  auto bad = [](auto mutate) {
    TraversabilityConfig x;
    mutate(x);
    return x;
  };
  EXPECT_THROW(bad([](auto& x) { x.patch_radius_m = 0; }).validate(), InvalidArgument);
  EXPECT_THROW(bad([](auto& x) { x.unknown_policy = "maybe"; }).validate(), InvalidArgument);
  EXPECT_THROW(bad([](auto& x) { x.weight_step = x.weight_slope = 0; }).validate(), InvalidArgument);
  EXPECT_THROW(bad([](auto& x) { x.min_known_fraction = 1.5; }).validate(), InvalidArgument);
  EXPECT_THROW(bad([](auto& x) { x.critical_slope_deg = 120; }).validate(), InvalidArgument);
  EXPECT_THROW(bad([](auto& x) { x.step_critical_cells = 0; }).validate(), InvalidArgument);
  try {
    bad([](auto& x) { x.critical_step_m = -1; }).validate();
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("critical_step_m"), std::string::npos);
  }
  GridMap g({0, 0}, 0.1, 5, 5);
  EXPECT_THROW(Traversability().compute(g), InvalidArgument);  // no elevation layer
}

TEST(Traversability, CoarseMapsStillGetAPlaneFit) {
  // At 1 m cells the paper's 0.3 m patch holds only the centre cell; the patch is widened
  // to the 3 x 3 neighbourhood so that an airborne DTM gets slope and traversability.
  GridMap g = planeMap(10.0, 20, 1.0);
  Traversability().compute(g);
  const float slope = g.get("slope")(10, 10);
  ASSERT_FALSE(std::isnan(slope));
  EXPECT_NEAR(static_cast<double>(slope), 10.0 * kDeg, 1e-3);
  EXPECT_FALSE(std::isnan(g.get("traversability")(10, 10)));
}
