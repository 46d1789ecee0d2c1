#include <gtest/gtest.h>

#include <cmath>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mapping/occupancy.hpp"

using namespace sylva;
using namespace sylva::mapping;

TEST(Occupancy, ThresholdAndUnknownHandling) {
  GridMap g({0, 0}, 1.0, 5, 1);
  Layer& t = g.add("traversability");
  t << 0.0f, 0.49f, 0.5f, 1.0f, NAN;
  OccupancyResult r = Occupancy().compute(g);
  const Layer& o = g.get("occupancy");
  EXPECT_EQ(o(0, 0), 1.0f);
  EXPECT_EQ(o(0, 1), 1.0f);
  EXPECT_EQ(o(0, 2), 0.0f);  // 0.5 is not below 0.5
  EXPECT_EQ(o(0, 3), 0.0f);
  EXPECT_EQ(o(0, 4), 1.0f);  // default: unknown is an obstacle
  EXPECT_EQ(r.obstacle_cells, 3u);
  EXPECT_EQ(r.free_cells, 2u);
  EXPECT_EQ(r.unknown_input_cells, 1u);
  OccupancyConfig c;
  c.unknown_as = "unknown";
  r = Occupancy(c).compute(g);
  EXPECT_TRUE(std::isnan(g.get("occupancy")(0, 4)));
  EXPECT_EQ(r.unknown_cells, 1u);
  c.unknown_as = "free";
  c.obstacle_below = 0.6;
  Occupancy(c).compute(g);
  EXPECT_EQ(g.get("occupancy")(0, 4), 0.0f);
  EXPECT_EQ(g.get("occupancy")(0, 2), 1.0f);
  EXPECT_EQ(configFromYaml<OccupancyConfig>(configToYaml(c)).obstacle_below, 0.6);
  c.unknown_as = "perhaps";
  EXPECT_THROW(Occupancy{c}, InvalidArgument);
  GridMap empty({0, 0}, 1.0, 2, 2);
  EXPECT_THROW(Occupancy().compute(empty), InvalidArgument);
}

// The operator's word wins over the obstacle layer: a "traversable" polygon frees wall cells
// (a falsely detected wall), "not_traversable" blocks free cells, "unknown" follows
// unknown_as; the wall layer itself stays for display, and cells outside every polygon keep
// the wall rule.
TEST(Occupancy, CorrectionsWinOverTheObstacleLayer) {
  GridMap g({0, 0}, 1.0, 6, 1);
  g.setGeoOrigin({100.0, 200.0, 0.0});  // polygons are in source coordinates
  Layer& t = g.add("traversability");
  t << 1.0f, 1.0f, 1.0f, 1.0f, 1.0f, 0.0f;
  Layer& w = g.add("wall");
  w << 1.0f, 1.0f, 0.0f, 0.0f, 1.0f, 0.0f;
  const Layer wall_before = w;
  MapCorrections c;
  c.add(Polygon2({{100.0, 199.0}, {102.0, 199.0}, {102.0, 201.0}, {100.0, 201.0}}), CorrectionMode::Traversable);  // cells 0, 1
  c.add(Polygon2({{102.0, 199.0}, {103.0, 199.0}, {103.0, 201.0}, {102.0, 201.0}}), CorrectionMode::NotTraversable);  // cell 2
  c.add(Polygon2({{105.0, 199.0}, {106.0, 199.0}, {106.0, 201.0}, {105.0, 201.0}}), CorrectionMode::Unknown);  // cell 5
  OccupancyConfig cfg;
  cfg.unknown_as = "unknown";
  const OccupancyResult r = Occupancy(cfg).compute(g, &c);
  const Layer& o = g.get("occupancy");
  EXPECT_EQ(o(0, 0), 0.0f);  // wall, freed by the operator
  EXPECT_EQ(o(0, 1), 0.0f);
  EXPECT_EQ(o(0, 2), 1.0f);  // free, blocked by the operator
  EXPECT_EQ(o(0, 3), 0.0f);  // untouched free cell
  EXPECT_EQ(o(0, 4), 1.0f);  // untouched wall: still an obstacle
  EXPECT_TRUE(std::isnan(o(0, 5)));
  EXPECT_EQ(r.corrected_cells, 4u);
  EXPECT_EQ(r.forced_obstacle_cells, 1u);
  EXPECT_EQ(r.obstacle_cells, 2u);
  EXPECT_EQ(r.free_cells, 3u);
  EXPECT_EQ(r.unknown_cells, 1u);
  EXPECT_TRUE(g.get("wall") == wall_before);
  // Without corrections the walls decide as before.
  Occupancy(cfg).compute(g);
  EXPECT_EQ(g.get("occupancy")(0, 0), 1.0f);
  EXPECT_EQ(g.get("occupancy")(0, 2), 0.0f);
}
