// The bilinear node-grid terrain (TerrainGrid): validation, height, gradient and its bound.
#include "sylva/sim/terrain_grid.hpp"

#include <algorithm>
#include <cmath>

#include "sylva/core/error.hpp"

namespace sylva::sim {

void TerrainGrid::validate() const {
  require(std::isfinite(resolution_m) && resolution_m > 0.0,
          "TerrainGrid.resolution_m must be finite and > 0, got " + std::to_string(resolution_m));
  require(origin_m.allFinite(), "TerrainGrid.origin_m must be finite");
  require(nodes_x >= 2 && nodes_y >= 2, "TerrainGrid: needs at least 2 x 2 nodes, got " + std::to_string(nodes_x) +
                                            " x " + std::to_string(nodes_y));
  const std::size_t expected = static_cast<std::size_t>(nodes_x) * static_cast<std::size_t>(nodes_y);
  require(heights_m.size() == expected, "TerrainGrid.heights_m holds " + std::to_string(heights_m.size()) +
                                            " values, nodes_x * nodes_y = " + std::to_string(expected));
  std::size_t holes = 0, first = expected;
  for (std::size_t k = 0; k < expected; ++k) {
    if (std::isfinite(heights_m[k])) continue;
    if (holes++ == 0) first = k;
  }
  if (holes > 0) {
    const std::size_t nx = static_cast<std::size_t>(nodes_x);
    throw InvalidArgument("TerrainGrid has " + std::to_string(holes) + " hole(s) (non-finite heights), the first at node (" +
                          std::to_string(first % nx) + ", " + std::to_string(first / nx) + ") = (" +
                          std::to_string(origin_m.x() + static_cast<double>(first % nx) * resolution_m) + ", " +
                          std::to_string(origin_m.y() + static_cast<double>(first / nx) * resolution_m) +
                          ") m: fill them before building a world on it");
  }
}

Eigen::Vector2d TerrainGrid::maxCorner() const {
  return origin_m + resolution_m * Eigen::Vector2d(nodes_x - 1, nodes_y - 1);
}

bool TerrainGrid::contains(double x, double y) const {
  const Eigen::Vector2d hi = maxCorner();
  return x >= origin_m.x() && y >= origin_m.y() && x <= hi.x() && y <= hi.y();
}

namespace {
// Cell (ix, iy) and the fractions (ax, ay) in it of world (x, y), clamped to the grid.
struct CellPoint {
  int ix, iy;
  double ax, ay;
  bool outside_x, outside_y;
};
CellPoint locate(const TerrainGrid& g, double x, double y) {
  const double fx0 = (x - g.origin_m.x()) / g.resolution_m;
  const double fy0 = (y - g.origin_m.y()) / g.resolution_m;
  const double fx = std::clamp(fx0, 0.0, static_cast<double>(g.nodes_x - 1));
  const double fy = std::clamp(fy0, 0.0, static_cast<double>(g.nodes_y - 1));
  CellPoint c;
  c.ix = std::min(static_cast<int>(fx), g.nodes_x - 2);
  c.iy = std::min(static_cast<int>(fy), g.nodes_y - 2);
  c.ax = fx - c.ix;
  c.ay = fy - c.iy;
  c.outside_x = fx != fx0;
  c.outside_y = fy != fy0;
  return c;
}
}  // namespace

double TerrainGrid::height(double x, double y) const {
  const CellPoint c = locate(*this, x, y);
  const std::size_t nx = static_cast<std::size_t>(nodes_x);
  const std::size_t id = static_cast<std::size_t>(c.iy) * nx + static_cast<std::size_t>(c.ix);
  const double h00 = heights_m[id], h10 = heights_m[id + 1], h01 = heights_m[id + nx], h11 = heights_m[id + nx + 1];
  return (1.0 - c.ay) * ((1.0 - c.ax) * h00 + c.ax * h10) + c.ay * ((1.0 - c.ax) * h01 + c.ax * h11);
}

Eigen::Vector2d TerrainGrid::gradient(double x, double y) const {
  const CellPoint c = locate(*this, x, y);
  const std::size_t nx = static_cast<std::size_t>(nodes_x);
  const std::size_t id = static_cast<std::size_t>(c.iy) * nx + static_cast<std::size_t>(c.ix);
  const double h00 = heights_m[id], h10 = heights_m[id + 1], h01 = heights_m[id + nx], h11 = heights_m[id + nx + 1];
  const double gx = ((1.0 - c.ay) * (h10 - h00) + c.ay * (h11 - h01)) / resolution_m;
  const double gy = ((1.0 - c.ax) * (h01 - h00) + c.ax * (h11 - h10)) / resolution_m;
  return {c.outside_x ? 0.0 : gx, c.outside_y ? 0.0 : gy};
}

double TerrainGrid::lipschitz() const {
  double gx = 0.0, gy = 0.0;
  const std::size_t nx = static_cast<std::size_t>(nodes_x);
  for (int j = 0; j < nodes_y; ++j) {
    for (int i = 0; i < nodes_x; ++i) {
      const std::size_t id = static_cast<std::size_t>(j) * nx + static_cast<std::size_t>(i);
      if (i + 1 < nodes_x) gx = std::max(gx, std::abs(heights_m[id + 1] - heights_m[id]));
      if (j + 1 < nodes_y) gy = std::max(gy, std::abs(heights_m[id + nx] - heights_m[id]));
    }
  }
  return std::hypot(gx, gy) / resolution_m;
}

}  // namespace sylva::sim
