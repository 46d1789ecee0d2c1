#pragma once
// Converts the base planner's result (planning::PlanResult: dense segments split at cusps)
// into the path the chassis controllers track (control::TrackingPath). Header-only: it only
// reads planning's plain structs, so the control library gains no link dependency.
#include <string>

#include "sylva/control/tracking_path.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/base_planner.hpp"

namespace sylva::control {

/// The tracking path of planner segments; direction +1 -> Forward, -1 -> Backward. Empty
/// segments are dropped. InvalidArgument when a direction is neither +1 nor -1 or no
/// segment has a pose.
inline TrackingPath trackingPathFromSegments(const std::vector<planning::PathSegment>& segments) {
  TrackingPath path;
  for (std::size_t i = 0; i < segments.size(); ++i) {
    const planning::PathSegment& s = segments[i];
    if (s.direction != 1 && s.direction != -1) {
      throw InvalidArgument("trackingPathFromSegments: segment " + std::to_string(i) + " has direction " +
                            std::to_string(s.direction) + " (want +1 or -1)");
    }
    if (s.poses.empty()) continue;
    TrackingSegment t;
    t.direction = s.direction > 0 ? DriveDirection::Forward : DriveDirection::Backward;
    t.poses = s.poses;
    path.segments.push_back(std::move(t));
  }
  if (path.segments.empty()) throw InvalidArgument("trackingPathFromSegments: the plan has no poses");
  path.validate();
  return path;
}

/// The tracking path of a successful plan; InvalidArgument naming the status otherwise.
inline TrackingPath trackingPathFromPlan(const planning::PlanResult& plan) {
  if (!plan.success()) {
    throw InvalidArgument(std::string("trackingPathFromPlan: the plan did not succeed (") +
                          planning::toString(plan.status) + ")");
  }
  return trackingPathFromSegments(plan.path);
}

}  // namespace sylva::control
