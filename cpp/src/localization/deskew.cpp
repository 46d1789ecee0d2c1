// Scan deskewing from a constant-velocity motion estimate.
#include "sylva/localization/deskew.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>

#include "rotation_vector.hpp"
#include "sylva/core/error.hpp"

namespace sylva::localization {

SensorMotion::SensorMotion(const Pose3& pose_a, double time_a_s, const Pose3& pose_b, double time_b_s)
    : pose_a_(pose_a), time_a_s_(time_a_s), time_b_s_(time_b_s), static_(false) {
  require(std::isfinite(time_a_s) && std::isfinite(time_b_s) && time_b_s > time_a_s,
          "SensorMotion: time_b_s must be > time_a_s (got " + std::to_string(time_a_s) + ", " +
              std::to_string(time_b_s) + ")");
  const double dt = time_b_s - time_a_s;
  velocity_mps_ = (pose_b.translation - pose_a.translation) / dt;
  // Rotation as a body-frame rate: R(t) = R_a exp((t - t_a) w); at t_b it is R_b exactly,
  // which is what slerp from R_a to R_b gives as well.
  const Eigen::AngleAxisd aa(pose_a.rotation.conjugate() * pose_b.rotation);
  rotation_rate_radps_ = aa.axis() * wrapAngle(aa.angle()) / dt;
}

SensorMotion SensorMotion::fromVelocity(const Eigen::Vector3d& linear_mps, const Eigen::Vector3d& angular_radps) {
  require(linear_mps.allFinite() && angular_radps.allFinite(), "SensorMotion::fromVelocity: non-finite velocity");
  SensorMotion m;
  m.static_ = false;
  m.time_a_s_ = 0.0;
  m.time_b_s_ = 1.0;
  m.velocity_mps_ = linear_mps;  // pose_a is the identity, so the fixed frame is the sensor frame at t = 0
  m.rotation_rate_radps_ = angular_radps;
  return m;
}

Pose3 SensorMotion::poseAt(double time_s) const {
  if (static_) return pose_a_;
  const double dt = time_s - time_a_s_;
  return {pose_a_.translation + velocity_mps_ * dt, pose_a_.rotation * expRotation(rotation_rate_radps_ * dt)};
}

Pose3 SensorMotion::relative(double from_s, double to_s) const {
  if (static_) return Pose3();
  return poseAt(from_s).inverse() * poseAt(to_s);
}

namespace {

void requireTimestamps(const PointCloud& scan, double reference_time_s) {
  require(scan.hasTimestamp(), "deskewScan: the scan has no per-point timestamps (needed to undo the motion)");
  require(scan.timestamp.size() == scan.size(), "deskewScan: the scan has " + std::to_string(scan.timestamp.size()) +
                                                    " timestamps for " + std::to_string(scan.size()) + " points");
  require(std::isfinite(reference_time_s), "deskewScan: reference_time_s is not finite");
}

/// Moves every point by relativeAt(t) (the sensor frame at t in the reference frame).
template <class RelativeAt>
PointCloud applyRelativeMotion(const PointCloud& scan, const RelativeAt& relativeAt) {
  PointCloud out = scan;
  auto& xyz = out.xyz();
  const auto n = scan.size();
  const auto body = [&](const tbb::blocked_range<std::size_t>& range) {
    // Points of one column share a timestamp: reuse the transform while it does not change.
    double last_t = std::nan("");
    Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
    Eigen::Vector3d trans = Eigen::Vector3d::Zero();
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      const double t = scan.timestamp[i];
      if (!(t == last_t)) {
        const Pose3 rel = relativeAt(t);
        rot = rel.rotation.toRotationMatrix();
        trans = rel.translation;
        last_t = t;
      }
      const auto row = static_cast<Eigen::Index>(i);
      const Eigen::Vector3d p = xyz.row(row).transpose();
      xyz.row(row) = (rot * p + trans).transpose();
    }
  };
  if (n < 100000) {
    body(tbb::blocked_range<std::size_t>(0, n));
  } else {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192), body);
  }
  return out;
}

}  // namespace

PointCloud deskewScan(const PointCloud& scan, const SensorMotion& motion, double reference_time_s) {
  requireTimestamps(scan, reference_time_s);
  if (motion.isStatic()) return scan;
  const Pose3 ref_inv = motion.poseAt(reference_time_s).inverse();
  return applyRelativeMotion(scan, [&](double t) { return ref_inv * motion.poseAt(t); });
}

PointCloud deskewScan(const PointCloud& scan, const SensorMotion& motion, const GyroStream& gyro, double reference_time_s) {
  requireTimestamps(scan, reference_time_s);
  if (scan.empty()) return scan;
  const auto [lo, hi] = std::minmax_element(scan.timestamp.begin(), scan.timestamp.end());
  const double from = std::min(*lo, reference_time_s), to = std::max(*hi, reference_time_s);
  require(gyro.covers(from, to),
          "deskewScan: the gyro stream '" + gyro.name() + "' " +
              (gyro.empty() ? std::string("is empty")
                            : "covers [" + std::to_string(gyro.startTime()) + ", " + std::to_string(gyro.endTime()) + "] s") +
              ", the scan needs [" + std::to_string(from) + ", " + std::to_string(to) + "] s");
  const Pose3 ref = motion.poseAt(reference_time_s);
  const Eigen::Quaterniond ref_rot_inv = ref.rotation.conjugate();
  const Eigen::Quaterniond gyro_ref_inv = gyro.attitude(reference_time_s).conjugate();
  return applyRelativeMotion(scan, [&](double t) {
    const Eigen::Vector3d translation =
        motion.isStatic() ? Eigen::Vector3d::Zero() : Eigen::Vector3d(ref_rot_inv * (motion.poseAt(t).translation - ref.translation));
    return Pose3(translation, (gyro_ref_inv * gyro.attitude(t)).normalized());
  });
}

}  // namespace sylva::localization
