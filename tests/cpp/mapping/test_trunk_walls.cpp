// Trunks are obstacles whatever the ground estimate does (layer "wall", trunk_walls.cpp):
// clouds whose surfaces are sampled uniformly, with ground returns under and beside the bark.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "sylva/mapping/map_pipeline.hpp"

using namespace sylva;
using namespace sylva::mapping;

namespace {

struct Stand {
  std::vector<Eigen::Vector3d> pts;
  std::mt19937 rng{7};
  std::uniform_real_distribution<double> u{0.0, 1.0};
  std::normal_distribution<double> noise{0.0, 0.01};  // range noise
  double slope = 0.3;  // 30 %, the steep ground the machine walks
  double ground(double x, double) const { return slope * x; }

  /// Ground sampled uniformly everywhere, under trunks too (no occlusion).
  void terrain(double size, double per_m2) {
    const auto n = static_cast<int>(size * size * per_m2);
    for (int i = 0; i < n; ++i) {
      const double x = size * u(rng), y = size * u(rng);
      pts.emplace_back(x, y, ground(x, y) + noise(rng));
    }
  }
  /// Bark of a trunk of diameter d at the ground, tapering to d / 2 at 15 m, leaning `lean`
  /// rad towards +x, sampled uniformly to 15 m above the ground at its axis (the part below
  /// the sloped ground is not sampled).
  void trunk(double x, double y, double d, double lean, double per_m2) {
    const auto n = static_cast<int>(M_PI * d * 15.0 * per_m2);
    for (int i = 0; i < n; ++i) {
      const double h = 15.0 * u(rng), a = 2.0 * M_PI * u(rng), r = 0.5 * d * (1.0 - h / 30.0) + noise(rng);
      const double px = x + std::tan(lean) * h + r * std::cos(a), py = y + r * std::sin(a);
      if (ground(x, y) + h >= ground(px, py)) pts.emplace_back(px, py, ground(x, y) + h);
    }
  }
  /// Bark of a trunk of diameter d, leaning `lean` rad towards +x, seen only where the
  /// azimuth from its axis lies outside `hidden` rad centred on +x (one-sided scanning:
  /// the far side of the stem and the side it leans to), to `height` m; no taper.
  void partlySeenTrunk(double x, double y, double d, double lean, double hidden, double height, double per_m2) {
    const auto n = static_cast<int>(M_PI * d * height * per_m2);
    for (int i = 0; i < n; ++i) {
      const double h = height * u(rng), a = 2.0 * M_PI * u(rng) - M_PI, r = 0.5 * d + noise(rng);
      if (std::fabs(a) < 0.5 * hidden) continue;
      pts.emplace_back(x + std::tan(lean) * h + r * std::cos(a), y + r * std::sin(a), ground(x, y) + h);
    }
  }
  /// Removes the ground returns within radius r of (x, y): a stem standing on the ground
  /// returns none from under it.
  void clearGround(double x, double y, double r) {
    std::vector<Eigen::Vector3d> kept;
    for (const Eigen::Vector3d& p : pts)
      if (std::hypot(p.x() - x, p.y() - y) > r || p.z() > ground(p.x(), p.y()) + 0.05) kept.push_back(p);
    pts.swap(kept);
  }
  /// A bush 1.2 m high with a flat branch 0.3 m above it (the understory is no trunk).
  void bushAndBranch(double x, double y) {
    for (int i = 0; i < 4000; ++i) {
      const double px = x + 0.8 * (u(rng) - 0.5), py = y + 0.8 * (u(rng) - 0.5);
      pts.emplace_back(px, py, ground(px, py) + 1.2 * u(rng));
    }
    for (int i = 0; i < 600; ++i) {
      const double px = x + 1.0 * (u(rng) - 0.5), py = y + 0.3 * (u(rng) - 0.5);
      pts.emplace_back(px, py, ground(x, y) + 1.5);
    }
  }
  PointCloud cloud() const {
    PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
    for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
    return PointCloud(std::move(m));
  }
};

struct TrunkScore {
  bool centre = false;
  double inside = 0.0;  ///< share of the cells whose centre is inside the trunk that are obstacles
};

/// The trunk of diameter d at (x, y) (map frame) in `layer` (cells > 0.5).
TrunkScore score(const GridMap& map, double x, double y, double d, const std::string& layer = "occupancy") {
  const Layer& occ = map.get(layer);
  TrunkScore s;
  int n = 0, hit = 0;
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d c = map.position(CellIndex(ix, iy));
      if ((c - Eigen::Vector2d(x, y)).norm() > 0.5 * d) continue;
      ++n;
      hit += occ(iy, ix) > 0.5f;
    }
  CellIndex centre;
  EXPECT_TRUE(map.index(Eigen::Vector2d(x, y), centre));
  s.centre = occ(centre.y(), centre.x()) > 0.5f;
  s.inside = n > 0 ? static_cast<double>(hit) / n : 0.0;
  return s;
}

}  // namespace

