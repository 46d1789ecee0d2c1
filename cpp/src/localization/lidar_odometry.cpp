// Scan-to-local-map LiDAR odometry on the module's point-to-plane ICP and deskewing.
#include "sylva/localization/lidar_odometry.hpp"

#include <algorithm>
#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/localization/deskew.hpp"

namespace sylva::localization {

IcpConfig LidarOdometryConfig::defaultIcp() {
  IcpConfig c;
  c.max_iterations = 60;
  return c;
}

void LidarOdometryConfig::visitFields(FieldVisitor& v) {
  v.field("min_range_m", min_range_m);
  v.field("max_range_m", max_range_m);
  v.field("scan_voxel_size_m", scan_voxel_size_m);
  v.field("keyframe_distance_m", keyframe_distance_m);
  v.field("keyframe_angle_rad", keyframe_angle_rad);
  v.field("local_map_keyframes", local_map_keyframes);
  v.field("deskew", deskew);
  v.field("deskew_rotation_max_interval_s", deskew_rotation_max_interval_s);
  v.field("estimate_sweep_rotation", estimate_sweep_rotation);
  v.nested("local_map", local_map);
  v.nested("icp", icp);
}

void LidarOdometryConfig::validate() const {
  require(std::isfinite(min_range_m) && min_range_m >= 0.0, "LidarOdometryConfig.min_range_m must be >= 0");
  require(std::isfinite(max_range_m) && max_range_m > min_range_m,
          "LidarOdometryConfig.max_range_m must be > min_range_m");
  require(std::isfinite(scan_voxel_size_m) && scan_voxel_size_m > 0.0, "LidarOdometryConfig.scan_voxel_size_m must be > 0");
  require(std::isfinite(keyframe_distance_m) && keyframe_distance_m >= 0.0,
          "LidarOdometryConfig.keyframe_distance_m must be >= 0");
  require(std::isfinite(keyframe_angle_rad) && keyframe_angle_rad >= 0.0, "LidarOdometryConfig.keyframe_angle_rad must be >= 0");
  require(local_map_keyframes >= 1 && local_map_keyframes <= 1000, "LidarOdometryConfig.local_map_keyframes must be in [1, 1000]");
  require(std::isfinite(deskew_rotation_max_interval_s) && deskew_rotation_max_interval_s >= 0.0,
          "LidarOdometryConfig.deskew_rotation_max_interval_s must be >= 0");
  local_map.validate();
  icp.validate();
}

std::optional<PointCloud> deskewSweepRotation(const PointToPlaneIcp& icp, const VoxelMap& map, const PointCloud& scan,
                                              const Pose3& pose, double voxel_size_m, double reference_time_s) {
  if (scan.empty() || !scan.hasTimestamp()) return std::nullopt;
  // Register both halves of the sweep on their own; their rotation difference over the
  // time between the halves' centres is the rotation rate within the sweep.
  const auto [lo, hi] = std::minmax_element(scan.timestamp.begin(), scan.timestamp.end());
  const double t_mid = 0.5 * (*lo + *hi);
  if (*hi - *lo <= 1e-6) return std::nullopt;
  std::vector<bool> first(scan.size());
  for (std::size_t i = 0; i < scan.size(); ++i) first[i] = scan.timestamp[i] < t_mid;
  std::vector<bool> second(first.size());
  for (std::size_t i = 0; i < first.size(); ++i) second[i] = !first[i];
  const PointCloud half_a = scan.select(first), half_b = scan.select(second);
  const IcpResult ra = icp.align(map, voxelDownsample(toMatrix3X(half_a), voxel_size_m), pose);
  const IcpResult rb = icp.align(map, voxelDownsample(toMatrix3X(half_b), voxel_size_m), pose);
  if (!ra.ok() || !rb.ok()) return std::nullopt;
  const double ta = 0.5 * (*lo + t_mid), tb = 0.5 * (t_mid + *hi);
  // Rotation-only motion in the sensor frame (the translation is already compensated).
  const Pose3 qa(Eigen::Vector3d::Zero(), ra.pose.rotation), qb(Eigen::Vector3d::Zero(), rb.pose.rotation);
  return deskewScan(scan, SensorMotion(qa, ta, qb, tb), reference_time_s);
}

void LidarOdometry::setGyro(GyroStream gyro) {
  require(poses_.empty(), "LidarOdometry.setGyro: set the gyro stream '" + gyro.name() + "' before the first scan (" +
                              std::to_string(poses_.size()) + " scans added)");
  gyro_ = std::move(gyro);
}

LidarOdometry::LidarOdometry(LidarOdometryConfig config) : config_(std::move(config)), icp_((config_.validate(), config_.icp)) {}

PointCloud LidarOdometry::cropRange(const PointCloud& scan) const {
  std::vector<bool> keep(scan.size());
  const double lo2 = config_.min_range_m * config_.min_range_m, hi2 = config_.max_range_m * config_.max_range_m;
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const double r2 = scan.xyz().row(static_cast<Eigen::Index>(i)).squaredNorm();
    keep[i] = r2 >= lo2 && r2 <= hi2;
  }
  return scan.select(keep);
}

