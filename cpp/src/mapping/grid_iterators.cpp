#include "sylva/mapping/grid_iterators.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "sylva/core/error.hpp"

namespace sylva::mapping {

namespace {

// Index range [lo, hi] of the cells whose centres can lie in the box [min_m, max_m]. One
// extra cell on each side absorbs rounding; the exact test (contains / distance) decides.
void centreRange(const GridMap& map, const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m, CellIndex& lo,
                 CellIndex& hi) {
  const Eigen::Vector2d a = (min_m - map.minCorner()) / map.resolution();
  const Eigen::Vector2d b = (max_m - map.minCorner()) / map.resolution();
  // Clamp in double before converting, so far-away boxes cannot overflow int.
  auto toIndex = [](double v, int n) {
    return static_cast<int>(std::clamp(v, -2.0, static_cast<double>(n) + 1.0));
  };
  lo = CellIndex(toIndex(std::ceil(a.x() - 0.5) - 1.0, map.cellsX()), toIndex(std::ceil(a.y() - 0.5) - 1.0, map.cellsY()));
  hi = CellIndex(toIndex(std::floor(b.x() - 0.5) + 1.0, map.cellsX()), toIndex(std::floor(b.y() - 0.5) + 1.0, map.cellsY()));
}

}  // namespace

// ---------------------------------------------------------------- SubmapIterator
SubmapIterator::SubmapIterator(const GridMap& map, const CellIndex& start, const CellIndex& size) {
  require((size >= 0).all(), "SubmapIterator: size must be >= 0, got " + std::to_string(size.x()) + " x " +
                                 std::to_string(size.y()));
  // 64-bit sum: start + size may overflow int for extreme inputs.
  const std::int64_t hx = static_cast<std::int64_t>(start.x()) + size.x() - 1;
  const std::int64_t hy = static_cast<std::int64_t>(start.y()) + size.y() - 1;
  initialise(start, CellIndex(static_cast<int>(std::min<std::int64_t>(hx, map.cellsX() - 1)),
                              static_cast<int>(std::min<std::int64_t>(hy, map.cellsY() - 1))),
             map);
}

SubmapIterator::SubmapIterator(const GridMap& map, const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m) {
  require(min_m.allFinite() && max_m.allFinite(), "SubmapIterator: box corners must be finite");
  require((max_m.array() >= min_m.array()).all(), "SubmapIterator: max_m must be >= min_m in x and y");
  const Eigen::Vector2d a = ((min_m - map.minCorner()) / map.resolution()).array().floor();
  const Eigen::Vector2d b = ((max_m - map.minCorner()) / map.resolution()).array().floor();
  auto clampIndex = [](double v, int n) { return static_cast<int>(std::clamp(v, -1.0, static_cast<double>(n))); };
  initialise(CellIndex(clampIndex(a.x(), map.cellsX()), clampIndex(a.y(), map.cellsY())),
             CellIndex(clampIndex(b.x(), map.cellsX()), clampIndex(b.y(), map.cellsY())), map);
}

void SubmapIterator::initialise(CellIndex lo, CellIndex hi, const GridMap& map) {
  lo_ = lo.max(CellIndex(0, 0));
  hi_ = hi.min(CellIndex(map.cellsX() - 1, map.cellsY() - 1));
  current_ = lo_;
  past_end_ = map.cellsX() <= 0 || (hi_ < lo_).any();
}

SubmapIterator& SubmapIterator::operator++() {
  if (past_end_) return *this;
  if (++current_.x() > hi_.x()) {
    current_.x() = lo_.x();
    if (++current_.y() > hi_.y()) past_end_ = true;
  }
  return *this;
}

// ---------------------------------------------------------------- PolygonIterator
namespace {
SubmapIterator polygonBox(const GridMap& map, const Polygon2& polygon) {
  polygon.validate("PolygonIterator polygon");
  Eigen::Vector2d lo, hi;
  polygon.boundingBox(lo, hi);
  CellIndex a, b;
  centreRange(map, lo, hi, a, b);
  return SubmapIterator(map, a, (b - a + 1).max(CellIndex(0, 0)));
}
}  // namespace

PolygonIterator::PolygonIterator(const GridMap& map, const Polygon2& polygon)
    : map_(&map), polygon_(polygon), box_(polygonBox(map, polygon)) {
  if (!box_.isPastEnd() && !currentInside()) ++(*this);
}

bool PolygonIterator::currentInside() const { return polygon_.contains(map_->position(*box_)); }

PolygonIterator& PolygonIterator::operator++() {
  do {
    ++box_;
  } while (!box_.isPastEnd() && !currentInside());
  return *this;
}

// ---------------------------------------------------------------- CircleIterator
namespace {
SubmapIterator circleBox(const GridMap& map, const Eigen::Vector2d& centre, double radius_m) {
  require(centre.allFinite(), "CircleIterator: centre must be finite");
  require(std::isfinite(radius_m) && radius_m >= 0.0,
          "CircleIterator: radius_m must be finite and >= 0, got " + std::to_string(radius_m));
  CellIndex a, b;
  centreRange(map, centre.array() - radius_m, centre.array() + radius_m, a, b);
  return SubmapIterator(map, a, (b - a + 1).max(CellIndex(0, 0)));
}
}  // namespace

CircleIterator::CircleIterator(const GridMap& map, const Eigen::Vector2d& centre, double radius_m)
    : map_(&map), centre_(centre), radius2_(radius_m * radius_m), box_(circleBox(map, centre, radius_m)) {
  if (!box_.isPastEnd() && !currentInside()) ++(*this);
}

bool CircleIterator::currentInside() const { return (map_->position(*box_) - centre_).squaredNorm() <= radius2_; }

CircleIterator& CircleIterator::operator++() {
  do {
    ++box_;
  } while (!box_.isPastEnd() && !currentInside());
  return *this;
}

// ---------------------------------------------------------------- LineIterator
LineIterator::LineIterator(const GridMap& map, const Eigen::Vector2d& start_m, const Eigen::Vector2d& end_m) {
  require(start_m.allFinite() && end_m.allFinite(), "LineIterator: start and end must be finite");
  trace(map, (start_m - map.minCorner()) / map.resolution(), (end_m - map.minCorner()) / map.resolution());
}

LineIterator::LineIterator(const GridMap& map, const CellIndex& start, const CellIndex& end) {
  trace(map, start.cast<double>().matrix().array() + 0.5, end.cast<double>().matrix().array() + 0.5);
}

// Amanatides & Woo voxel traversal in grid units (cell (i, j) is [i, i+1) x [j, j+1)),
// after clipping the segment to the map rectangle (Liang-Barsky) so that a long segment
// mostly outside the map costs only its inside part.
void LineIterator::trace(const GridMap& map, Eigen::Vector2d a, Eigen::Vector2d b) {
  const double nx = map.cellsX();
  const double ny = map.cellsY();
  const Eigen::Vector2d d = b - a;
  double t0 = 0.0, t1 = 1.0;
  const double p[4] = {-d.x(), d.x(), -d.y(), d.y()};
  const double q[4] = {a.x(), nx - a.x(), a.y(), ny - a.y()};
  for (int k = 0; k < 4; ++k) {
    if (p[k] == 0.0) {
      if (q[k] < 0.0) return;  // parallel to and outside this edge
      continue;
    }
    const double r = q[k] / p[k];
    if (p[k] < 0.0) t0 = std::max(t0, r);
    else t1 = std::min(t1, r);
  }
  if (t0 > t1) return;
  const Eigen::Vector2d s = a + t0 * d;
  const Eigen::Vector2d e = a + t1 * d;
  const Eigen::Vector2d dd = e - s;

  int ix = static_cast<int>(std::floor(s.x()));
  int iy = static_cast<int>(std::floor(s.y()));
  const int step_x = dd.x() > 0 ? 1 : (dd.x() < 0 ? -1 : 0);
  const int step_y = dd.y() > 0 ? 1 : (dd.y() < 0 ? -1 : 0);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const double delta_x = step_x != 0 ? 1.0 / std::abs(dd.x()) : kInf;
  const double delta_y = step_y != 0 ? 1.0 / std::abs(dd.y()) : kInf;
  double t_max_x = step_x > 0 ? (ix + 1 - s.x()) / dd.x() : (step_x < 0 ? (s.x() - ix) / -dd.x() : kInf);
  double t_max_y = step_y > 0 ? (iy + 1 - s.y()) / dd.y() : (step_y < 0 ? (s.y() - iy) / -dd.y() : kInf);

  auto push = [&](int x, int y) {
    const CellIndex c(x, y);
    if (map.isValidIndex(c)) cells_.push_back(c);
  };
  push(ix, iy);
  // Bound the loop by the number of grid lines crossed (robust against rounding).
  const long max_steps = static_cast<long>(std::abs(dd.x()) + std::abs(dd.y())) + 4;
  for (long n = 0; n < max_steps; ++n) {
    const double t = std::min(t_max_x, t_max_y);
    if (t > 1.0) break;
    if (t_max_x == t_max_y) {
      // Exactly through a cell corner: the closed cells beside the corner are touched too.
      push(ix + step_x, iy);
      push(ix, iy + step_y);
      ix += step_x;
      iy += step_y;
      t_max_x += delta_x;
      t_max_y += delta_y;
    } else if (t_max_x < t_max_y) {
      ix += step_x;
      t_max_x += delta_x;
    } else {
      iy += step_y;
      t_max_y += delta_y;
    }
    push(ix, iy);
  }
}

}  // namespace sylva::mapping
