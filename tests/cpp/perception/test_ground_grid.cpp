#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/perception/ground_grid.hpp"

using namespace sylva;
using namespace sylva::perception;

namespace {
// Uniformly sampled ground z = s x + 0.3 sin(y / 3) with 1 cm noise, plus bushes (ellipsoid
// volumes 0.3-1.5 m above it) on a few cells.
PointMatrix slopedGround(double slope, double size, double per_m2, int bushes, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::vector<Eigen::Vector3d> pts;
  auto z = [&](double x, double y) { return slope * x + 0.3 * std::sin(y / 3.0); };
  const int n = static_cast<int>(per_m2 * size * size);
  for (int i = 0; i < n; ++i) {
    const double x = u(rng) * size, y = u(rng) * size;
    pts.emplace_back(x, y, z(x, y) + noise(rng));
  }
  for (int b = 0; b < bushes; ++b) {
    const double cx = 2 + u(rng) * (size - 4), cy = 2 + u(rng) * (size - 4);
    for (int k = 0; k < 3000; ++k) {
      const double dx = (2 * u(rng) - 1) * 0.8, dy = (2 * u(rng) - 1) * 0.8;
      pts.emplace_back(cx + dx, cy + dy, z(cx + dx, cy + dy) + 0.3 + 1.2 * u(rng));
    }
  }
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  return m;
}
}  // namespace

TEST(GroundGrid, SteepSlopeDoesNotSinkTheGround) {
  // The lowest returns of a 1 m cell on a 35 % slope lie at its downhill edge, 0.17 m below
  // its centre; a grid of cell minima put the ground that much too low. The seeds' own x-y
  // and a plane through the neighbourhood keep it on the surface.
  for (double slope : {0.0, 0.35, 0.7}) {
    const PointMatrix pts = slopedGround(slope, 20.0, 60.0, 6, 3);
    const GroundGrid g = GroundGrid::build(pts, 1.0);
    std::mt19937 rng(9);
    std::uniform_real_distribution<double> u(1.0, 19.0);
    double sum = 0, ss = 0;
    const int n = 400;
    for (int i = 0; i < n; ++i) {
      const double x = u(rng), y = u(rng);
      const double e = g.height(x, y) - (slope * x + 0.3 * std::sin(y / 3.0));
      sum += e;
      ss += e * e;
    }
    const double bias = sum / n, rms = std::sqrt(ss / n);
    EXPECT_LT(std::abs(bias), 0.04) << "slope " << slope;
    EXPECT_LT(rms, 0.06) << "slope " << slope;
  }
}

TEST(GroundGrid, BadInput) {
  const PointMatrix pts = slopedGround(0.1, 4.0, 20.0, 0, 1);
  EXPECT_THROW(GroundGrid::build(pts, 0.0), InvalidArgument);
  EXPECT_THROW(GroundGrid::build(pts, 1.0, 0), InvalidArgument);
  EXPECT_THROW(GroundGrid::build(PointMatrix(0, 3), 1.0), InvalidArgument);
  EXPECT_DOUBLE_EQ(GroundGrid::flat(2.5).height(100.0, -3.0), 2.5);
}
