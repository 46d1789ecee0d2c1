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
/// As a transform parent_T_child it maps coordinates of the child frame (the pose's own)
/// to the parent frame (e.g. a base pose in the map frame: map_T_base).
struct Pose2 {
  double x = 0.0;        ///< position along the parent frame's x axis (m)
  double y = 0.0;        ///< position along the parent frame's y axis (m)
  double yaw_rad = 0.0;  ///< heading: angle of the pose's x axis from the parent's x axis, counter-clockwise (rad)

  /// The identity (origin, yaw 0).
  Pose2() = default;
  /// Position (`x_m`, `y_m`) in metres and heading `yaw` in radians, in the parent frame.
  Pose2(double x_m, double y_m, double yaw) : x(x_m), y(y_m), yaw_rad(yaw) {}

  /// Position (x, y) in the parent frame (m).
  Eigen::Vector2d translation() const { return {x, y}; }
  /// 2 x 2 rotation by yaw_rad (child axes in parent coordinates).
  Eigen::Matrix2d rotation() const { return Eigen::Rotation2Dd(yaw_rad).toRotationMatrix(); }

  /// this * other: `other` expressed in this pose's frame, brought to the parent frame.
  Pose2 operator*(const Pose2& other) const {
    const Eigen::Vector2d t = translation() + rotation() * other.translation();
    return {t.x(), t.y(), wrapAngle(yaw_rad + other.yaw_rad)};
  }
  /// The inverse transform child_T_parent (yaw wrapped to (-pi, pi]).
  Pose2 inverse() const {
    const Eigen::Vector2d t = -(rotation().transpose() * translation());
    return {t.x(), t.y(), wrapAngle(-yaw_rad)};
  }
  /// Maps a point from this pose's frame to the parent frame.
  Eigen::Vector2d transform(const Eigen::Vector2d& p) const { return rotation() * p + translation(); }
  /// The same transform as an Eigen isometry.
  Eigen::Isometry2d isometry() const {
    Eigen::Isometry2d iso = Eigen::Isometry2d::Identity();
    iso.linear() = rotation();
    iso.translation() = translation();
    return iso;
  }
};

/// A pose in space: translation and unit quaternion. As a transform parent_T_child it maps
/// coordinates of the child frame to the parent frame (e.g. map_T_base, base_T_sensor).
struct Pose3 {
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();             ///< child origin in the parent frame (m)
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();      ///< child axes in the parent frame (unit quaternion)

  /// The identity.
  Pose3() = default;
  /// Translation `t` (m, parent frame) and rotation `q` (normalised here).
  Pose3(const Eigen::Vector3d& t, const Eigen::Quaterniond& q) : translation(t), rotation(q.normalized()) {}
  /// From an Eigen isometry (its linear part must be a rotation).
  explicit Pose3(const Eigen::Isometry3d& iso) : translation(iso.translation()), rotation(iso.rotation()) {}

  /// From roll, pitch, yaw (intrinsic z-y'-x'', i.e. R = Rz(yaw) Ry(pitch) Rx(roll)).
  static Pose3 fromRpy(const Eigen::Vector3d& t, double roll_rad, double pitch_rad, double yaw_rad) {
    const Eigen::Quaterniond q = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitX());
    return {t, q};
  }
  /// The planar pose `p` lifted to space at height `z_m` (m): roll and pitch 0, yaw p.yaw_rad.
  static Pose3 fromPose2(const Pose2& p, double z_m = 0.0) {
    return fromRpy({p.x, p.y, z_m}, 0.0, 0.0, p.yaw_rad);
  }

  /// The same transform as an Eigen isometry.
  Eigen::Isometry3d isometry() const {
    Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
    iso.linear() = rotation.toRotationMatrix();
    iso.translation() = translation;
    return iso;
  }
  /// Composition a_T_c = a_T_b * b_T_c: `o` expressed in this pose's frame, brought to the parent frame.
  Pose3 operator*(const Pose3& o) const { return {translation + rotation * o.translation, rotation * o.rotation}; }
  /// The inverse transform child_T_parent.
  Pose3 inverse() const {
    const Eigen::Quaterniond qi = rotation.conjugate();
    return {-(qi * translation), qi};
  }
  /// Maps a point `p` (m) from this pose's frame to the parent frame.
  Eigen::Vector3d transform(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  /// Roll, pitch, yaw (radians) of the rotation, same convention as fromRpy.
  Eigen::Vector3d rpy() const {
    const Eigen::Matrix3d r = rotation.toRotationMatrix();
    const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
    const double roll = std::atan2(r(2, 1), r(2, 2));
    const double yaw = std::atan2(r(1, 0), r(0, 0));
    return {roll, pitch, yaw};
  }
  /// The planar part: (x, y) of the translation and the yaw of rpy() (roll and pitch dropped).
  Pose2 toPose2() const {
    return {translation.x(), translation.y(), rpy().z()};
  }
};

}  // namespace sylva
