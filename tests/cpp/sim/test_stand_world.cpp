// ForestWorld::fromStand: a world from given trees, stumps, logs and a terrain node grid, and
// the errors of a bad description; the simulated machine standing on its height field.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "sylva/core/error.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/handheld_walk.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;
using namespace sylva::sim;

namespace {

// A 30 x 20 m grid at 0.5 m from (100, 200): a 10 % slope along x plus a bump.
TerrainGrid slopedGrid() {
  TerrainGrid g;
  g.origin_m = {100.0, 200.0};
  g.resolution_m = 0.5;
  g.nodes_x = 61;
  g.nodes_y = 41;
  for (int j = 0; j < g.nodes_y; ++j)
    for (int i = 0; i < g.nodes_x; ++i) {
      const double x = i * g.resolution_m, y = j * g.resolution_m;
      g.heights_m.push_back(0.1 * x + 0.3 * std::exp(-((x - 20) * (x - 20) + (y - 10) * (y - 10)) / 8.0));
    }
  return g;
}

StandDescription smallStand() {
  StandDescription s;
  s.terrain = slopedGrid();
  StandTree straight;
  straight.base = {110.0, 210.0, 1.0};
  straight.dbh_m = 0.4;
  straight.height_m = 20.0;
  s.trees.push_back(straight);
  StandTree curved;
  curved.base = {120.0, 205.0, 2.0};
  curved.dbh_m = 0.3;
  curved.height_m = 18.0;
  for (double h = 1.0; h <= 18.0; h += 1.0) curved.axis.push_back(curved.base + Eigen::Vector3d(0.05 * h, 0.002 * h * h, h));
  curved.lean_rad = 0.05;  // recorded as given with an axis
  s.trees.push_back(curved);
  s.stumps.push_back(StumpTruth{7, {105.0, 215.0, 0.5}, 0.2, 0.4});
  s.logs.push_back(LogTruth{9, {112.0, 202.0, 1.3}, {116.0, 203.0, 1.7}, 0.15});
  return s;
}

std::string errorOf(const StandDescription& s) {
  try {
    ForestWorld::fromStand(s);
  } catch (const InvalidArgument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(TerrainGrid, BilinearHeightGradientAndBound) {
  const TerrainGrid g = slopedGrid();
  EXPECT_NO_THROW(g.validate());
  // At a node the height is the node's; between nodes the bilinear mean.
  EXPECT_DOUBLE_EQ(g.height(100.0 + 4 * 0.5, 200.0 + 3 * 0.5), g.heights_m[3 * 61 + 4]);
  const double mid = 0.25 * (g.heights_m[3 * 61 + 4] + g.heights_m[3 * 61 + 5] + g.heights_m[4 * 61 + 4] + g.heights_m[4 * 61 + 5]);
  EXPECT_NEAR(g.height(102.25, 201.75), mid, 1e-12);
  // The gradient is the surface's derivative (finite differences inside a cell).
  const double e = 1e-6, x = 109.3, y = 208.1;
  const Eigen::Vector2d grad = g.gradient(x, y);
  EXPECT_NEAR(grad.x(), (g.height(x + e, y) - g.height(x - e, y)) / (2 * e), 1e-6);
  EXPECT_NEAR(grad.y(), (g.height(x, y + e) - g.height(x, y - e)) / (2 * e), 1e-6);
  // The bound holds everywhere (sampled) and is not loose by more than the bump's share.
  double steepest = 0.0;
  for (double xx = 100.1; xx < 130.0; xx += 0.37)
    for (double yy = 200.1; yy < 220.0; yy += 0.41) steepest = std::max(steepest, g.gradient(xx, yy).norm());
  EXPECT_LE(steepest, g.lipschitz());
  EXPECT_LT(g.lipschitz(), 2.0 * steepest);
  // Outside the rectangle: the border's height, flat across it.
  EXPECT_DOUBLE_EQ(g.height(90.0, 210.0), g.height(100.0, 210.0));
  EXPECT_EQ(g.gradient(90.0, 210.0).x(), 0.0);
}

TEST(TerrainGrid, HolesAndBadShapesAreNamed) {
  TerrainGrid g = slopedGrid();
  g.heights_m[5 * 61 + 7] = std::nan("");
  g.heights_m[9 * 61 + 2] = std::nan("");
  try {
    g.validate();
    FAIL() << "a grid with holes passed";
  } catch (const InvalidArgument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("2 hole(s)"), std::string::npos) << m;
    EXPECT_NE(m.find("node (7, 5)"), std::string::npos) << m;
  }
  TerrainGrid short_grid = slopedGrid();
  short_grid.heights_m.pop_back();
  EXPECT_THROW(short_grid.validate(), InvalidArgument);
  TerrainGrid one_row = slopedGrid();
  one_row.nodes_y = 1;
  one_row.heights_m.resize(61);
  EXPECT_THROW(one_row.validate(), InvalidArgument);
  TerrainGrid bad_res = slopedGrid();
  bad_res.resolution_m = 0.0;
  EXPECT_THROW(bad_res.validate(), InvalidArgument);
}

TEST(StandWorld, TreesStumpsLogsAndTerrainAreThere) {
  const StandDescription s = smallStand();
  const ForestWorld w = ForestWorld::fromStand(s);
  EXPECT_EQ(w.standMin(), Eigen::Vector2d(100.0, 200.0));
  EXPECT_EQ(w.standMax(), Eigen::Vector2d(130.0, 220.0));
  ASSERT_EQ(w.trees().size(), 2u);
  ASSERT_EQ(w.stumps().size(), 1u);
  ASSERT_EQ(w.logs().size(), 1u);
  EXPECT_EQ(w.stumps()[0].id, 0);  // ids are the indices
  EXPECT_EQ(w.logs()[0].id, 0);
  // The terrain is the grid's surface: a ray straight down meets it there.
  RayHit hit;
  ASSERT_TRUE(w.raycast({103.3, 212.7, 20.0}, {0, 0, -1}, 50.0, 1, hit));
  EXPECT_NEAR(hit.point.z(), s.terrain.height(103.3, 212.7), 1e-5);
  EXPECT_EQ(hit.surface_class, SurfaceClass::Ground);
  EXPECT_DOUBLE_EQ(w.terrainHeight(103.3, 212.7), s.terrain.height(103.3, 212.7));
  // The straight tree: a horizontal ray at breast height meets the stem at its DBH radius.
  const TreeTruth& a = w.trees()[0];
  EXPECT_NEAR(a.breast_height_center.z(), 2.3, 1e-12);
  ASSERT_TRUE(w.raycast({105.0, 210.0, 2.3}, {1, 0, 0}, 20.0, 1, hit));
  EXPECT_EQ(hit.surface_class, SurfaceClass::Trunk);
  EXPECT_EQ(hit.object_id, 0);
  EXPECT_NEAR(hit.point.x(), 110.0 - 0.2, 1e-6);
  // The taper: the radius at the top is top_radius_fraction of the DBH's.
  EXPECT_NEAR(a.stem_radius_m.back(), 0.2 * s.top_radius_fraction, 1e-12);
  EXPECT_NEAR(a.stem_axis.back().z(), 21.0, 1e-12);
  // The curved tree follows its axis: breast-height centre on it, lean from its tangent.
  const TreeTruth& b = w.trees()[1];
  EXPECT_NEAR(b.breast_height_center.x(), 120.0 + 0.05 * 1.3, 1e-3);
  EXPECT_NEAR(b.breast_height_center.z(), 3.3, 1e-12);
  EXPECT_EQ(b.lean_rad, 0.05);
  ASSERT_TRUE(w.raycast({120.0 + 0.05 * 10 - 3.0, 205.0 + 0.2, 12.0}, {1, 0, 0}, 20.0, 1, hit));
  EXPECT_EQ(hit.object_id, 1);
  // Stump and log where they were given.
  ASSERT_TRUE(w.raycast({105.0, 215.0, 5.0}, {0, 0, -1}, 10.0, 1, hit));
  EXPECT_EQ(hit.surface_class, SurfaceClass::Stump);
  EXPECT_NEAR(hit.point.z(), 0.9, 1e-6);
  ASSERT_TRUE(w.raycast({114.0, 202.5, 5.0}, {0, 0, -1}, 10.0, 1, hit));
  EXPECT_EQ(hit.surface_class, SurfaceClass::Log);
  // Ground truth rasters sit on the stand's rectangle.
  const mapping::GridMap truth = w.groundTruthMap(0.5);
  EXPECT_EQ(truth.minCorner(), Eigen::Vector2d(100.0, 200.0));
}

TEST(StandWorld, BadDescriptionsAreNamed) {
  StandDescription outside = smallStand();
  outside.trees[1].base.x() = 131.0;
  EXPECT_NE(errorOf(outside).find("trees[1].base (131.000000, 205.000000) lies outside the terrain grid"), std::string::npos)
      << errorOf(outside);
  StandDescription log_out = smallStand();
  log_out.logs[0].end_b.y() = 199.0;
  EXPECT_NE(errorOf(log_out).find("logs[0].end_b"), std::string::npos) << errorOf(log_out);
  StandDescription holes = smallStand();
  holes.terrain.heights_m[100] = std::nan("");
  EXPECT_NE(errorOf(holes).find("hole"), std::string::npos);
  StandDescription falling = smallStand();
  falling.trees[1].axis[3].z() = falling.trees[1].axis[2].z();
  EXPECT_NE(errorOf(falling).find("trees[1].axis[3]"), std::string::npos) << errorOf(falling);
  StandDescription thin = smallStand();
  thin.trees[0].dbh_m = 0.0;
  EXPECT_NE(errorOf(thin).find("trees[0].dbh_m"), std::string::npos);
  StandDescription low = smallStand();
  low.trees[0].height_m = 1.5;
  EXPECT_NE(errorOf(low).find("trees[0].height_m"), std::string::npos);
}

TEST(StandWorld, GeneratedWorldsSpanTheirConfiguredSize) {
  ForestConfig c;
  c.size_x_m = 30.0;
  c.size_y_m = 20.0;
  const ForestWorld w = ForestWorld::generate(c);
  EXPECT_EQ(w.standMin(), Eigen::Vector2d(0.0, 0.0));
  EXPECT_EQ(w.standMax(), Eigen::Vector2d(30.0, 20.0));
  EXPECT_EQ(w.terrain().grid(), nullptr);
}

TEST(StandWorld, TheMachineStandsOnTheGridsHeightField) {
  auto w = std::make_shared<const ForestWorld>(ForestWorld::fromStand(smallStand()));
  SimulatedMachineConfig c;
  c.start_x_m = 115.0;
  c.start_y_m = 212.0;
  SimulatedMachine sim(c, machine::HeapKinematicsConfig{}, w);
  sim.run(100);  // 1 s at rest
  const machine::MachineState st = sim.state();
  const Eigen::Vector3d p = st.base_pose.translation;
  EXPECT_NEAR(p.x(), 115.0, 0.5);  // at rest on a 10 % slope it creeps downhill a little
  // The base origin is on the ground below the slewing axis: the grid's height there.
  EXPECT_NEAR(p.z(), w->terrainHeight(p.x(), p.y()), 0.15);
  EXPECT_DOUBLE_EQ(sim.terrainHeight(115.0, 212.0), w->terrainHeight(115.0, 212.0));
  EXPECT_FALSE(sim.lidarIds().empty());
}

TEST(StandWorld, ThePhysicsMeetsTheStemsWhereTheLidarSeesThem) {
  // A stem leaning 20 deg: 3 m up it stands 1.1 m off its base. The machine's trunk geoms
  // follow it (segments up to 6 m).
  StandDescription s = smallStand();
  StandTree leaning;
  leaning.base = {112.0, 214.0, 1.2};
  leaning.dbh_m = 0.5;
  leaning.height_m = 20.0;
  leaning.lean_rad = 20.0 * M_PI / 180.0;
  leaning.lean_azimuth_rad = 0.0;
  s.trees.push_back(leaning);
  auto w = std::make_shared<const ForestWorld>(ForestWorld::fromStand(s));
  SimulatedMachineConfig c;
  c.start_x_m = 120.0;
  c.start_y_m = 214.5;
  const SimulatedMachine sim(c, machine::HeapKinematicsConfig{}, w);
  const std::string xml = sim.mjcf();
  const TreeTruth& t = w->trees()[2];
  std::size_t below_6m = 0;
  for (std::size_t k = 0; k + 1 < t.stem_axis.size(); ++k) {
    ++below_6m;
    if (t.stem_axis[k + 1].z() - t.base_z >= 6.0) break;
  }
  EXPECT_NE(xml.find("fromto"), std::string::npos);
  std::size_t trunks = 0;
  for (std::size_t p = xml.find("name=\"trunk"); p != std::string::npos; p = xml.find("name=\"trunk", p + 1)) ++trunks;
  std::size_t expected = 0;
  for (const TreeTruth& tree : w->trees()) {
    for (std::size_t k = 0; k + 1 < tree.stem_axis.size(); ++k) {
      ++expected;
      if (tree.stem_axis[k + 1].z() - tree.base_z >= 6.0) break;
    }
  }
  EXPECT_EQ(trunks, expected);
  EXPECT_GE(below_6m, 12u);
  EXPECT_EQ(xml.find("name=\"obstacle"), std::string::npos);  // stumps and logs are not in the physics
  // A start whose chassis is clear of the leaning stem's base but not of its lean (the stem
  // reaches x = 112.8 at the chassis's height, 0.8 m off its base) is refused, naming a trunk.
  SimulatedMachineConfig blocked;
  blocked.start_x_m = 115.0;
  blocked.start_y_m = 214.0;
  try {
    SimulatedMachine refused(blocked, machine::HeapKinematicsConfig{}, w);
    FAIL() << "a start in the leaning stem was accepted";
  } catch (const InvalidArgument& e) {
    // The stem named by its tree id and base, where the stand's tree list has it (the
    // segment the chassis meets is centred 0.8 m or more off the base).
    EXPECT_NE(std::string(e.what()).find("the trunk of tree 2 at (112.00, 214.00) (DBH 0.50 m)"), std::string::npos)
        << e.what();
  }
}

TEST(StandWorld, TheGroundTruthNamesTheDescribedStandsFrame) {
  // A described stand lies anywhere in the caller's frame (here from (100, 200)), not in [0, size].
  const ForestWorld w = ForestWorld::fromStand(smallStand());
  const std::string json = w.groundTruthJson(0.5);
  EXPECT_NE(json.find("\"frame\": \"map (x, y in [stand_min, stand_max], z up)\""), std::string::npos) << json.substr(0, 200);
  EXPECT_NE(json.find("\"stand_min\": [100"), std::string::npos) << json.substr(0, 300);
  ForestConfig fc;
  fc.size_x_m = fc.size_y_m = 20.0;
  fc.density_trees_per_m2 = 0.02;
  const std::string generated = ForestWorld::generate(fc).groundTruthJson(0.5);
  EXPECT_NE(generated.find("\"frame\": \"map (x, y in [0, size], z up)\""), std::string::npos);
}

TEST(StandWorld, TheHandheldWalkCoversTheDescribedStand) {
  const ForestWorld w = ForestWorld::fromStand(smallStand());
  const std::vector<Eigen::Vector2d> path = handheldWalkPath(w, HandheldWalkConfig{});
  ASSERT_GT(path.size(), 10u);
  Eigen::Vector2d lo = path.front(), hi = path.front();
  for (const auto& p : path) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  EXPECT_GE(lo.x(), 100.0);
  EXPECT_GE(lo.y(), 200.0);
  EXPECT_LE(hi.x(), 130.0);
  EXPECT_LE(hi.y(), 220.0);
  EXPECT_GT(hi.x() - lo.x(), 15.0);  // it walks the stand, not a corner of it
  EXPECT_EQ(w.alleyPoint(), Eigen::Vector2d(115.0, 210.0));
}
