#include "sylva/planning/footprint_checker.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "sylva/core/error.hpp"

namespace sylva::planning {

void OccupancyConfig::validate() const {
  require(!layer.empty(), "OccupancyConfig.layer must not be empty");
  require(std::isfinite(obstacle_threshold), "OccupancyConfig.obstacle_threshold must be finite");
}

FootprintShape::FootprintShape(const Polygon2& poly) : polygon(poly) {
  polygon.validate("footprint");
  Eigen::Vector2d lo, hi;
  polygon.boundingBox(lo, hi);
  centre = 0.5 * (lo + hi);
  if (!polygon.contains(centre)) {
    // Non-convex footprint whose box centre falls outside: use the vertex mean if inside,
    // else no quick reject (inscribed radius 0).
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& v : polygon.vertices()) mean += v;
    centre = mean / static_cast<double>(polygon.size());
  }
  inscribed_radius_m = polygon.contains(centre) ? polygon.distanceToBoundary(centre) : 0.0;
  circum_radius_m = 0.0;
  for (const auto& v : polygon.vertices()) circum_radius_m = std::max(circum_radius_m, (v - centre).norm());
  // polygon ⊂ box = ∪ pieces ⊂ ∪ circles: k equal pieces along the long side, each about as
  // long as the box is wide (a square piece's circle is the tightest cover of that kind).
  const Eigen::Vector2d size = hi - lo;
  const int along = size.x() >= size.y() ? 0 : 1;
  const double lo_side = std::max(size[1 - along], 1e-9);
  const int k = std::max(1, static_cast<int>(std::ceil(size[along] / lo_side - 1e-9)));
  Eigen::Vector2d piece = size;
  piece[along] /= k;
  cover_radius_m = 0.5 * piece.norm();
  cover_centres.clear();
  for (int i = 0; i < k; ++i) {
    Eigen::Vector2d c = 0.5 * (lo + hi);
    c[along] = lo[along] + (i + 0.5) * piece[along];
    cover_centres.push_back(c);
  }
}

namespace {

// 1D squared Euclidean distance transform (Felzenszwalb & Huttenlocher 2012) of f (0 at
// obstacles, +inf elsewhere), in place, with scratch buffers v, z.
void edt1d(std::vector<double>& f, std::vector<int>& v, std::vector<double>& z, std::vector<double>& d) {
  const int n = static_cast<int>(f.size());
  const double inf = std::numeric_limits<double>::infinity();
  int k = -1;
  for (int q = 0; q < n; ++q) {
    const auto uq = static_cast<std::size_t>(q);
    if (!std::isfinite(f[uq])) continue;
    while (k >= 0) {
      const int p = v[static_cast<std::size_t>(k)];
      const auto up = static_cast<std::size_t>(p);
      const double s = ((f[uq] + q * q) - (f[up] + p * p)) / (2.0 * (q - p));
      if (s <= z[static_cast<std::size_t>(k)]) {
        --k;
      } else {
        break;
      }
    }
    ++k;
    const auto uk = static_cast<std::size_t>(k);
    v[uk] = q;
    if (k == 0) {
      z[uk] = -inf;
    } else {
      const int p = v[uk - 1];
      const auto up = static_cast<std::size_t>(p);
      z[uk] = ((f[uq] + q * q) - (f[up] + p * p)) / (2.0 * (q - p));
    }
    z[uk + 1] = inf;
  }
  if (k < 0) {
    std::fill(d.begin(), d.end(), inf);
  } else {
    int j = 0;
    for (int q = 0; q < n; ++q) {
      while (z[static_cast<std::size_t>(j + 1)] < q) ++j;
      const int p = v[static_cast<std::size_t>(j)];
      d[static_cast<std::size_t>(q)] = (q - p) * (q - p) + f[static_cast<std::size_t>(p)];
    }
  }
  f.swap(d);
}

}  // namespace

