#pragma once
// A coarse ground model for height normalisation: the low points per cell (a robust
// k-th lowest z), cells standing well above their neighbourhood replaced (a log, a bush or
// a crown hides the ground there), empty cells filled from neighbours, then bilinear
// interpolation between cell centres.
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "sylva/core/point_cloud.hpp"

namespace sylva::perception {

/// Ground height per cell of a regular x-y grid (the points' frame, m), or a flat plane.
class GroundGrid {
 public:
  GroundGrid() = default;
  /// Builds the grid over the x-y bounds of `points`. `kth_lowest` (>= 1) is the rank of the
  /// z taken per cell (a few noise points below ground do not pull it down);
  /// `max_step_m` is how far a cell may stand above its 3x3 neighbourhood median.
  /// `cell_anchor_xy` (the points' frame): cell borders at anchor + k cell_m, so that two
  /// overlapping sets of points get the same cells where they overlap; none: the cells start
  /// at the points' minimum corner.
  /// Throws InvalidArgument for cell_m <= 0 or kth_lowest < 1.
  static GroundGrid build(const PointMatrix& points, double cell_m = 1.0, int kth_lowest = 3,
                          double max_step_m = 0.6, const std::optional<Eigen::Vector2d>& cell_anchor_xy = std::nullopt);
  /// A flat ground at z.
  static GroundGrid flat(double z);

  /// True for a default-constructed grid (neither built nor flat).
  bool empty() const { return values_.empty() && !flat_; }
  /// Ground z at (x, y), clamped to the grid's edge outside it.
  double height(double x, double y) const;
  /// Height above ground of every row of `points`.
  std::vector<double> heightsAboveGround(const PointMatrix& points) const;

  double cellSize() const { return cell_m_; }  ///< cell edge in m
  int cellsX() const { return nx_; }           ///< cells along x
  int cellsY() const { return ny_; }           ///< cells along y
  const Eigen::Vector2d& minCorner() const { return min_; }  ///< the first cell's lower corner (m)
  /// Row-major (iy, ix) ground z per cell.
  const std::vector<double>& values() const { return values_; }

 private:
  bool flat_ = false;
  double flat_z_ = 0.0;
  double cell_m_ = 1.0;
  int nx_ = 0, ny_ = 0;
  Eigen::Vector2d min_ = Eigen::Vector2d::Zero();
  std::vector<double> values_;
};

}  // namespace sylva::perception
