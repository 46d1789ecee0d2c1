#pragma once
// Internal: the end of one motion primitive of sylva's lattice searches (hybrid A*, its
// heading-aware cost-to-go, the start escape): an arc of constant curvature. One function,
// so that a cost the guide computes is that of the curve hybrid A* drives, and the escape
// drives the same curves.
#include <cmath>

#include "sylva/core/pose.hpp"

namespace sylva::planning::detail {

/// The pose after driving the signed arc length `s` (negative: backward) at the signed
/// curvature `k` (1/m, 0 = straight) from `p`.
inline Pose2 alongArc(const Pose2& p, double s, double k) {
  if (k == 0.0) return Pose2(p.x + s * std::cos(p.yaw_rad), p.y + s * std::sin(p.yaw_rad), p.yaw_rad);
  const double psi = p.yaw_rad;
  const double dpsi = s * k;
  return Pose2(p.x + (std::sin(psi + dpsi) - std::sin(psi)) / k, p.y - (std::cos(psi + dpsi) - std::cos(psi)) / k,
               wrapAngle(psi + dpsi));
}

}  // namespace sylva::planning::detail
