#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <utility>

#include "sylva/core/error.hpp"
#include "sylva/mapping/grid_iterators.hpp"

using namespace sylva;
using namespace sylva::mapping;

namespace {

using Cells = std::set<std::pair<int, int>>;

template <class It>
std::vector<std::pair<int, int>> collect(It it) {
  std::vector<std::pair<int, int>> out;
  for (; !it.isPastEnd(); ++it) out.emplace_back((*it).x(), (*it).y());
  return out;
}

Cells asSet(const std::vector<std::pair<int, int>>& v) { return Cells(v.begin(), v.end()); }

GridMap testMap() { return GridMap({-3.3, 1.7}, 0.25, 37, 29); }

// Random star-shaped polygon (simple), partly outside the map at times.
Polygon2 randomPolygon(std::mt19937& rng, const GridMap& map) {
  std::uniform_real_distribution<double> ux(map.minCorner().x() - 2.0, map.maxCorner().x() + 2.0);
  std::uniform_real_distribution<double> uy(map.minCorner().y() - 2.0, map.maxCorner().y() + 2.0);
  std::uniform_real_distribution<double> ur(0.3, 4.0);
  std::uniform_int_distribution<int> un(3, 9);
  const Eigen::Vector2d c(ux(rng), uy(rng));
  const int n = un(rng);
  std::vector<Eigen::Vector2d> v;
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * M_PI * (k + 0.5 * std::uniform_real_distribution<double>(0, 1)(rng)) / n;
    const double r = ur(rng);
    v.emplace_back(c.x() + r * std::cos(a), c.y() + r * std::sin(a));
  }
  return Polygon2(v);
}

// Does the segment [a, b] intersect the closed box [lo, hi]? (Liang-Barsky)
bool segmentTouchesBox(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& lo,
                       const Eigen::Vector2d& hi) {
  const Eigen::Vector2d d = b - a;
  double t0 = 0, t1 = 1;
  const double p[4] = {-d.x(), d.x(), -d.y(), d.y()};
  const double q[4] = {a.x() - lo.x(), hi.x() - a.x(), a.y() - lo.y(), hi.y() - a.y()};
  for (int k = 0; k < 4; ++k) {
    if (p[k] == 0) {
      if (q[k] < 0) return false;
      continue;
    }
    const double r = q[k] / p[k];
    if (p[k] < 0) t0 = std::max(t0, r);
    else t1 = std::min(t1, r);
  }
  return t0 <= t1;
}

}  // namespace

TEST(Iterators, SubmapClipsToTheMap) {
  GridMap g({0, 0}, 1.0, 10, 8);
  auto cells = collect(SubmapIterator(g, CellIndex(-2, 6), CellIndex(5, 5)));
  // x in [0, 2], y in [6, 7]
  ASSERT_EQ(cells.size(), 6u);
  EXPECT_EQ(cells.front(), std::make_pair(0, 6));
  EXPECT_EQ(cells.back(), std::make_pair(2, 7));
  EXPECT_TRUE(collect(SubmapIterator(g, CellIndex(20, 0), CellIndex(3, 3))).empty());
  EXPECT_TRUE(collect(SubmapIterator(g, CellIndex(2, 2), CellIndex(0, 3))).empty());
  EXPECT_EQ(collect(SubmapIterator(g, Eigen::Vector2d(-5, -5), Eigen::Vector2d(50, 50))).size(), 80u);
  EXPECT_EQ(collect(SubmapIterator(g, Eigen::Vector2d(1.5, 1.5), Eigen::Vector2d(2.5, 1.7))).size(), 2u);
  EXPECT_THROW(SubmapIterator(g, CellIndex(0, 0), CellIndex(-1, 2)), InvalidArgument);
}

TEST(Iterators, PolygonMatchesBruteForce) {
  const GridMap g = testMap();
  std::mt19937 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const Polygon2 poly = randomPolygon(rng, g);
    Cells brute;
    for (int y = 0; y < g.cellsY(); ++y)
      for (int x = 0; x < g.cellsX(); ++x)
        if (poly.contains(g.position(CellIndex(x, y)))) brute.emplace(x, y);
    const auto got = collect(PolygonIterator(g, poly));
    EXPECT_EQ(asSet(got).size(), got.size()) << "duplicates, trial " << trial;
    ASSERT_EQ(asSet(got), brute) << "trial " << trial;
  }
}

TEST(Iterators, PolygonOnCellCentresIncludesBoundary) {
  GridMap g({0, 0}, 1.0, 10, 10);
  // Square whose edges pass exactly through cell centres 2.5 .. 5.5: 4 x 4 cells.
  const Polygon2 sq({{2.5, 2.5}, {5.5, 2.5}, {5.5, 5.5}, {2.5, 5.5}});
  EXPECT_EQ(collect(PolygonIterator(g, sq)).size(), 16u);
  EXPECT_THROW(PolygonIterator(g, Polygon2({{0, 0}, {1, 1}})), InvalidArgument);
  EXPECT_THROW(PolygonIterator(g, Polygon2({{0, 0}, {1, 1}, {2, 2}})), InvalidArgument);
}