TEST(TrunkWalls, UniformlySampledTrunksOnASlopeAreObstaclesInside) {
  Stand st;
  st.terrain(12.0, 1500.0);
  const std::vector<std::array<double, 4>> trunks = {
      {{3.0, 3.0, 0.25, 0.0}}, {{8.0, 3.0, 0.45, 0.05}}, {{3.0, 8.0, 0.6, 0.08}}, {{8.5, 8.5, 0.7, 0.0}}};
  for (const auto& t : trunks) st.trunk(t[0], t[1], t[2], t[3], 1500.0);
  MapPipelineConfig cfg;
  const MapPipelineResult r = MapPipeline(cfg).run(st.cloud());
  ASSERT_TRUE(r.map.has("wall"));
  EXPECT_GT(r.elevation.wall_cells, 0u);
  for (const auto& t : trunks) {
    const TrunkScore s = score(r.map, t[0], t[1], t[2]);
    EXPECT_TRUE(s.centre) << "trunk at " << t[0] << ", " << t[1];
    EXPECT_GE(s.inside, 0.9) << "trunk at " << t[0] << ", " << t[1];
  }
  const Eigen::Vector2d open(6.0, 6.0);
  EXPECT_NEAR(static_cast<double>(r.map.atPosition("elevation", open)) + r.map.geoOrigin().z(), st.ground(6.05, 6.05),
              0.05);
  EXPECT_LT(r.map.atPosition("occupancy", open), 0.5f);
}

TEST(TrunkWalls, UnderstoryAndOpenGroundAreNoWalls) {
  Stand st;
  st.terrain(8.0, 1500.0);
  st.bushAndBranch(4.0, 4.0);
  const MapPipelineResult r = MapPipeline(MapPipelineConfig{}).run(st.cloud());
  EXPECT_EQ(r.elevation.wall_cells, 0u);
  EXPECT_EQ(r.occupancy.forced_obstacle_cells, 0u);
}

TEST(TrunkWalls, OccupancyObstacleLayerCanBeTurnedOff) {
  Stand st;
  st.terrain(8.0, 1500.0);
  st.trunk(4.0, 4.0, 0.6, 0.0, 1500.0);
  MapPipelineConfig cfg;
  cfg.occupancy.obstacle_layer = "";
  const MapPipelineResult r = MapPipeline(cfg).run(st.cloud());
  EXPECT_TRUE(r.map.has("wall"));
  EXPECT_EQ(r.occupancy.forced_obstacle_cells, 0u);
}

// A stem leaning 20 deg crosses each 0.1 m column over 0.27 m of height: no column holds the
// 0.5 m run of a wall, and its breast-height section stands 0.47 m beside its base. The
// staircase of its runs makes the whole section an obstacle, and nothing beside it.
TEST(TrunkWalls, LeaningTrunksAreObstaclesAtBreastHeight) {
  Stand s;
  s.slope = 0.1;
  s.terrain(8.0, 1500.0);
  const double lean = 20.0 * M_PI / 180.0, d = 0.25;
  s.trunk(3.0, 4.0, d, lean, 1500.0);
  s.bushAndBranch(6.0, 2.0);
  const PointCloud cloud = s.cloud();
  const double bx = 3.0 + std::tan(lean) * 1.3, by = 4.0;  // the section at breast height
  MapPipelineConfig off;
  off.elevation.wall_max_lean_deg = 0.0;
  const MapPipelineResult before = MapPipeline(off).run(cloud);
  const TrunkScore free_trunk = score(before.map, bx - cloud.origin().x(), by - cloud.origin().y(), d);
  EXPECT_FALSE(free_trunk.centre && free_trunk.inside >= 0.5);  // the failure the staircase fixes
  const MapPipelineResult r = MapPipeline(MapPipelineConfig()).run(cloud);
  const TrunkScore t = score(r.map, bx - cloud.origin().x(), by - cloud.origin().y(), d);
  EXPECT_TRUE(t.centre);
  EXPECT_GE(t.inside, 0.5);
  EXPECT_GT(r.elevation.wall_leaning_cells, 0u);
  // Open ground and the bush stay free of walls.
  const Layer& wall = r.map.get("wall");
  for (const Eigen::Vector2d& p : {Eigen::Vector2d(1.0, 1.0), Eigen::Vector2d(6.0, 2.0), Eigen::Vector2d(6.0, 6.5)}) {
    CellIndex c;
    ASSERT_TRUE(r.map.index(p - cloud.origin().head<2>(), c));
    EXPECT_EQ(wall(c.y(), c.x()), 0.0f) << p.transpose();
  }
}

// A stem seen over 220 deg of its circumference (the side it leans to never seen) on flat
// ground without returns under it: the walls cover only the seen arc, and the upper bark,
// leaning over the unseen inside, holds the lowest returns of the inside cells, which are no
// ground. The cross-section is fitted on the seen arc and the whole disc is wall.
TEST(TrunkWalls, PartlySeenLeaningStemIsAWallOverItsWholeSection) {
  for (const double d : {0.3, 0.45}) {
    Stand s;
    s.slope = 0.0;
    s.terrain(8.0, 600.0);
    const double x = 4.0, y = 4.0, lean = 4.0 * M_PI / 180.0;
    s.clearGround(x, y, 0.5 * d + 0.02);
    s.partlySeenTrunk(x, y, d, lean, 140.0 * M_PI / 180.0, 4.0, 600.0);
    const PointCloud cloud = s.cloud();
    const MapPipelineResult r = MapPipeline(MapPipelineConfig()).run(cloud);
    EXPECT_GE(r.elevation.stems_fitted, 1u) << "d = " << d;
    const double bx = x + std::tan(lean) * 0.5;  // the section in the fit's band
    for (const char* layer : {"wall", "occupancy"}) {
      const TrunkScore t = score(r.map, bx - cloud.origin().x(), y - cloud.origin().y(), d, layer);
      EXPECT_TRUE(t.centre) << layer << ", d = " << d;
      EXPECT_GE(t.inside, 0.9) << layer << ", d = " << d;
    }
  }
}
