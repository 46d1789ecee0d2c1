#pragma once
// Scan deskewing (motion compensation). A spinning LiDAR measures its columns one after
// the other while the machine moves, so a raw scan (every point in the sensor frame at its
// own time) is skewed. Given the sensor's motion over the sweep (from odometry / IMU or
// from the previous localized poses) every point is re-expressed in the sensor frame at
// one reference time: p_ref = T(t_ref)^-1 T(t_i) p_i.
#include <Eigen/Core>

#include "sylva/core/point_cloud.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/localization/gyro_stream.hpp"

namespace sylva::localization {

/// The sensor's trajectory over a short interval: two poses (in any fixed frame, e.g.
/// odom or map) at two times, interpolated and extrapolated with linear translation and
/// slerp-like rotation (constant velocity). Default: a static sensor.
class SensorMotion {
 public:
  SensorMotion() = default;
  /// Throws InvalidArgument unless time_b_s > time_a_s.
  SensorMotion(const Pose3& pose_a, double time_a_s, const Pose3& pose_b, double time_b_s);
  /// Constant velocity in the sensor frame (linear m/s, angular rad/s) starting at the
  /// identity at time 0.
  static SensorMotion fromVelocity(const Eigen::Vector3d& linear_mps, const Eigen::Vector3d& angular_radps);

  /// The sensor pose at time t (fixed frame).
  Pose3 poseAt(double time_s) const;
  /// The sensor frame at `to_s` expressed in the sensor frame at `from_s`: T(from)^-1 T(to).
  Pose3 relative(double from_s, double to_s) const;
  /// Whether there is no motion (every time gives pose_a).
  bool isStatic() const { return static_; }

 private:
  Pose3 pose_a_;
  double time_a_s_ = 0.0;
  double time_b_s_ = 1.0;
  Eigen::Vector3d velocity_mps_ = Eigen::Vector3d::Zero();      // fixed frame
  Eigen::Vector3d rotation_rate_radps_ = Eigen::Vector3d::Zero();  // body frame of pose_a (axis-angle rate)
  bool static_ = true;
};

/// Re-expresses every point of `scan` (sensor frame at its own timestamp) in the sensor
/// frame at `reference_time_s`. Attributes are kept. Throws InvalidArgument if the scan has
/// no per-point timestamps (the message names the scan). Single-threaded for small scans,
/// TBB for large ones; the result does not depend on the thread count.
PointCloud deskewScan(const PointCloud& scan, const SensorMotion& motion, double reference_time_s);

/// The same with the rotation measured by a gyro: each point's rotation to the reference
/// time is `gyro.rotation(reference_time_s, t_i)`, its translation is the one of `motion`
/// (R_m(t_ref)^T (p_m(t_i) - p_m(t_ref)); a static motion gives a rotation-only deskew).
/// InvalidArgument if the scan has no per-point timestamps, or if the gyro stream does not
/// cover the scan's time span and the reference time (the message names both).
PointCloud deskewScan(const PointCloud& scan, const SensorMotion& motion, const GyroStream& gyro, double reference_time_s);

}  // namespace sylva::localization
