#include "sylva/perception/ground_grid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

#include "sylva/core/error.hpp"

namespace sylva::perception {

GroundGrid GroundGrid::flat(double z) {
  GroundGrid g;
  g.flat_ = true;
  g.flat_z_ = z;
  return g;
}

namespace {

// Least-squares plane z = a + b (x - x0) + c (y - y0) through weighted points; false when the
// points do not span two directions.
bool fitPlane(const std::vector<Eigen::Vector3d>& p, const Eigen::Vector2d& at, Eigen::Vector3d& coef) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& q : p) {
    const Eigen::Vector3d row(1.0, q.x() - at.x(), q.y() - at.y());
    a += row * row.transpose();
    b += row * q.z();
  }
  if (p.size() < 3) return false;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(a);
  if (es.eigenvalues()(0) < 1e-6 * std::max(1.0, es.eigenvalues()(2))) return false;
  coef = a.ldlt().solve(b);
  return coef.allFinite();
}

}  // namespace

GroundGrid GroundGrid::build(const PointMatrix& points, double cell_m, int kth_lowest, double max_step_m,
                             const std::optional<Eigen::Vector2d>& cell_anchor_xy) {
  require(cell_m > 0 && std::isfinite(cell_m), "GroundGrid.build: cell_m must be > 0");
  require(kth_lowest >= 1, "GroundGrid.build: kth_lowest must be >= 1");
  require(points.rows() > 0, "GroundGrid.build: the point cloud is empty");
  GroundGrid g;
  g.cell_m_ = cell_m;
  Eigen::Vector2d mn = points.leftCols<2>().colwise().minCoeff().transpose();
  Eigen::Vector2d mx = points.leftCols<2>().colwise().maxCoeff().transpose();
  if (cell_anchor_xy) mn = *cell_anchor_xy + ((mn - *cell_anchor_xy) / cell_m).array().floor().matrix() * cell_m;
  g.min_ = mn;
  g.nx_ = std::max(1, static_cast<int>(std::floor((mx.x() - mn.x()) / cell_m)) + 1);
  g.ny_ = std::max(1, static_cast<int>(std::floor((mx.y() - mn.y()) / cell_m)) + 1);
  const auto cells = static_cast<std::size_t>(g.nx_) * static_cast<std::size_t>(g.ny_);
  const auto k = static_cast<std::size_t>(kth_lowest);
  // The k lowest points per cell (row indices), kept sorted by z (k is small).
  std::vector<Eigen::Index> low(cells * k, -1);
  std::vector<std::size_t> count(cells, 0);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    int ix = std::min(g.nx_ - 1, static_cast<int>((points(i, 0) - mn.x()) / cell_m));
    int iy = std::min(g.ny_ - 1, static_cast<int>((points(i, 1) - mn.y()) / cell_m));
    auto c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(g.nx_) + static_cast<std::size_t>(ix);
    const double z = points(i, 2);
    Eigen::Index* l = &low[c * k];
    const std::size_t n = std::min(k, ++count[c]);
    if (n == k && l[k - 1] >= 0 && z >= points(l[k - 1], 2)) continue;
    std::size_t j = n - 1;
    while (j > 0 && points(l[j - 1], 2) > z) {
      l[j] = l[j - 1];
      --j;
    }
    l[j] = i;
  }
  // The seed of a cell: its k-th lowest point, where it lies. On a slope the lowest points of
  // a cell sit at its downhill edge, (|g_x| + |g_y|) cell / 2 below the centre (15 cm for a
  // 1 m cell on 30 %); the seed's own x-y keeps that offset out of the ground.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Eigen::Vector3d> seed(cells, Eigen::Vector3d::Constant(nan));
  for (std::size_t c = 0; c < cells; ++c) {
    if (count[c] == 0) continue;
    const Eigen::Index r = low[c * k + std::min(k, count[c]) - 1];
    seed[c] = points.row(r).transpose();
  }
  auto idx = [&](int ix, int iy) { return static_cast<std::size_t>(iy) * static_cast<std::size_t>(g.nx_) + static_cast<std::size_t>(ix); };
  auto centre = [&](int ix, int iy) { return Eigen::Vector2d(mn.x() + (ix + 0.5) * cell_m, mn.y() + (iy + 0.5) * cell_m); };
  // The trend of the area: a plane through the seeds (dropping seeds well above it), so that
  // the step test below compares cells with their neighbours on the slope, not across it.
  std::vector<Eigen::Vector3d> all;
  for (const auto& s : seed)
    if (std::isfinite(s.z())) all.push_back(s);
  const Eigen::Vector2d mid = 0.5 * (mn + mx);
  Eigen::Vector3d trend(all.empty() ? 0.0 : all.front().z(), 0.0, 0.0);
  for (int pass = 0; pass < 3 && all.size() >= 3; ++pass) {
    if (!fitPlane(all, mid, trend)) {
      trend = Eigen::Vector3d(all.front().z(), 0.0, 0.0);
      break;
    }
    std::vector<Eigen::Vector3d> kept;
    for (const auto& s : all)
      if (s.z() - (trend(0) + trend(1) * (s.x() - mid.x()) + trend(2) * (s.y() - mid.y())) <= max_step_m) kept.push_back(s);
    if (kept.size() == all.size() || kept.size() < 3) break;
    all.swap(kept);
  }
  auto trendAt = [&](double x, double y) { return trend(0) + trend(1) * (x - mid.x()) + trend(2) * (y - mid.y()); };
  std::vector<double> e(cells, nan);  // seed above the trend
  for (std::size_t c = 0; c < cells; ++c)
    if (std::isfinite(seed[c].z())) e[c] = seed[c].z() - trendAt(seed[c].x(), seed[c].y());
  // Cells far above the median of their 5x5 neighbourhood saw no ground (log, bush, crown).
  std::vector<char> valid(cells, 0);
  for (int iy = 0; iy < g.ny_; ++iy) {
    for (int ix = 0; ix < g.nx_; ++ix) {
      const double self = e[idx(ix, iy)];
      if (std::isnan(self)) continue;
      std::vector<double> nb;
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) {
          int jx = ix + dx, jy = iy + dy;
          if (jx < 0 || jy < 0 || jx >= g.nx_ || jy >= g.ny_) continue;
          double w = e[idx(jx, jy)];
          if (!std::isnan(w)) nb.push_back(w);
        }
      std::nth_element(nb.begin(), nb.begin() + static_cast<std::ptrdiff_t>(nb.size() / 2), nb.end());
      valid[idx(ix, iy)] = self <= nb[nb.size() / 2] + max_step_m ? 1 : 0;
    }
  }
  // The ground at a cell centre: a plane through the valid seeds of its 3x3 neighbourhood,
  // evaluated at the centre (the seeds' x-y, not their cells'); the seed and the trend's slope
  // where the neighbourhood is too thin for a plane.
  std::vector<double> v(cells, nan);
  for (int iy = 0; iy < g.ny_; ++iy)
    for (int ix = 0; ix < g.nx_; ++ix) {
      const std::size_t c = idx(ix, iy);
      if (!valid[c]) continue;
      const Eigen::Vector2d ctr = centre(ix, iy);
      std::vector<Eigen::Vector3d> nb;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          int jx = ix + dx, jy = iy + dy;
          if (jx < 0 || jy < 0 || jx >= g.nx_ || jy >= g.ny_ || !valid[idx(jx, jy)]) continue;
          nb.push_back(seed[idx(jx, jy)]);
        }
      Eigen::Vector3d coef;
      if (nb.size() >= 4 && fitPlane(nb, ctr, coef)) v[c] = coef(0);
      else v[c] = seed[c].z() + trend(1) * (ctr.x() - seed[c].x()) + trend(2) * (ctr.y() - seed[c].y());
    }
  // Fill unknown cells by repeated averaging of known neighbours (a grid's worth at most).
  for (int pass = 0; pass < g.nx_ + g.ny_; ++pass) {
    bool any_nan = false;
    std::vector<double> next = v;
    for (int iy = 0; iy < g.ny_; ++iy)
      for (int ix = 0; ix < g.nx_; ++ix) {
        if (!std::isnan(v[idx(ix, iy)])) continue;
        double s = 0;
        int n = 0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            int jx = ix + dx, jy = iy + dy;
            if (jx < 0 || jy < 0 || jx >= g.nx_ || jy >= g.ny_) continue;
            double w = v[idx(jx, jy)];
            if (!std::isnan(w)) {
              // The neighbour's value carried to this centre along the trend's slope.
              s += w + trend(1) * (-dx * cell_m) + trend(2) * (-dy * cell_m);
              ++n;
            }
          }
        if (n > 0) next[idx(ix, iy)] = s / n;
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
