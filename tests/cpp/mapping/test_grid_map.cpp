#include <gtest/gtest.h>

#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/mapping/grid_map.hpp"

using namespace sylva;
using namespace sylva::mapping;

TEST(GridMap, IndexPositionRoundTrip) {
  GridMap g({-5.0, 2.0}, 0.1, 100, 50);
  CellIndex idx;
  ASSERT_TRUE(g.index({-4.95, 2.05}, idx));
  EXPECT_EQ(idx.x(), 0);
  EXPECT_EQ(idx.y(), 0);
  ASSERT_TRUE(g.index({4.999, 6.999}, idx));
  EXPECT_EQ(idx.x(), 99);
  EXPECT_EQ(idx.y(), 49);
  EXPECT_FALSE(g.index({5.0, 3.0}, idx));
  EXPECT_FALSE(g.index({0.0, 1.99}, idx));
  const Eigen::Vector2d c = g.position(CellIndex(10, 20));
  EXPECT_NEAR(c.x(), -5.0 + 1.05, 1e-12);
  EXPECT_NEAR(c.y(), 2.0 + 2.05, 1e-12);
  ASSERT_TRUE(g.index(c, idx));
  EXPECT_EQ(idx.x(), 10);
  EXPECT_EQ(idx.y(), 20);
}

TEST(GridMap, FromBoundsCoversMaxPoint) {
  GridMap g = GridMap::fromBounds({0, 0}, {1.0, 0.5}, 0.1);
  EXPECT_EQ(g.cellsX(), 11);
  EXPECT_EQ(g.cellsY(), 6);
  CellIndex idx;
  EXPECT_TRUE(g.index({1.0, 0.5}, idx));
}

TEST(GridMap, LayersAndErrors) {
  GridMap g({0, 0}, 1.0, 4, 3);
  g.add("elevation");
  EXPECT_TRUE(std::isnan(g.at("elevation", CellIndex(1, 1))));
  g.at("elevation", CellIndex(3, 2)) = 5.0f;
  EXPECT_EQ(g.get("elevation")(2, 3), 5.0f);
  EXPECT_EQ(g.atPosition("elevation", {3.5, 2.5}), 5.0f);
  EXPECT_TRUE(std::isnan(g.atPosition("elevation", {-1, 0})));
  EXPECT_THROW(g.get("nope"), InvalidArgument);
  EXPECT_THROW(g.add("bad", Layer::Zero(4, 3)), InvalidArgument);
  g.add("b", 1.0f);
  ASSERT_EQ(g.layerNames().size(), 2u);
  EXPECT_EQ(g.layerNames()[1], "b");
  g.erase("elevation");
  EXPECT_EQ(g.layerNames().size(), 1u);
  EXPECT_THROW(GridMap({0, 0}, 0.0, 1, 1), InvalidArgument);
  EXPECT_THROW(GridMap({0, 0}, 1.0, 0, 1), InvalidArgument);
}

TEST(GridMap, SubMapCopiesTheRightCells) {
  GridMap g({0, 0}, 1.0, 10, 10);
  Layer& l = g.add("v", 0.0f);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) l(y, x) = static_cast<float>(10 * y + x);
  GridMap s = g.subMap({2.5, 3.5}, {4.5, 8.5});
  EXPECT_EQ(s.cellsX(), 3);
  EXPECT_EQ(s.cellsY(), 6);
  EXPECT_EQ(s.minCorner(), Eigen::Vector2d(2, 3));
  EXPECT_EQ(s.at("v", CellIndex(0, 0)), 32.0f);
  EXPECT_EQ(s.atPosition("v", {4.5, 8.5}), 84.0f);
  EXPECT_THROW(g.subMap({20, 20}, {30, 30}), InvalidArgument);
}
