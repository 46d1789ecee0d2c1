#pragma once
// Simple planar polygons (footprints, correction areas), vertices in order, not closed
// (the last vertex connects back to the first).
#include <Eigen/Core>
#include <vector>

#include "sylva/core/pose.hpp"

namespace sylva {

/// A simple polygon in the plane (coordinates in metres, in the frame of its user: a
/// footprint in the base frame, a correction area in the map frame).
class Polygon2 {
 public:
  /// An empty polygon (no vertex).
  Polygon2() = default;
  /// The polygon of `vertices` (m), in order, not closed.
  explicit Polygon2(std::vector<Eigen::Vector2d> vertices);
  /// Axis-aligned rectangle `length_x_m` x `width_y_m` centred at `centre` (m).
  static Polygon2 rectangle(double length_x_m, double width_y_m, const Eigen::Vector2d& centre = Eigen::Vector2d::Zero());
  /// Regular polygon of `segments` vertices on the circle of `radius_m` around `centre` (m).
  static Polygon2 circle(const Eigen::Vector2d& centre, double radius_m, int segments = 32);

  /// The vertices (m), in order.
  const std::vector<Eigen::Vector2d>& vertices() const { return vertices_; }
  /// Number of vertices.
  std::size_t size() const { return vertices_.size(); }

  /// Whether point `p` (m) is inside: even-odd rule; points on an edge count as inside.
  bool contains(const Eigen::Vector2d& p) const;
  /// Signed area (m^2; positive for counter-clockwise vertices).
  double signedArea() const;
  /// Area (m^2).
  double area() const;
  /// Axis-aligned bounds `min`, `max` of the vertices (m).
  void boundingBox(Eigen::Vector2d& min, Eigen::Vector2d& max) const;
  /// Vertices mapped by `pose` (polygon given in the pose's frame).
  Polygon2 transformed(const Pose2& pose) const;
  /// Largest distance (m) of any vertex from the frame origin (a bounding circle radius).
  double circumradius() const;
  /// Distance (m) from `p` (m) to the boundary (0 on an edge), inside or outside.
  double distanceToBoundary(const Eigen::Vector2d& p) const;
  /// Throws InvalidArgument (naming `name`) unless there are >= 3 finite vertices and non-zero area.
  void validate(const char* name = "polygon") const;

 private:
  std::vector<Eigen::Vector2d> vertices_;
};

}  // namespace sylva