TEST(Iterators, CircleMatchesBruteForce) {
  const GridMap g = testMap();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ux(-6.0, 9.0), uy(-1.0, 11.0), ur(0.0, 3.0);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector2d c(ux(rng), uy(rng));
    const double r = ur(rng);
    Cells brute;
    for (int y = 0; y < g.cellsY(); ++y)
      for (int x = 0; x < g.cellsX(); ++x)
        if ((g.position(CellIndex(x, y)) - c).squaredNorm() <= r * r) brute.emplace(x, y);
    ASSERT_EQ(asSet(collect(CircleIterator(g, c, r))), brute) << "trial " << trial;
  }
  EXPECT_THROW(CircleIterator(g, Eigen::Vector2d(0, 0), -1.0), InvalidArgument);
  EXPECT_THROW(CircleIterator(g, Eigen::Vector2d(NAN, 0), 1.0), InvalidArgument);
}

TEST(Iterators, LineMatchesBruteForceAndIsConnected) {
  const GridMap g = testMap();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ux(-6.0, 9.0), uy(-1.0, 11.0);
  for (int trial = 0; trial < 300; ++trial) {
    const Eigen::Vector2d a(ux(rng), uy(rng));
    const Eigen::Vector2d b = trial % 10 == 0 ? a : Eigen::Vector2d(ux(rng), uy(rng));
    Cells brute;
    for (int y = 0; y < g.cellsY(); ++y) {
      for (int x = 0; x < g.cellsX(); ++x) {
        const Eigen::Vector2d lo = g.minCorner() + g.resolution() * Eigen::Vector2d(x, y);
        if (segmentTouchesBox(a, b, lo, lo + Eigen::Vector2d::Constant(g.resolution()))) brute.emplace(x, y);
      }
    }
    const auto got = collect(LineIterator(g, a, b));
    EXPECT_EQ(asSet(got).size(), got.size()) << "duplicates, trial " << trial;
    ASSERT_EQ(asSet(got), brute) << "trial " << trial;
    // Consecutive cells are neighbours (the traversal walks from start to end).
    for (std::size_t i = 1; i < got.size(); ++i) {
      EXPECT_LE(std::abs(got[i].first - got[i - 1].first) + std::abs(got[i].second - got[i - 1].second), 2);
    }
    if (!got.empty() && g.isInside(a)) {
      CellIndex first;
      g.index(a, first);
      EXPECT_EQ(got.front(), std::make_pair(first.x(), first.y()));
    }
  }
}

TEST(Iterators, LineBetweenCellsThroughCornersIsSupercover) {
  GridMap g({0, 0}, 1.0, 10, 10);
  // Exact diagonal through cell corners: the diagonal cells plus both cells at each corner.
  const auto cells = collect(LineIterator(g, CellIndex(1, 1), CellIndex(4, 4)));
  EXPECT_EQ(cells.front(), std::make_pair(1, 1));
  EXPECT_EQ(cells.back(), std::make_pair(4, 4));
  EXPECT_EQ(cells.size(), 4u + 2u * 3u);
  // Horizontal line between centres: exactly the cells between.
  EXPECT_EQ(collect(LineIterator(g, CellIndex(2, 5), CellIndex(7, 5))).size(), 6u);
  // Entirely outside the map.
  EXPECT_TRUE(collect(LineIterator(g, Eigen::Vector2d(-5, -5), Eigen::Vector2d(-1, 20))).empty());
}

TEST(Iterators, RangesWorkInRangeFor) {
  GridMap g({0, 0}, 0.5, 20, 20);
  const Polygon2 poly = Polygon2::circle({5.0, 5.0}, 2.0, 16);
  std::vector<std::pair<int, int>> via_range;
  for (CellIndex idx : PolygonCells(g, poly)) via_range.emplace_back(idx.x(), idx.y());
  EXPECT_EQ(via_range, collect(PolygonIterator(g, poly)));
  EXPECT_EQ(PolygonCells(g, poly).toVector().size(), via_range.size());
  std::size_t n = 0;
  for (CellIndex idx : CircleCells(g, {5.0, 5.0}, 1.0)) n += g.isValidIndex(idx) ? 1u : 0u;
  EXPECT_EQ(n, collect(CircleIterator(g, {5.0, 5.0}, 1.0)).size());
  EXPECT_EQ(SubmapCells(g, CellIndex(0, 0), CellIndex(3, 2)).toVector().size(), 6u);
  EXPECT_EQ(LineCells(g, CellIndex(0, 0), CellIndex(5, 0)).toVector().size(), 6u);
}
