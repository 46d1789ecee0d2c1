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
