#pragma once
// A terrain given as heights at the nodes of a regular grid, bilinear in between: the ground
// of a stand the simulator did not generate (an external model's terrain raster, a surveyed
// DTM). Outside the nodes' rectangle the height is that of the nearest border point.
#include <Eigen/Core>
#include <string>
#include <vector>

namespace sylva::sim {

/// Heights (m) at the nodes origin + (i, j) * resolution, i < nodes_x, j < nodes_y.
struct TerrainGrid {
  Eigen::Vector2d origin_m = Eigen::Vector2d::Zero();  ///< position of node (0, 0) (world frame, m)
  double resolution_m = 0.25;  ///< node spacing (m); standgen's terrain.asc default
  int nodes_x = 0;             ///< nodes along x (>= 2)
  int nodes_y = 0;             ///< nodes along y (>= 2)
  /// Row-major by y: heights_m[j * nodes_x + i] is the height at node (i, j); every value
  /// finite (a non-finite node is a hole, which validate() rejects).
  std::vector<double> heights_m;

  /// Throws InvalidArgument naming what is wrong: a resolution that is not finite and > 0,
  /// fewer than 2 nodes along an axis, a height count other than nodes_x * nodes_y, a
  /// non-finite origin, or holes (non-finite heights: the first one's node and how many).
  void validate() const;
  /// The last node's position, origin + (nodes - 1) * resolution (m).
  Eigen::Vector2d maxCorner() const;
  /// Whether (x, y) lies in the nodes' rectangle (borders included).
  bool contains(double x, double y) const;
  /// Bilinear height (m) at world (x, y); clamped to the rectangle outside it.
  double height(double x, double y) const;
  /// (dh/dx, dh/dy) of the bilinear surface (0 across the border outside the rectangle).
  Eigen::Vector2d gradient(double x, double y) const;
  /// An upper bound of |gradient| over the grid: the largest node difference per axis over
  /// the spacing (the bilinear surface's slope in a cell lies between its edges' slopes).
  double lipschitz() const;
};

}  // namespace sylva::sim