FootprintChecker::FootprintChecker(const mapping::GridMap& map, const OccupancyConfig& config)
    : config_(config), min_corner_m_(map.minCorner()), resolution_m_(map.resolution()),
      cells_x_(map.cellsX()), cells_y_(map.cellsY()) {
  config_.validate();
  require(cells_x_ > 0 && cells_y_ > 0, "FootprintChecker: the map is empty");
  require(map.has(config_.layer), "FootprintChecker: the map has no layer '" + config_.layer + "'");
  const mapping::Layer& occ = map.get(config_.layer);
  const auto nx = static_cast<std::size_t>(cells_x_);
  const auto ny = static_cast<std::size_t>(cells_y_);
  obstacle_.assign(nx * ny, 0);
  prefix_.assign((nx + 1) * ny, 0);
  const auto threshold = static_cast<float>(config_.obstacle_threshold);
  for (std::size_t iy = 0; iy < ny; ++iy) {
    std::int32_t run = 0;
    for (std::size_t ix = 0; ix < nx; ++ix) {
      const float value = occ(static_cast<Eigen::Index>(iy), static_cast<Eigen::Index>(ix));
      const bool obstacle = std::isnan(value) ? config_.unknown_is_obstacle : value >= threshold;
      obstacle_[iy * nx + ix] = obstacle ? 1 : 0;
      run += obstacle ? 1 : 0;
      prefix_[iy * (nx + 1) + ix + 1] = run;
    }
  }
  // Exact 2D EDT: columns first, then rows (separable); each pass parallel over
  // independent lines, so the result does not depend on the thread count.
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> sq(nx * ny);
  for (std::size_t i = 0; i < nx * ny; ++i) sq[i] = obstacle_[i] ? 0.0 : inf;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nx), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<double> f(ny), d(ny), z(ny + 1);
    std::vector<int> v(ny);
    for (std::size_t ix = r.begin(); ix != r.end(); ++ix) {
      for (std::size_t iy = 0; iy < ny; ++iy) f[iy] = sq[iy * nx + ix];
      edt1d(f, v, z, d);
      for (std::size_t iy = 0; iy < ny; ++iy) sq[iy * nx + ix] = f[iy];
    }
  });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, ny), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<double> f(nx), d(nx), z(nx + 1);
    std::vector<int> v(nx);
    for (std::size_t iy = r.begin(); iy != r.end(); ++iy) {
      for (std::size_t ix = 0; ix < nx; ++ix) f[ix] = sq[iy * nx + ix];
      edt1d(f, v, z, d);
      for (std::size_t ix = 0; ix < nx; ++ix) sq[iy * nx + ix] = f[ix];
    }
  });
  clearance_m_.resize(nx * ny);
  for (std::size_t i = 0; i < nx * ny; ++i) {
    clearance_m_[i] = std::isfinite(sq[i]) ? static_cast<float>(std::sqrt(sq[i]) * resolution_m_)
                                           : std::numeric_limits<float>::infinity();
  }
}

bool FootprintChecker::isObstacleCell(int ix, int iy) const {
  if (ix < 0 || iy < 0 || ix >= cells_x_ || iy >= cells_y_) return true;
  return obstacle_[static_cast<std::size_t>(iy) * static_cast<std::size_t>(cells_x_) + static_cast<std::size_t>(ix)] != 0;
}

bool FootprintChecker::isObstacleAt(const Eigen::Vector2d& p) const {
  const Eigen::Vector2d c = (p - min_corner_m_) / resolution_m_;
  return isObstacleCell(static_cast<int>(std::floor(c.x())), static_cast<int>(std::floor(c.y())));
}

double FootprintChecker::clearance(const Eigen::Vector2d& p) const {
  const Eigen::Vector2d c = (p - min_corner_m_) / resolution_m_;
  const auto ix = static_cast<int>(std::floor(c.x()));
  const auto iy = static_cast<int>(std::floor(c.y()));
  if (ix < 0 || iy < 0 || ix >= cells_x_ || iy >= cells_y_) return 0.0;
  return clearance_m_[static_cast<std::size_t>(iy) * static_cast<std::size_t>(cells_x_) + static_cast<std::size_t>(ix)];
}

double FootprintChecker::footprintClearance(const Polygon2& polygon, double max_m) const {
  require(std::isfinite(max_m) && max_m >= 0.0, "FootprintChecker.footprintClearance: max_m must be finite and >= 0");
  Eigen::Vector2d lo, hi;
  polygon.boundingBox(lo, hi);
  // The cells whose centre lies within max_m of the polygon's bounding box.
  const int ix0 = std::max(0, static_cast<int>(std::ceil((lo.x() - max_m - min_corner_m_.x()) / resolution_m_ - 0.5)));
  const int ix1 =
      std::min(cells_x_ - 1, static_cast<int>(std::floor((hi.x() + max_m - min_corner_m_.x()) / resolution_m_ - 0.5)));
  const int iy0 = std::max(0, static_cast<int>(std::ceil((lo.y() - max_m - min_corner_m_.y()) / resolution_m_ - 0.5)));
  const int iy1 =
      std::min(cells_y_ - 1, static_cast<int>(std::floor((hi.y() + max_m - min_corner_m_.y()) / resolution_m_ - 0.5)));
  double best = max_m;
  for (int iy = iy0; iy <= iy1; ++iy) {
    const std::size_t row = static_cast<std::size_t>(iy) * static_cast<std::size_t>(cells_x_);
    for (int ix = ix0; ix <= ix1; ++ix) {
      if (obstacle_[row + static_cast<std::size_t>(ix)] == 0) continue;
      const Eigen::Vector2d c = min_corner_m_ + resolution_m_ * Eigen::Vector2d(ix + 0.5, iy + 0.5);
      if (polygon.contains(c)) return 0.0;
      best = std::min(best, polygon.distanceToBoundary(c));
    }
  }
  return best;
}

