#include "sylva/core/polygon.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "sylva/core/error.hpp"

namespace sylva {

Polygon2::Polygon2(std::vector<Eigen::Vector2d> vertices) : vertices_(std::move(vertices)) {}

Polygon2 Polygon2::rectangle(double length_x_m, double width_y_m, const Eigen::Vector2d& centre) {
  const double hx = 0.5 * length_x_m;
  const double hy = 0.5 * width_y_m;
  return Polygon2({centre + Eigen::Vector2d(hx, hy), centre + Eigen::Vector2d(-hx, hy),
                   centre + Eigen::Vector2d(-hx, -hy), centre + Eigen::Vector2d(hx, -hy)});
}

Polygon2 Polygon2::circle(const Eigen::Vector2d& centre, double radius_m, int segments) {
  require(segments >= 3, "Polygon2::circle: segments must be >= 3, got " + std::to_string(segments));
  std::vector<Eigen::Vector2d> v;
  v.reserve(static_cast<std::size_t>(segments));
  for (int i = 0; i < segments; ++i) {
    const double a = 2.0 * M_PI * i / segments;
    v.push_back(centre + radius_m * Eigen::Vector2d(std::cos(a), std::sin(a)));
  }
  return Polygon2(std::move(v));
}

bool Polygon2::contains(const Eigen::Vector2d& p) const {
  const std::size_t n = vertices_.size();
  if (n < 3) return false;
  bool inside = false;
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    const Eigen::Vector2d& a = vertices_[i];
    const Eigen::Vector2d& b = vertices_[j];
    // On-edge test first so that boundary points are inside.
    const Eigen::Vector2d ab = b - a;
    const double len2 = ab.squaredNorm();
    if (len2 > 0.0) {
      const double t = std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
      if ((a + t * ab - p).squaredNorm() < 1e-18) return true;
    }
    if ((a.y() > p.y()) != (b.y() > p.y())) {
      const double x_cross = a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
      if (p.x() < x_cross) inside = !inside;
    }
  }
  return inside;
}

double Polygon2::signedArea() const {
  double s = 0.0;
  const std::size_t n = vertices_.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    s += vertices_[j].x() * vertices_[i].y() - vertices_[i].x() * vertices_[j].y();
  }
  return 0.5 * s;
}

double Polygon2::area() const { return std::abs(signedArea()); }

void Polygon2::boundingBox(Eigen::Vector2d& min, Eigen::Vector2d& max) const {
  min.setConstant(std::numeric_limits<double>::infinity());
  max.setConstant(-std::numeric_limits<double>::infinity());
  for (const auto& v : vertices_) {
    min = min.cwiseMin(v);
    max = max.cwiseMax(v);
  }
}

Polygon2 Polygon2::transformed(const Pose2& pose) const {
  std::vector<Eigen::Vector2d> v;
  v.reserve(vertices_.size());
  for (const auto& p : vertices_) v.push_back(pose.transform(p));
  return Polygon2(std::move(v));
}

double Polygon2::circumradius() const {
  double r = 0.0;
  for (const auto& v : vertices_) r = std::max(r, v.norm());
  return r;
}

double Polygon2::distanceToBoundary(const Eigen::Vector2d& p) const {
  double best = std::numeric_limits<double>::infinity();
  const std::size_t n = vertices_.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    const Eigen::Vector2d ab = vertices_[j] - vertices_[i];
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0.0 ? std::clamp((p - vertices_[i]).dot(ab) / len2, 0.0, 1.0) : 0.0;
    best = std::min(best, (vertices_[i] + t * ab - p).norm());
  }
  return best;
}

void Polygon2::validate(const char* name) const {
  require(vertices_.size() >= 3,
          std::string(name) + ": needs at least 3 vertices, got " + std::to_string(vertices_.size()));
  for (std::size_t i = 0; i < vertices_.size(); ++i) {
    require(vertices_[i].allFinite(), std::string(name) + ": vertex " + std::to_string(i) + " is not finite");
  }
  require(area() > 1e-12, std::string(name) + ": has zero area");
}

}  // namespace sylva
