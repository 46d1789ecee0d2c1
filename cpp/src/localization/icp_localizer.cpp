// IcpLocalizer: prediction, deskewing, preprocessing, ICP and the accept/reject logic.
#include "sylva/localization/icp_localizer.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <map>
#include <cmath>
#include <string>

#include "sylva/core/error.hpp"
#include "sylva/localization/deskew.hpp"

namespace sylva::localization {

const char* localizationStatusName(LocalizationStatus status) {
  switch (status) {
    case LocalizationStatus::Ok: return "ok";
    case LocalizationStatus::LowConfidence: return "low_confidence";
    case LocalizationStatus::Lost: return "lost";
    case LocalizationStatus::NotInitialized: return "not_initialized";
    case LocalizationStatus::Partial: return "partial";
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
  v.field("not_converged_max_step_m", not_converged_max_step_m);
  v.field("not_converged_max_step_rad", not_converged_max_step_rad);
  v.field("estimate_sweep_motion", estimate_sweep_motion);
  v.field("sweep_check_inlier_ratio", sweep_check_inlier_ratio);
  v.field("sweep_check_rmse_m", sweep_check_rmse_m);
  v.field("sweep_check_tilt_rad", sweep_check_tilt_rad);
  v.field("sweep_min_inlier_ratio", sweep_min_inlier_ratio);
  v.field("sweep_motion_sigma_m", sweep_motion_sigma_m);
  v.field("sweep_motion_sigma_rad", sweep_motion_sigma_rad);
  v.field("partial_when_degenerate", partial_when_degenerate);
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
  require(not_converged_max_step_m > 0.0, "IcpLocalizerConfig.not_converged_max_step_m must be > 0");
  require(not_converged_max_step_rad > 0.0, "IcpLocalizerConfig.not_converged_max_step_rad must be > 0");
  require(sweep_check_inlier_ratio >= 0.0 && sweep_check_inlier_ratio <= 1.0,
          "IcpLocalizerConfig.sweep_check_inlier_ratio must be in [0, 1]");
  require(sweep_check_rmse_m > 0.0, "IcpLocalizerConfig.sweep_check_rmse_m must be > 0");
  require(sweep_check_tilt_rad > 0.0, "IcpLocalizerConfig.sweep_check_tilt_rad must be > 0");
  require(sweep_min_inlier_ratio >= 0.0 && sweep_min_inlier_ratio <= 1.0,
          "IcpLocalizerConfig.sweep_min_inlier_ratio must be in [0, 1]");
  require(sweep_motion_sigma_m > 0.0, "IcpLocalizerConfig.sweep_motion_sigma_m must be > 0");
  require(sweep_motion_sigma_rad > 0.0, "IcpLocalizerConfig.sweep_motion_sigma_rad must be > 0");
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

bool IcpLocalizer::acceptable(const IcpResult& r) const {
  if (r.ok()) return true;
  return config_.accept_not_converged && r.status == IcpStatus::NotConverged &&
         r.last_step_m <= config_.not_converged_max_step_m && r.last_step_rad <= config_.not_converged_max_step_rad;
}

bool IcpLocalizer::partiallyAcceptable(const IcpResult& r, const Pose3& guess) const {
  if (!config_.partial_when_degenerate || r.status != IcpStatus::Degenerate) return false;
  const IcpHealth& h = r.health;
  const IcpConfig& c = config_.icp;
  if (h.too_few_correspondences || h.low_overlap || h.high_residual) return false;
  if (r.translation_eigenvalues(1) < c.min_translation_information ||
      r.rotation_eigenvalues(0) < c.min_rotation_information_m2 || !r.weakest_direction.allFinite() ||
      r.weakest_direction.norm() < 0.5)
    return false;
  const Eigen::Vector3d u = r.weakest_direction.normalized();
  const auto across = [&](const Eigen::Vector3d& v) { return (v - u * u.dot(v)).norm(); };
  if (across(r.pose.translation - guess.translation) > c.max_pose_jump_m || rotationAngle(guess, r.pose) > c.max_pose_jump_rad)
    return false;
  // Converged, or stopped at the cap with a small last step across u (as acceptable()).
  return h.converged ||
         (config_.accept_not_converged && across(r.last_step.head<3>()) <= config_.not_converged_max_step_m &&
          r.last_step.tail<3>().norm() <= config_.not_converged_max_step_rad);
}

namespace {

// The jump check against the prediction (a refinement started elsewhere measures its jump
// from its own start).
void recheckJump(IcpResult& r, const Pose3& prediction, const IcpConfig& c) {
  r.jump_m = (r.pose.translation - prediction.translation).norm();
  r.jump_rad = rotationAngle(prediction, r.pose);
  r.health.pose_jump = r.jump_m > c.max_pose_jump_m || r.jump_rad > c.max_pose_jump_rad;
  if (r.health.pose_jump &&
      (r.status == IcpStatus::Ok || r.status == IcpStatus::NotConverged || r.status == IcpStatus::HighResidual))
    r.status = IcpStatus::PoseJump;
}


// Angle (rad) between the up directions of two poses: the roll/pitch disagreement.
double tiltBetween(const Pose3& a, const Pose3& b) {
  const Eigen::Vector3d ua = a.rotation.conjugate() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d ub = b.rotation.conjugate() * Eigen::Vector3d::UnitZ();
  return std::atan2(ua.cross(ub).norm(), ua.dot(ub));
}

}  // namespace

bool IcpLocalizer::registerWithSweepMotion(const PointCloud& scan, const SensorMotion& motion, double time_s,
                                           const Pose3& start, IcpResult& result, int& points_used) const {
  // Range crop, keeping the timestamps; deskew with the prior motion (the sweep estimate
  // is the correction on top of it).
  const double lo2 = config_.min_range_m * config_.min_range_m, hi2 = config_.max_range_m * config_.max_range_m;
  std::vector<bool> keep(scan.size());
  const auto& xyz = scan.xyz();
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    const double r2 = xyz.row(row).squaredNorm();
    keep[i] = r2 >= lo2 && r2 <= hi2 && xyz.row(row).allFinite();
  }
  const PointCloud desk = deskewScan(scan.select(keep), motion, time_s);
  if (desk.size() < 20) return false;
  const double t_end = *std::max_element(desk.timestamp.begin(), desk.timestamp.end());
  if (t_end - time_s < 1e-6) return false;
  // Voxel filter that keeps the time: one centroid (position and time) per voxel and
  // quarter of the sweep, so that the seam of a full revolution (first and last columns
  // side by side) does not average the two ends of the sweep.
  const double inv = 1.0 / config_.scan_voxel_size_m, inv_dt = 1.0 / (t_end - time_s);
  struct Cell {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double tau = 0.0;
    int n = 0;
  };
  std::map<std::array<std::int64_t, 4>, std::size_t> slot;
  std::vector<Cell> cells;
  const PointMatrix& dxyz = desk.xyz();
  for (std::size_t i = 0; i < desk.size(); ++i) {
    const Eigen::Vector3d p = dxyz.row(static_cast<Eigen::Index>(i)).transpose();
    const double tau = std::clamp((desk.timestamp[i] - time_s) * inv_dt, 0.0, 1.0);
    const std::array<std::int64_t, 4> key{static_cast<std::int64_t>(std::floor(p.x() * inv)),
                                          static_cast<std::int64_t>(std::floor(p.y() * inv)),
                                          static_cast<std::int64_t>(std::floor(p.z() * inv)),
                                          std::min<std::int64_t>(3, static_cast<std::int64_t>(tau * 4.0))};
    const auto [it, inserted] = slot.emplace(key, cells.size());
    if (inserted) cells.emplace_back();
    Cell& c = cells[it->second];
    c.sum += p;
    c.tau += tau;
    ++c.n;
  }
  // Evenly strided cap, in first-hit order (deterministic), as strideSubsample.
  const auto n_cells = static_cast<Eigen::Index>(cells.size());
  const Eigen::Index n_keep = std::min<Eigen::Index>(n_cells, config_.max_scan_points);
  Eigen::Matrix3Xd pts(3, n_keep);
  Eigen::VectorXd tau(n_keep);
  for (Eigen::Index k = 0; k < n_keep; ++k) {
    const Cell& c = cells[static_cast<std::size_t>(k * n_cells / n_keep)];
    pts.col(k) = c.sum / c.n;
    tau(k) = c.tau / c.n;
  }
  points_used = static_cast<int>(n_keep);
  result = icp_.alignSweep(*map_, pts, tau, start, config_.sweep_motion_sigma_m, config_.sweep_motion_sigma_rad);
  return true;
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

  // A distorted-looking result (but not one the geometry cannot fix: degenerate, too few
  // points) gets a second registration with the sweep motion estimated from the scan.
  const IcpStatus s0 = out.icp.status;
  const bool fixable = s0 == IcpStatus::Ok || s0 == IcpStatus::NotConverged || s0 == IcpStatus::LowOverlap ||
                       s0 == IcpStatus::HighResidual || s0 == IcpStatus::PoseJump;
  const bool first_ok = acceptable(out.icp);
  if (config_.estimate_sweep_motion && config_.deskew && scan.hasTimestamp() && fixable &&
      out.icp.inlier_ratio >= config_.sweep_min_inlier_ratio &&
      (!first_ok || out.icp.inlier_ratio < config_.sweep_check_inlier_ratio ||
       out.icp.rmse_m > config_.sweep_check_rmse_m || tiltBetween(out.icp.pose, prediction) > config_.sweep_check_tilt_rad)) {
    IcpResult alt;
    int alt_points = 0;
    if (registerWithSweepMotion(scan, motion, time_s, first_ok ? out.icp.pose : prediction, alt, alt_points)) {
      recheckJump(alt, prediction, config_.icp);
      const bool alt_ok = acceptable(alt);
      // The sweep model contains the rigid one: take it unless it fits clearly fewer points
      // (then something other than the sweep motion is wrong).
      const bool better = alt_ok && (!first_ok || alt.inlier_ratio >= out.icp.inlier_ratio - 0.02);
      if (better) {
        out.icp = alt;
        out.scan_points_used = alt_points;
        out.sweep_estimated = true;
      }
    }
  }

  const bool accept = acceptable(out.icp);
  const bool partial = !accept && partiallyAcceptable(out.icp, prediction);
  prev_pose_ = pose_;
  prev_time_s_ = time_s_;
  if (accept) {
    pose_ = out.icp.pose;
    covariance_ = out.icp.covariance;
    failures_ = 0;
    out.status = LocalizationStatus::Ok;
  } else if (partial) {
    // The scan's pose across the unconstrained direction u, the prediction's along it; the
    // variance along u grows as while dead reckoning.
    const Eigen::Vector3d u = out.icp.weakest_direction.normalized();
    pose_ = out.icp.pose;
    pose_.translation -= u * u.dot(out.icp.pose.translation - prediction.translation);
    const double var_u = u.dot(covariance_.topLeftCorner<3, 3>() * u) + config_.prediction_translation_variance_m2;
    covariance_ = out.icp.covariance;
    covariance_.topLeftCorner<3, 3>() += var_u * u * u.transpose();
    // Along a mostly horizontal u the position only dead-reckons: such results count
    // towards Lost as rejected ones do (the StateEstimator's fix age likewise); along a
    // mostly vertical one x and y are measured.
    const bool horizontal = u.head<2>().squaredNorm() >= 0.5;
    failures_ = horizontal ? failures_ + 1 : 0;
    out.unconstrained_direction = u;
    out.status = horizontal && failures_ >= config_.max_consecutive_failures ? LocalizationStatus::Lost
                                                                              : LocalizationStatus::Partial;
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
