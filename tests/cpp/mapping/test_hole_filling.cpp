#include <gtest/gtest.h>

#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/mapping/hole_filling.hpp"

using namespace sylva;
using namespace sylva::mapping;

TEST(HoleFilling, FillsSmallHolesFromTheRimAndLeavesLargeOnesUnknown) {
  GridMap g({0, 0}, 0.1, 40, 20);
  Layer& z = g.add("elevation", 0.0f);
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 40; ++x) z(y, x) = 0.01f * static_cast<float>(x);  // a gentle ramp
  // A 3 x 3 hole (an occlusion shadow) and a 16 x 16 unseen area.
  for (int y = 5; y < 8; ++y)
    for (int x = 5; x < 8; ++x) g.get("elevation")(y, x) = kUnknown;
  for (int y = 2; y < 18; ++y)
    for (int x = 20; x < 36; ++x) g.get("elevation")(y, x) = kUnknown;
  HoleFillingConfig cfg;
  cfg.max_distance_m = 0.3;
  const std::size_t filled = fillHoles(g, "elevation", cfg);
  const Layer& out = g.get("elevation");
  for (int y = 5; y < 8; ++y)
    for (int x = 5; x < 8; ++x) {
      ASSERT_FALSE(std::isnan(out(y, x)));
      EXPECT_NEAR(out(y, x), 0.01f * static_cast<float>(x), 0.011f);
      EXPECT_EQ(g.get("elevation_filled")(y, x), 1.0f);
    }
  EXPECT_TRUE(std::isnan(out(10, 28)));  // the middle of the large area stays unknown
  EXPECT_FALSE(std::isnan(out(10, 20)));  // its rim is filled up to 0.3 m in
  EXPECT_TRUE(std::isnan(out(10, 23)));
  EXPECT_EQ(g.get("elevation_filled")(0, 0), 0.0f);
  EXPECT_GT(filled, 9u);
}

TEST(HoleFilling, DisabledAndInvalidConfig) {
  GridMap g({0, 0}, 0.1, 5, 5);
  g.add("elevation", 1.0f);
  g.get("elevation")(2, 2) = kUnknown;
  HoleFillingConfig off;
  off.max_distance_m = 0.0;
  EXPECT_EQ(fillHoles(g, "elevation", off), 0u);
  EXPECT_TRUE(std::isnan(g.get("elevation")(2, 2)));
  HoleFillingConfig bad;
  bad.min_known_neighbours = 9;
  EXPECT_THROW(fillHoles(g, "elevation", bad), InvalidArgument);
  EXPECT_THROW(fillHoles(g, "missing", HoleFillingConfig()), InvalidArgument);
}

TEST(HoleFilling, CoarseCellsStillGetOneRing) {
  // 1 m cells (airborne maps) with the default 0.5 m reach: a single missing cell enclosed by
  // known ground is filled (floor(0.5 / 1.0) = 0 passes would fill nothing), while a
  // 3 x 3 gap keeps its middle unknown (one ring only).
  GridMap g({0, 0}, 1.0, 12, 8);
  Layer& z = g.add("elevation", 2.0f);
  z(2, 2) = kUnknown;
  for (int y = 3; y < 6; ++y)
    for (int x = 7; x < 10; ++x) z(y, x) = kUnknown;
  const std::size_t filled = fillHoles(g, "elevation", HoleFillingConfig());
  const Layer& out = g.get("elevation");
  EXPECT_FLOAT_EQ(out(2, 2), 2.0f);
  EXPECT_FALSE(std::isnan(out(3, 7)));
  EXPECT_TRUE(std::isnan(out(4, 8)));
  EXPECT_EQ(filled, 9u);
}
