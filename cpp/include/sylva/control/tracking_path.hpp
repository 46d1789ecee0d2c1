#pragma once
// The path the controllers track: segments of SE(2) poses, each driven in one direction.
// A change of direction between segments is a cusp. Deliberately independent of the
// planning module (planning::PathSegment converts to it in a few lines).
#include <vector>

#include "sylva/core/pose.hpp"

namespace sylva::control {

/// The direction a segment is driven in.
enum class DriveDirection : int {
  Forward = 1,    ///< the machine drives ahead (+x of the base)
  Backward = -1,  ///< the machine reverses
};

/// Poses driven in one direction.
struct TrackingSegment {
  DriveDirection direction = DriveDirection::Forward;  ///< how the segment is driven
  std::vector<Pose2> poses;  ///< base poses along the segment (map frame; heading = machine heading)
  /// Length (m) of the polyline through the poses (x-y).
  double length() const;
};

/// A path of segments, each driven in one direction; poses in the map frame.
struct TrackingPath {
  std::vector<TrackingSegment> segments;  ///< in driving order

  /// Total length (m).
  double length() const;
  /// Length (m) of the forward segments.
  double forwardLength() const;
  /// Length (m) of the backward segments.
  double backwardLength() const;
  /// Number of direction changes between consecutive non-empty segments.
  int cuspCount() const;
  /// Number of poses over all segments.
  std::size_t poseCount() const;
  /// Throws InvalidArgument if empty, a segment has no pose, or a pose is not finite.
  void validate() const;

  /// Builds a path from poses and a per-pose direction (+1 forward, -1 backward): a new
  /// segment starts wherever the direction changes; the cusp pose ends one segment and
  /// starts the next.
  static TrackingPath fromPoses(const std::vector<Pose2>& poses, const std::vector<int>& directions);
  /// Infers directions from the geometry: a step against the pose heading is backward.
  static TrackingPath fromPosesInferDirection(const std::vector<Pose2>& poses);
  /// Resamples every segment at `spacing_m` (keeps the end points).
  TrackingPath resampled(double spacing_m) const;
};

/// Distance (m) from a point to a polyline of poses (x-y only, same frame); 0 poses -> +inf.
double distanceToPolyline(const std::vector<Pose2>& poses, const Eigen::Vector2d& point);
/// Distance (m) from a point to the whole path (the x-y tracking error of the paper, Sec. 9.1).
double distanceToPath(const TrackingPath& path, const Eigen::Vector2d& point);

}  // namespace sylva::control