void LidarOdometry::rebuildLocalMap() {
  Eigen::Index n = 0;
  for (const auto& k : keyframe_points_) n += k.cols();
  Eigen::Matrix3Xd all(3, n);
  Eigen::Index o = 0;
  for (const auto& k : keyframe_points_) {
    all.middleCols(o, k.cols()) = k;
    o += k.cols();
  }
  local_map_ = std::make_unique<VoxelMap>(VoxelMap::build(all, config_.local_map));
}

OdometryStep LidarOdometry::addScan(const PointCloud& scan, double time_s, const std::optional<Pose3>& prior) {
  require(!scan.empty(), "LidarOdometry.addScan: the scan is empty");
  require(scan.hasTimestamp(), "LidarOdometry.addScan: the scan has no per-point timestamps (needed for deskewing)");
  require(std::isfinite(time_s), "LidarOdometry.addScan: time_s must be finite");
  require(times_.empty() || time_s > times_.back(),
          "LidarOdometry.addScan: scans must come in time order (time " + std::to_string(time_s) +
              " after " + (times_.empty() ? std::string("-") : std::to_string(times_.back())) + ")");
  if (hasGyro()) {
    const auto [lo, hi] = std::minmax_element(scan.timestamp.begin(), scan.timestamp.end());
    const double from = std::min(*lo, time_s), to = std::max(*hi, time_s);
    require(gyro_.covers(from, to), "LidarOdometry.addScan: the scan at time_s " + std::to_string(time_s) + " spans [" +
                                        std::to_string(from) + ", " + std::to_string(to) + "] s, outside the gyro stream '" +
                                        gyro_.name() + "' [" + std::to_string(gyro_.startTime()) + ", " +
                                        std::to_string(gyro_.endTime()) + "] s");
  }
  OdometryStep step;
  const PointCloud cropped = cropRange(scan);
  require(cropped.size() >= 10, "LidarOdometry.addScan: fewer than 10 points within [min_range_m, max_range_m]");
  const bool gyro_deskew = config_.deskew && hasGyro();

  if (poses_.empty()) {
    // The first scan defines the odom frame (at the prior when there is one).
    step.pose = prior ? *prior : Pose3();
    step.initial_guess = step.pose;
    step.status = IcpStatus::Ok;
    step.keyframe = true;
    // No motion estimate yet: taken as static until the second scan, except for the rotation
    // a gyro measured.
    last_deskewed_ = gyro_deskew ? deskewScan(cropped, SensorMotion(), gyro_, time_s) : cropped;
    first_cropped_ = cropped;
    first_deskewed_ = last_deskewed_;
    const Eigen::Matrix3Xd pts = voxelDownsample(toMatrix3X(last_deskewed_), config_.local_map.voxel_size_m);
    keyframe_points_.push_back(step.pose.isometry() * pts);
    last_keyframe_pose_ = step.pose;
    rebuildLocalMap();
    poses_.push_back(step.pose);
    times_.push_back(time_s);
    last_prior_ = prior;
    return step;
  }

  // Initial guess: the prior's increment, else constant velocity, else the last pose.
  const Pose3& last = poses_.back();
  Pose3 guess = last;
  if (prior && last_prior_) {
    guess = last * (last_prior_->inverse() * *prior);
  } else if (poses_.size() >= 2) {
    guess = SensorMotion(poses_[poses_.size() - 2], times_[times_.size() - 2], last, times_.back()).poseAt(time_s);
  }
  step.initial_guess = guess;

  const bool deskew_rotation = time_s - times_.back() <= config_.deskew_rotation_max_interval_s;
  const auto deskewed = [&](const Pose3& current) {
    if (!config_.deskew) return cropped;
    // The gyro measures the rotation; the motion estimate gives the translation.
    if (gyro_deskew) return deskewScan(cropped, SensorMotion(last, times_.back(), current, time_s), gyro_, time_s);
    // Translation-only: the previous position with the current attitude, so the velocity is
    // expressed in the current sensor frame and the rotation rate is zero.
    const Pose3 from = deskew_rotation ? last : Pose3(last.translation, current.rotation);
    return deskewScan(cropped, SensorMotion(from, times_.back(), current, time_s), time_s);
  };
  PointCloud desk = deskewed(guess);
  Eigen::Matrix3Xd source = voxelDownsample(toMatrix3X(desk), config_.scan_voxel_size_m);
  IcpResult r = icp_.align(*local_map_, source, guess);
  if (r.ok() && config_.deskew) {
    // Second pass: deskew with the registered motion, refine from the registered pose.
    desk = deskewed(r.pose);
    source = voxelDownsample(toMatrix3X(desk), config_.scan_voxel_size_m);
    const IcpResult r2 = icp_.align(*local_map_, source, r.pose);
    if (r2.ok()) r = r2;
  }
  if (r.ok() && config_.deskew && config_.estimate_sweep_rotation && !deskew_rotation && !gyro_deskew) {
    if (auto desk_rot = deskewSweepRotation(icp_, *local_map_, desk, r.pose, config_.scan_voxel_size_m, time_s)) {
      const Eigen::Matrix3Xd src = voxelDownsample(toMatrix3X(*desk_rot), config_.scan_voxel_size_m);
      const IcpResult r3 = icp_.align(*local_map_, src, r.pose);
      if (r3.ok()) {
        r = r3;
        desk = std::move(*desk_rot);
        source = src;
      }
    }
  }
  step.status = r.status;
  step.iterations = r.iterations;
  step.rmse_m = r.rmse_m;
  step.inlier_ratio = r.inlier_ratio;
  step.source_points = static_cast<std::size_t>(source.cols());
  if (r.ok()) {
    step.registered = true;
    step.pose = r.pose;
    step.covariance = r.covariance;
  } else {
    step.pose = guess;
    ++failures_;
  }
  last_deskewed_ = std::move(desk);

  if (poses_.size() == 1 && config_.deskew && step.registered) {
    // The first scan was inserted skewed (no motion known then); every later scan would
    // inherit its skew as a bias. Deskew it now with the first motion estimate.
    if (gyro_deskew) {
      first_deskewed_ = deskewScan(first_cropped_, SensorMotion(poses_[0], times_[0], step.pose, time_s), gyro_, times_[0]);
    } else {
      const Pose3 from = deskew_rotation ? poses_[0] : Pose3(poses_[0].translation, step.pose.rotation);
      const Pose3 to = deskew_rotation ? step.pose : Pose3(step.pose.translation, step.pose.rotation);
      first_deskewed_ = deskewScan(first_cropped_, SensorMotion(from, times_[0], to, time_s), times_[0]);
    }
    first_cropped_ = PointCloud();
    if (keyframe_points_.size() == 1) {
      keyframe_points_.front() =
          poses_[0].isometry() * voxelDownsample(toMatrix3X(first_deskewed_), config_.local_map.voxel_size_m);
      rebuildLocalMap();
      // Register again against the corrected map.
      Eigen::Matrix3Xd src = voxelDownsample(toMatrix3X(last_deskewed_), config_.scan_voxel_size_m);
      const IcpResult r3 = icp_.align(*local_map_, src, step.pose);
      if (r3.ok()) {
        step.pose = r3.pose;
        step.covariance = r3.covariance;
        step.rmse_m = r3.rmse_m;
        step.inlier_ratio = r3.inlier_ratio;
      }
    }
  }

  // Keyframe: far enough from the last one, and only registered scans (a failed scan's
  // pose is a guess; inserting it would smear the local map).
  const double moved = (step.pose.translation - last_keyframe_pose_.translation).norm();
  const double turned = rotationAngle(last_keyframe_pose_, step.pose);
  if (step.registered && (moved >= config_.keyframe_distance_m || turned >= config_.keyframe_angle_rad)) {
    step.keyframe = true;
    const Eigen::Matrix3Xd pts = voxelDownsample(toMatrix3X(last_deskewed_), config_.local_map.voxel_size_m);
    keyframe_points_.push_back(step.pose.isometry() * pts);
    while (static_cast<int>(keyframe_points_.size()) > config_.local_map_keyframes) keyframe_points_.pop_front();
    last_keyframe_pose_ = step.pose;
    rebuildLocalMap();
  }
  poses_.push_back(step.pose);
  times_.push_back(time_s);
  last_prior_ = prior;
  return step;
}

}  // namespace sylva::localization
