#pragma once
// Simple planar polygons (footprints, correction areas), vertices in order, not closed
// (the last vertex connects back to the first).
#include <Eigen/Core>
#include <vector>

#include "sylva/core/pose.hpp"

namespace sylva {

class Polygon2 {
 public:
  Polygon2() = default;
  explicit Polygon2(std::vector<Eigen::Vector2d> vertices);
  /// Axis-aligned rectangle centred at the origin of its frame.
  static Polygon2 rectangle(double length_x_m, double width_y_m, const Eigen::Vector2d& centre = Eigen::Vector2d::Zero());
  /// Regular polygon approximating a circle.
  static Polygon2 circle(const Eigen::Vector2d& centre, double radius_m, int segments = 32);

  const std::vector<Eigen::Vector2d>& vertices() const { return vertices_; }
  std::size_t size() const { return vertices_.size(); }

  /// Even-odd rule; points on an edge count as inside.
  bool contains(const Eigen::Vector2d& p) const;
  /// Signed area (positive for counter-clockwise vertices).
  double signedArea() const;
  double area() const;
  void boundingBox(Eigen::Vector2d& min, Eigen::Vector2d& max) const;
  /// Vertices mapped by `pose` (polygon given in the pose's frame).
  Polygon2 transformed(const Pose2& pose) const;
  /// Largest distance of any vertex from the frame origin (a bounding circle radius).
  double circumradius() const;
  /// Distance from p to the boundary (0 on an edge).
  double distanceToBoundary(const Eigen::Vector2d& p) const;
  /// Throws InvalidArgument (naming `name`) unless there are >= 3 finite vertices and non-zero area.
  void validate(const char* name = "polygon") const;

 private:
  std::vector<Eigen::Vector2d> vertices_;
};

}  // namespace sylva
