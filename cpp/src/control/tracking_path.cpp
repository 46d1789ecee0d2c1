#include "sylva/control/tracking_path.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "sylva/core/error.hpp"

namespace sylva::control {

double TrackingSegment::length() const {
  double l = 0.0;
  for (std::size_t i = 1; i < poses.size(); ++i) l += (poses[i].translation() - poses[i - 1].translation()).norm();
  return l;
}

double TrackingPath::length() const {
  double l = 0.0;
  for (const auto& s : segments) l += s.length();
  return l;
}
double TrackingPath::forwardLength() const {
  double l = 0.0;
  for (const auto& s : segments)
    if (s.direction == DriveDirection::Forward) l += s.length();
  return l;
}
double TrackingPath::backwardLength() const { return length() - forwardLength(); }

int TrackingPath::cuspCount() const {
  int cusps = 0;
  const TrackingSegment* prev = nullptr;
  for (const auto& s : segments) {
    if (s.poses.empty()) continue;
    if (prev && prev->direction != s.direction) ++cusps;
    prev = &s;
  }
  return cusps;
}

std::size_t TrackingPath::poseCount() const {
  std::size_t n = 0;
  for (const auto& s : segments) n += s.poses.size();
  return n;
}

void TrackingPath::validate() const {
  require(!segments.empty(), "TrackingPath: the path has no segments");
  for (std::size_t i = 0; i < segments.size(); ++i) {
    const auto& s = segments[i];
    require(!s.poses.empty(), "TrackingPath: segment " + std::to_string(i) + " has no poses");
    require(s.direction == DriveDirection::Forward || s.direction == DriveDirection::Backward,
            "TrackingPath: segment " + std::to_string(i) + " has an invalid direction");
    for (std::size_t k = 0; k < s.poses.size(); ++k) {
      const Pose2& p = s.poses[k];
      require(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.yaw_rad),
              "TrackingPath: segment " + std::to_string(i) + " pose " + std::to_string(k) + " is not finite");
    }
  }
}

TrackingPath TrackingPath::fromPoses(const std::vector<Pose2>& poses, const std::vector<int>& directions) {
  require(!poses.empty(), "TrackingPath::fromPoses: no poses");
  require(directions.size() == poses.size(), "TrackingPath::fromPoses: directions must have one entry per pose (got " +
                                                 std::to_string(directions.size()) + " for " +
                                                 std::to_string(poses.size()) + " poses)");
  TrackingPath path;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    require(directions[i] == 1 || directions[i] == -1,
            "TrackingPath::fromPoses: directions[" + std::to_string(i) + "] must be +1 or -1");
    const auto dir = directions[i] > 0 ? DriveDirection::Forward : DriveDirection::Backward;
    if (path.segments.empty() || path.segments.back().direction != dir) {
      TrackingSegment seg;
      seg.direction = dir;
      // The cusp pose ends the previous segment and starts this one.
      if (!path.segments.empty()) seg.poses.push_back(path.segments.back().poses.back());
      path.segments.push_back(seg);
    }
    path.segments.back().poses.push_back(poses[i]);
  }
  path.validate();
  return path;
}

TrackingPath TrackingPath::fromPosesInferDirection(const std::vector<Pose2>& poses) {
  require(!poses.empty(), "TrackingPath::fromPosesInferDirection: no poses");
  std::vector<int> dirs(poses.size(), 1);
  int last = 1;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    // Direction of the step leaving pose i (the last pose keeps the previous one).
    if (i + 1 < poses.size()) {
      const Eigen::Vector2d d = poses[i + 1].translation() - poses[i].translation();
      if (d.norm() > 1e-9) {
        const Eigen::Vector2d h(std::cos(poses[i].yaw_rad), std::sin(poses[i].yaw_rad));
        last = d.dot(h) >= 0.0 ? 1 : -1;
      }
    }
    dirs[i] = last;
  }
  // Pose i+1 belongs to the step i -> i+1: shift so a segment ends at its cusp pose.
  std::vector<int> step_dirs(poses.size(), dirs.front());
  for (std::size_t i = 1; i < poses.size(); ++i) step_dirs[i] = dirs[i - 1];
  return fromPoses(poses, step_dirs);
}

TrackingPath TrackingPath::resampled(double spacing_m) const {
  require(std::isfinite(spacing_m) && spacing_m > 0.0, "TrackingPath::resampled: spacing_m must be > 0");
  TrackingPath out;
  for (const auto& seg : segments) {
    TrackingSegment r;
    r.direction = seg.direction;
    if (seg.poses.empty()) continue;
    r.poses.push_back(seg.poses.front());
    for (std::size_t i = 1; i < seg.poses.size(); ++i) {
      const Pose2& a = seg.poses[i - 1];
      const Pose2& b = seg.poses[i];
      const double len = (b.translation() - a.translation()).norm();
      const int n = std::max(1, static_cast<int>(std::ceil(len / spacing_m)));
      for (int k = 1; k <= n; ++k) {
        const double t = static_cast<double>(k) / n;
        const double yaw = wrapAngle(a.yaw_rad + t * wrapAngle(b.yaw_rad - a.yaw_rad));
        r.poses.emplace_back(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), yaw);
      }
    }
    out.segments.push_back(std::move(r));
  }
  return out;
}

double distanceToPolyline(const std::vector<Pose2>& poses, const Eigen::Vector2d& p) {
  if (poses.empty()) return std::numeric_limits<double>::infinity();
  double best = (poses.front().translation() - p).norm();
  for (std::size_t i = 1; i < poses.size(); ++i) {
    const Eigen::Vector2d a = poses[i - 1].translation();
    const Eigen::Vector2d ab = poses[i].translation() - a;
    const double l2 = ab.squaredNorm();
    const double t = l2 > 0.0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
    best = std::min(best, (a + t * ab - p).norm());
  }
  return best;
}

double distanceToPath(const TrackingPath& path, const Eigen::Vector2d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& s : path.segments) best = std::min(best, distanceToPolyline(s.poses, p));
  return best;
}

}  // namespace sylva::control
