// IcpLocalizer: prediction, deskewing, preprocessing, ICP and the accept/reject logic.
#include "sylva/localization/icp_localizer.hpp"

#include <chrono>
#include <cmath>
#include <string>

#include "sylva/core/error.hpp"

namespace sylva::localization {

const char* localizationStatusName(LocalizationStatus status) {
  switch (status) {
    case LocalizationStatus::Ok: return "ok";
    case LocalizationStatus::LowConfidence: return "low_confidence";
    case LocalizationStatus::Lost: return "lost";
    case LocalizationStatus::NotInitialized: return "not_initialized";
  }
  return "unknown";
}

void IcpLocalizerConfig::visitFields(FieldVisitor& v) {
  v.field("scan_voxel_size_m", scan_voxel_size_m);
  v.field("max_scan_points", max_scan_points);
  v.field("min_range_m", min_range_m);
  v.field("max_range_m", max_range_m);
  v.field("deskew", deskew);
  v.field("accept_not_converged", accept_not_converged);
  v.field("max_consecutive_failures", max_consecutive_failures);
  v.field("prediction_translation_variance_m2", prediction_translation_variance_m2);
  v.field("prediction_rotation_variance_rad2", prediction_rotation_variance_rad2);
  v.nested("icp", icp);
}

void IcpLocalizerConfig::validate() const {
  require(scan_voxel_size_m > 0.0, "IcpLocalizerConfig.scan_voxel_size_m must be > 0");
  require(max_scan_points >= 10, "IcpLocalizerConfig.max_scan_points must be >= 10");
  require(min_range_m >= 0.0, "IcpLocalizerConfig.min_range_m must be >= 0");
  require(max_range_m > min_range_m, "IcpLocalizerConfig.max_range_m must be > min_range_m");
  require(max_consecutive_failures >= 1, "IcpLocalizerConfig.max_consecutive_failures must be >= 1");
  require(prediction_translation_variance_m2 >= 0.0,
          "IcpLocalizerConfig.prediction_translation_variance_m2 must be >= 0");
  require(prediction_rotation_variance_rad2 >= 0.0, "IcpLocalizerConfig.prediction_rotation_variance_rad2 must be >= 0");
  icp.validate();
}

Eigen::Matrix3Xd cropRange(const Eigen::Matrix3Xd& points, double min_range_m, double max_range_m) {
  const double lo = min_range_m * min_range_m, hi = max_range_m * max_range_m;
  Eigen::Matrix3Xd out(3, points.cols());
  Eigen::Index k = 0;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const double r2 = points.col(i).squaredNorm();
    if (r2 >= lo && r2 <= hi && points.col(i).allFinite()) out.col(k++) = points.col(i);
  }
  out.conservativeResize(3, k);
  return out;
}

Eigen::Matrix3Xd strideSubsample(const Eigen::Matrix3Xd& points, int max_points) {
  const auto n = points.cols();
  if (max_points <= 0 || n <= max_points) return points;
  Eigen::Matrix3Xd out(3, max_points);
  // Evenly spaced indices over the whole set (voxel order follows the sweep, so every
  // azimuth keeps its share).
  for (Eigen::Index k = 0; k < max_points; ++k) out.col(k) = points.col(k * n / max_points);
  return out;
}

IcpLocalizer::IcpLocalizer(std::shared_ptr<const VoxelMap> map, IcpLocalizerConfig config)
    : map_(std::move(map)), config_(std::move(config)), icp_((config_.validate(), config_.icp)) {
  require(map_ != nullptr && !map_->empty(), "IcpLocalizer: the map is empty");
}

void IcpLocalizer::initialize(const Pose3& pose, double time_s, const std::optional<Pose3>& odometry_pose) {
  require(pose.translation.allFinite() && pose.rotation.coeffs().allFinite(), "IcpLocalizer::initialize: pose is not finite");
  require(std::isfinite(time_s), "IcpLocalizer::initialize: time_s is not finite");
  initialized_ = true;
  pose_ = pose;
  time_s_ = time_s;
  prev_pose_.reset();
  odometry_ = odometry_pose;
  failures_ = 0;
  covariance_ = Matrix6d::Identity() * 1e-4;
}

Eigen::Matrix3Xd IcpLocalizer::preprocess(const PointCloud& scan, const SensorMotion& motion, double time_s) const {
  Eigen::Matrix3Xd pts;
  if (config_.deskew && scan.hasTimestamp()) {
    pts = toMatrix3X(deskewScan(scan, motion, time_s));
  } else {
    pts = toMatrix3X(scan);
  }
  pts = cropRange(pts, config_.min_range_m, config_.max_range_m);
  pts = voxelDownsample(pts, config_.scan_voxel_size_m);
  return strideSubsample(pts, config_.max_scan_points);
}

LocalizationResult IcpLocalizer::update(const PointCloud& scan, double time_s, const std::optional<Pose3>& odometry_pose) {
  const auto t0 = std::chrono::steady_clock::now();
  LocalizationResult out;
  if (!initialized_) return out;
  require(std::isfinite(time_s), "IcpLocalizer::update: time_s is not finite");

  // Prediction: odometry increment, else constant velocity from the last two poses.
  Pose3 prediction = pose_;
  if (odometry_pose && odometry_) {
    prediction = pose_ * (odometry_->inverse() * *odometry_pose);
  } else if (prev_pose_ && time_s_ > prev_time_s_) {
    prediction = SensorMotion(*prev_pose_, prev_time_s_, pose_, time_s_).poseAt(time_s);
  }
  out.prediction = prediction;

  // Motion during the sweep: the straight interpolation from the last pose to the
  // prediction (both in the map frame).
  SensorMotion motion;
  if (time_s > time_s_) motion = SensorMotion(pose_, time_s_, prediction, time_s);
  const Eigen::Matrix3Xd pts = preprocess(scan, motion, time_s);
  out.scan_points_used = static_cast<int>(pts.cols());
  out.icp = icp_.align(*map_, pts, prediction);

  const bool accept = out.icp.ok() || (config_.accept_not_converged && out.icp.status == IcpStatus::NotConverged);
  prev_pose_ = pose_;
  prev_time_s_ = time_s_;
  if (accept) {
    pose_ = out.icp.pose;
    covariance_ = out.icp.covariance;
    failures_ = 0;
    out.status = LocalizationStatus::Ok;
  } else {
    // Do not jump: dead-reckon on the prediction and grow the uncertainty.
    pose_ = prediction;
    for (int i = 0; i < 3; ++i) {
      covariance_(i, i) += config_.prediction_translation_variance_m2;
      covariance_(i + 3, i + 3) += config_.prediction_rotation_variance_rad2;
    }
    ++failures_;
    out.status = failures_ >= config_.max_consecutive_failures ? LocalizationStatus::Lost
                                                               : LocalizationStatus::LowConfidence;
  }
  time_s_ = time_s;
  if (odometry_pose) odometry_ = odometry_pose;
  out.pose = pose_;
  out.covariance = covariance_;
  out.consecutive_failures = failures_;
  out.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace sylva::localization
