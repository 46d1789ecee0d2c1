#pragma once
// The rotation of a rotation vector (axis times angle, rad): what a constant body rate w
// turns in time dt is exp(w dt). Shared by the constant-velocity deskew and the gyro stream.
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace sylva::localization {

inline Eigen::Quaterniond expRotation(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-12) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle));
}

}  // namespace sylva::localization
