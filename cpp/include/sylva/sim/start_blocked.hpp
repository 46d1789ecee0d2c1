#pragma once
// The simulated machine's refusal of a start pose where a part of the machine overlaps a
// trunk or an obstacle of the world. A distinct type, so that a caller that turns this one
// refusal into a report (the demo: "the map does not show what blocks it") does not take a
// bad configuration or world for it; it is still an InvalidArgument (ValueError in Python).
#include "sylva/core/error.hpp"

namespace sylva::sim {

/// A start pose the simulated machine cannot stand at: what() names the start, the part of
/// the machine and what blocks it, and what to do.
class StartBlocked : public InvalidArgument {
 public:
  /// `message` as InvalidArgument's; (x, y, yaw) the refused start in the map frame.
  StartBlocked(const std::string& message, double x_m, double y_m, double yaw_rad)
      : InvalidArgument(message), x_m(x_m), y_m(y_m), yaw_rad(yaw_rad) {}

  double x_m;      ///< the refused start, map frame
  double y_m;      ///< see x_m
  double yaw_rad;  ///< see x_m
};

}  // namespace sylva::sim
