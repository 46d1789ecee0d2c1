#include "sylva/perception/ground_grid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "sylva/core/error.hpp"

namespace sylva::perception {

GroundGrid GroundGrid::flat(double z) {
  GroundGrid g;
  g.flat_ = true;
  g.flat_z_ = z;
  return g;
}

GroundGrid GroundGrid::build(const PointMatrix& points, double cell_m, int kth_lowest, double max_step_m) {
  require(cell_m > 0 && std::isfinite(cell_m), "GroundGrid.build: cell_m must be > 0");
  require(kth_lowest >= 1, "GroundGrid.build: kth_lowest must be >= 1");
  require(points.rows() > 0, "GroundGrid.build: the point cloud is empty");
  GroundGrid g;
  g.cell_m_ = cell_m;
  Eigen::Vector2d mn = points.leftCols<2>().colwise().minCoeff().transpose();
  Eigen::Vector2d mx = points.leftCols<2>().colwise().maxCoeff().transpose();
  g.min_ = mn;
  g.nx_ = std::max(1, static_cast<int>(std::floor((mx.x() - mn.x()) / cell_m)) + 1);
  g.ny_ = std::max(1, static_cast<int>(std::floor((mx.y() - mn.y()) / cell_m)) + 1);
  const auto cells = static_cast<std::size_t>(g.nx_) * static_cast<std::size_t>(g.ny_);
  const auto k = static_cast<std::size_t>(kth_lowest);
  // The k lowest z per cell, kept sorted (k is small).
  std::vector<double> low(cells * k, std::numeric_limits<double>::infinity());
  std::vector<std::size_t> count(cells, 0);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    int ix = std::min(g.nx_ - 1, static_cast<int>((points(i, 0) - mn.x()) / cell_m));
    int iy = std::min(g.ny_ - 1, static_cast<int>((points(i, 1) - mn.y()) / cell_m));
    auto c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(g.nx_) + static_cast<std::size_t>(ix);
    double z = points(i, 2);
    double* l = &low[c * k];
    ++count[c];
    if (z >= l[k - 1]) continue;
    std::size_t j = k - 1;
    while (j > 0 && l[j - 1] > z) {
      l[j] = l[j - 1];
      --j;
    }
    l[j] = z;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> v(cells, nan);
  for (std::size_t c = 0; c < cells; ++c) {
    if (count[c] == 0) continue;
    std::size_t j = std::min(k, count[c]) - 1;
    v[c] = low[c * k + j];
  }
  auto at = [&](const std::vector<double>& a, int ix, int iy) {
    return a[static_cast<std::size_t>(iy) * static_cast<std::size_t>(g.nx_) + static_cast<std::size_t>(ix)];
  };
  // Cells far above the median of their 5x5 neighbourhood saw no ground (log, bush, crown).
  std::vector<double> filtered = v;
  for (int iy = 0; iy < g.ny_; ++iy) {
    for (int ix = 0; ix < g.nx_; ++ix) {
      double self = at(v, ix, iy);
      if (std::isnan(self)) continue;
      std::vector<double> nb;
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) {
          int jx = ix + dx, jy = iy + dy;
          if (jx < 0 || jy < 0 || jx >= g.nx_ || jy >= g.ny_) continue;
          double w = at(v, jx, jy);
          if (!std::isnan(w)) nb.push_back(w);
        }
      std::nth_element(nb.begin(), nb.begin() + static_cast<std::ptrdiff_t>(nb.size() / 2), nb.end());
      double med = nb[nb.size() / 2];
      if (self > med + max_step_m) filtered[static_cast<std::size_t>(iy) * static_cast<std::size_t>(g.nx_) +
                                           static_cast<std::size_t>(ix)] = nan;
    }
  }
  // Fill unknown cells by repeated averaging of known neighbours (a grid's worth at most).
  v = filtered;
  for (int pass = 0; pass < g.nx_ + g.ny_; ++pass) {
    bool any_nan = false;
    std::vector<double> next = v;
    for (int iy = 0; iy < g.ny_; ++iy)
      for (int ix = 0; ix < g.nx_; ++ix) {
        if (!std::isnan(at(v, ix, iy))) continue;
        double s = 0;
        int n = 0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            int jx = ix + dx, jy = iy + dy;
            if (jx < 0 || jy < 0 || jx >= g.nx_ || jy >= g.ny_) continue;
            double w = at(v, jx, jy);
            if (!std::isnan(w)) {
              s += w;
              ++n;
            }
          }
        if (n > 0) next[static_cast<std::size_t>(iy) * static_cast<std::size_t>(g.nx_) + static_cast<std::size_t>(ix)] =
                       s / n;
        else any_nan = true;
      }
    v.swap(next);
    if (!any_nan) break;
  }
  // All cells were rejected only if the cloud is degenerate: fall back to the lowest z.
  double zmin = points.col(2).minCoeff();
  for (auto& x : v) if (std::isnan(x)) x = zmin;
  g.values_ = std::move(v);
  return g;
}

double GroundGrid::height(double x, double y) const {
  if (flat_) return flat_z_;
  if (values_.empty()) return 0.0;
  // Bilinear between cell centres, clamped at the border.
  double fx = (x - min_.x()) / cell_m_ - 0.5;
  double fy = (y - min_.y()) / cell_m_ - 0.5;
  fx = std::clamp(fx, 0.0, static_cast<double>(nx_ - 1));
  fy = std::clamp(fy, 0.0, static_cast<double>(ny_ - 1));
  int x0 = std::min(static_cast<int>(fx), std::max(0, nx_ - 2));
  int y0 = std::min(static_cast<int>(fy), std::max(0, ny_ - 2));
  int x1 = std::min(x0 + 1, nx_ - 1), y1 = std::min(y0 + 1, ny_ - 1);
  double tx = fx - x0, ty = fy - y0;
  auto at = [&](int ix, int iy) {
    return values_[static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix)];
  };
  return (1 - ty) * ((1 - tx) * at(x0, y0) + tx * at(x1, y0)) + ty * ((1 - tx) * at(x0, y1) + tx * at(x1, y1));
}

std::vector<double> GroundGrid::heightsAboveGround(const PointMatrix& points) const {
  std::vector<double> h(static_cast<std::size_t>(points.rows()));
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    h[static_cast<std::size_t>(i)] = points(i, 2) - height(points(i, 0), points(i, 1));
  }
  return h;
}

}  // namespace sylva::perception
