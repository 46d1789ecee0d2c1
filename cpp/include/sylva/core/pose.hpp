#pragma once
// Rigid transforms in the plane (SE(2)) and in space (SE(3)). Frames follow REP 103:
// x forward, y left, z up, yaw counter-clockwise about +z.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace sylva {

/// Wraps an angle to (-pi, pi].
inline double wrapAngle(double angle_rad) {
  double a = std::fmod(angle_rad + M_PI, 2.0 * M_PI);
  if (a <= 0.0) a += 2.0 * M_PI;
  return a - M_PI;
}

/// A pose in the plane: position (x, y) in metres and heading yaw in radians.
struct Pose2 {
  double x = 0.0;
  double y = 0.0;
  double yaw_rad = 0.0;

  Pose2() = default;
  Pose2(double x_m, double y_m, double yaw) : x(x_m), y(y_m), yaw_rad(yaw) {}

  Eigen::Vector2d translation() const { return {x, y}; }
  Eigen::Matrix2d rotation() const { return Eigen::Rotation2Dd(yaw_rad).toRotationMatrix(); }

  /// this * other: `other` expressed in this pose's frame, brought to the parent frame.
  Pose2 operator*(const Pose2& other) const {
    const Eigen::Vector2d t = translation() + rotation() * other.translation();
    return {t.x(), t.y(), wrapAngle(yaw_rad + other.yaw_rad)};
  }
  Pose2 inverse() const {
    const Eigen::Vector2d t = -(rotation().transpose() * translation());
    return {t.x(), t.y(), wrapAngle(-yaw_rad)};
  }
  /// Maps a point from this pose's frame to the parent frame.
  Eigen::Vector2d transform(const Eigen::Vector2d& p) const { return rotation() * p + translation(); }
  Eigen::Isometry2d isometry() const {
    Eigen::Isometry2d iso = Eigen::Isometry2d::Identity();
    iso.linear() = rotation();
    iso.translation() = translation();
    return iso;
  }
};

/// A pose in space: translation and unit quaternion.
struct Pose3 {
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();

  Pose3() = default;
  Pose3(const Eigen::Vector3d& t, const Eigen::Quaterniond& q) : translation(t), rotation(q.normalized()) {}
  explicit Pose3(const Eigen::Isometry3d& iso) : translation(iso.translation()), rotation(iso.rotation()) {}

  /// From roll, pitch, yaw (intrinsic z-y'-x'', i.e. R = Rz(yaw) Ry(pitch) Rx(roll)).
  static Pose3 fromRpy(const Eigen::Vector3d& t, double roll_rad, double pitch_rad, double yaw_rad) {
    const Eigen::Quaterniond q = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitX());
    return {t, q};
  }
  static Pose3 fromPose2(const Pose2& p, double z_m = 0.0) {
    return fromRpy({p.x, p.y, z_m}, 0.0, 0.0, p.yaw_rad);
  }

  Eigen::Isometry3d isometry() const {
    Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
    iso.linear() = rotation.toRotationMatrix();
    iso.translation() = translation;
    return iso;
  }
  Pose3 operator*(const Pose3& o) const { return {translation + rotation * o.translation, rotation * o.rotation}; }
  Pose3 inverse() const {
    const Eigen::Quaterniond qi = rotation.conjugate();
    return {-(qi * translation), qi};
  }
  Eigen::Vector3d transform(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  /// Roll, pitch, yaw (radians) of the rotation, same convention as fromRpy.
  Eigen::Vector3d rpy() const {
    const Eigen::Matrix3d r = rotation.toRotationMatrix();
    const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
    const double roll = std::atan2(r(2, 1), r(2, 2));
    const double yaw = std::atan2(r(1, 0), r(0, 0));
    return {roll, pitch, yaw};
  }
  Pose2 toPose2() const {
    return {translation.x(), translation.y(), rpy().z()};
  }
};

}  // namespace sylva