bool FootprintChecker::isInsideMap(const Polygon2& polygon) const {
  const Eigen::Vector2d hi = maxCorner();
  // The polygon lies in the bounding box of its vertices, so vertices inside => inside.
  for (const auto& v : polygon.vertices()) {
    if (!(v.x() >= min_corner_m_.x() && v.y() >= min_corner_m_.y() && v.x() <= hi.x() && v.y() <= hi.y())) return false;
  }
  return true;
}

std::int64_t FootprintChecker::countObstacleCells(const Polygon2& polygon) const {
  const auto& vs = polygon.vertices();
  const std::size_t n = vs.size();
  double ymin = std::numeric_limits<double>::infinity(), ymax = -ymin;
  for (const auto& v : vs) {
    ymin = std::min(ymin, v.y());
    ymax = std::max(ymax, v.y());
  }
  // Rows whose centre y = min_y + (iy + 0.5) res lies in [ymin, ymax].
  const int iy0 = std::max(0, static_cast<int>(std::ceil((ymin - min_corner_m_.y()) / resolution_m_ - 0.5)));
  const int iy1 = std::min(cells_y_ - 1, static_cast<int>(std::floor((ymax - min_corner_m_.y()) / resolution_m_ - 0.5)));
  std::int64_t count = 0;
  std::array<double, 64> small{};
  std::vector<double> large;
  double* xs = small.data();
  if (n > small.size()) {
    large.resize(n);
    xs = large.data();
  }
  const auto nx1 = static_cast<std::size_t>(cells_x_) + 1;
  for (int iy = iy0; iy <= iy1; ++iy) {
    const double y = min_corner_m_.y() + (iy + 0.5) * resolution_m_;
    std::size_t m = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d& a = vs[i];
      const Eigen::Vector2d& b = vs[(i + 1) % n];
      if ((a.y() <= y) != (b.y() <= y)) xs[m++] = a.x() + (y - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
    }
    std::sort(xs, xs + m);
    const std::int32_t* row = prefix_.data() + static_cast<std::size_t>(iy) * nx1;
    for (std::size_t k = 0; k + 1 < m; k += 2) {
      // Cells whose centre x lies in [xs[k], xs[k+1]].
      int ix0 = static_cast<int>(std::ceil((xs[k] - min_corner_m_.x()) / resolution_m_ - 0.5));
      int ix1 = static_cast<int>(std::floor((xs[k + 1] - min_corner_m_.x()) / resolution_m_ - 0.5));
      ix0 = std::max(ix0, 0);
      ix1 = std::min(ix1, cells_x_ - 1);
      if (ix1 < ix0) continue;
      count += row[ix1 + 1] - row[ix0];
    }
  }
  return count;
}

bool FootprintChecker::isFree(const Polygon2& polygon) const {
  return isInsideMap(polygon) && countObstacleCells(polygon) == 0;
}

bool FootprintChecker::isFree(const FootprintShape& shape, const Pose2& pose) const {
  const Eigen::Vector2d c = pose.transform(shape.centre);
  const double cl = clearance(c);
  // The query point is at most half a cell diagonal from its cell centre.
  const double slack = resolution_m_ * M_SQRT1_2;
  if (cl + slack < shape.inscribed_radius_m) return false;  // an obstacle centre inside the inscribed circle
  const Polygon2 placed = shape.polygon.transformed(pose);
  if (!isInsideMap(placed)) return false;
  if (cl - slack > shape.circum_radius_m) return true;  // every obstacle outside the circumcircle
  // Every obstacle centre outside each covering circle: none inside the polygon.
  bool covered_free = !shape.cover_centres.empty();
  for (const Eigen::Vector2d& cc : shape.cover_centres) {
    if (!(clearance(pose.transform(cc)) - slack > shape.cover_radius_m)) {
      covered_free = false;
      break;
    }
  }
  if (covered_free) return true;
  return countObstacleCells(placed) == 0;
}

}  // namespace sylva::planning
