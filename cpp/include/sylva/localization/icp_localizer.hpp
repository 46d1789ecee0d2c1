#pragma once
// Map-based localization (paper Sec. 5): every new LiDAR scan is deskewed, cropped,
// voxel-downsampled and registered to the prior map with point-to-plane ICP, starting
// from the last pose composed with the odometry increment. A result that fails a health
// check is not used: the localizer reports LowConfidence and keeps the odometry
// prediction (it does not jump); after several failures in a row it reports Lost, which
// is the cue for the Relocalizer. The online path is single-threaded and bounded (fixed
// iteration cap, capped number of scan points).
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>

#include "sylva/core/config.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/localization/deskew.hpp"
#include "sylva/localization/point_to_plane_icp.hpp"
#include "sylva/localization/voxel_map.hpp"

namespace sylva::localization {

/// Parameters of the online localization in a prior map.
struct IcpLocalizerConfig {
  /// Scan voxel (m): a 64 x 1024 scan (~65k points) becomes a few thousand centroids, the
  /// budget of one core at > 20 Hz (the online target); finer than 0.5 m so that trunk surfaces keep
  /// their own centroids (the map is 0.2 m).
  double scan_voxel_size_m = 0.3;
  /// Points kept after the voxel filter at most (evenly strided): bounds the run time.
  int max_scan_points = 4000;
  /// Range crop (m): below min_range the machine's own body and arm; beyond max_range the
  /// returns are sparse and mostly canopy.
  double min_range_m = 2.0;
  double max_range_m = 40.0;  ///< see min_range_m
  /// Deskew each scan with the motion between the previous and the predicted pose.
  bool deskew = true;
  /// Accept an ICP result that hit the iteration cap while every health check passed (the
  /// fixed cap of the online path may stop just before the tolerance is met) ...
  bool accept_not_converged = true;
  /// ... but only if its last update was below these (10x the convergence tolerances): a
  /// result still sliding at the cap is not a converged one (bench_localization met an
  /// unconverged scan 0.54 m off that passed every other check).
  double not_converged_max_step_m = 0.01;
  double not_converged_max_step_rad = 0.002;  ///< see not_converged_max_step_m
  /// Estimate the motion within the sweep from the scan itself when the first registration
  /// looks distorted: a continuous-time registration (PointToPlaneIcp::alignSweep) with the
  /// pose at both ends of the sweep, from the scan deskewed by the prior motion. The odometry gives poses only at scan
  /// times; a machine rocking over a root or a rock turns several degrees within one
  /// 0.1 s sweep (the simulated drive: up to 11 deg and 0.46 m at the sensor, 3 m above
  /// the axles), which the inter-scan interpolation cannot know, and the skewed scan then
  /// converges 0.5 m off in z.
  bool estimate_sweep_motion = true;
  /// "Looks distorted": not acceptable, or inlier ratio below this, or inlier RMSE above
  /// this (m). A well-deskewed scan in the simulated stands has 0.95-1.0 / 0.03-0.06 m.
  double sweep_check_inlier_ratio = 0.9;
  double sweep_check_rmse_m = 0.07;  ///< see sweep_check_inlier_ratio
  /// ... or a result whose tilt (roll/pitch) differs from the prediction's by more than
  /// this (rad): the prediction's tilt is the odometry's, which an IMU's gravity reference
  /// keeps within ~0.2 deg between scans, while a skewed scan pulls the fit off by 0.5-2 deg.
  double sweep_check_tilt_rad = 0.006;
  /// No sweep estimate when less than this fraction of the scan fits the map: 12 unknowns
  /// on so little data slide where the rigid fit was right (a 25 m drive looking out of
  /// the mapped area: 0.27 m off in z at an inlier ratio of 0.45).
  double sweep_min_inlier_ratio = 0.5;
  /// 1-sigma prior of the motion within one sweep beyond what the odometry predicted (m,
  /// rad): loose enough for the simulated rocking (0.46 m / 0.2 rad at the sensor), tight
  /// enough to keep the 12-unknown problem away from its null spaces.
  double sweep_motion_sigma_m = 0.3;
  double sweep_motion_sigma_rad = 0.1;  ///< see sweep_motion_sigma_m
  /// Take a registration that fits the map well but leaves one translation direction
  /// unconstrained (status Partial): every health check passed but the degeneracy one,
  /// which only the weakest translation eigenvalue failed. A scan of few surfaces (a sparse
  /// stand, part of the view hidden) can leave one direction's information under
  /// min_translation_information while the fit across it stays at centimetres: in the
  /// simulated mission matrix ten such scans in a row (weakest direction nearly vertical,
  /// eigenvalue 0.0094-0.0100, inlier ratio 1.0, RMSE 0.026 m) were refused at a machine
  /// standing still, until the localization was lost. The pose along that direction stays
  /// the prediction's; the other five are the scan's.
  bool partial_when_degenerate = true;
  /// After this many rejected scans in a row the status is Lost (re-localize).
  int max_consecutive_failures = 5;
  /// Growth of the pose variance per rejected scan (m^2, rad^2) while dead reckoning.
  double prediction_translation_variance_m2 = 0.01;
  double prediction_rotation_variance_rad2 = 0.0004;  ///< see prediction_translation_variance_m2
  /// ICP with the online settings: a fixed cap of 20 iterations.
  IcpConfig icp = [] {
    IcpConfig c;
    c.max_iterations = 20;
    c.convergence_translation_m = 1e-3;
    c.convergence_rotation_rad = 2e-4;
    return c;
  }();

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// What a localization result's pose is.
enum class LocalizationStatus : std::uint8_t {
  Ok = 0,              ///< the scan was registered; pose is the ICP result
  LowConfidence = 1,   ///< ICP failed a health check; pose is the odometry prediction
  Lost = 2,            ///< too many failures in a row; re-localize
  NotInitialized = 3,  ///< initialize() has not been called
  /// The scan fixes every direction but one translation direction
  /// (LocalizationResult::unconstrained_direction), along which the pose is the prediction's
  /// (IcpLocalizerConfig::partial_when_degenerate). A mostly horizontal one counts as a
  /// failure towards Lost (the position along it dead-reckons), a mostly vertical one does not.
  Partial = 4,
};
/// The status as a lower-case name ("ok", "low_confidence", ...).
const char* localizationStatusName(LocalizationStatus status);

/// The outcome of one scan's localization.
struct LocalizationResult {
  LocalizationStatus status = LocalizationStatus::NotInitialized;  ///< what the pose is
  Pose3 pose;        ///< sensor pose in the map frame at the scan's reference time
  Matrix6d covariance = Matrix6d::Identity();  ///< covariance of the pose (as IcpResult::covariance; grows while dead reckoning)
  Pose3 prediction;  ///< the initial guess (last pose + odometry / constant velocity)
  IcpResult icp;  ///< the registration (with its health checks)
  int scan_points_used = 0;  ///< points registered after the filters
  /// The result comes from the scan deskewed with its own estimated sweep motion.
  bool sweep_estimated = false;
  /// Partial: the unit direction (map frame) the scan does not constrain (ICP's weakest
  /// translation direction); zero otherwise.
  Eigen::Vector3d unconstrained_direction = Eigen::Vector3d::Zero();
  int consecutive_failures = 0;  ///< rejected scans in a row so far
  double time_ms = 0.0;  ///< wall time of update() (preprocessing + ICP)
  /// Whether status is Ok.
  bool ok() const { return status == LocalizationStatus::Ok; }
};

/// Scan-to-map localization (paper Sec. 5): each LiDAR scan is deskewed, filtered and
/// registered by point-to-plane ICP to a prior VoxelMap, starting from the odometry's
/// prediction; failed health checks fall back to dead reckoning. Keeps the last pose; not
/// thread-safe.
class IcpLocalizer {
 public:
  /// A localizer in `map` (shared, immutable); InvalidArgument for a null or empty map or a bad config.
  explicit IcpLocalizer(std::shared_ptr<const VoxelMap> map, IcpLocalizerConfig config = IcpLocalizerConfig());
  /// The parameters.
  const IcpLocalizerConfig& config() const { return config_; }
  /// The prior map.
  const VoxelMap& map() const { return *map_; }

  /// Sets the pose (map frame) at `time_s`; `odometry_pose` is the odometry's pose at the
  /// same time if odometry will be passed to update().
  void initialize(const Pose3& pose, double time_s, const std::optional<Pose3>& odometry_pose = std::nullopt);
  /// Whether initialize() was called.
  bool initialized() const { return initialized_; }
  /// The last pose (map frame).
  const Pose3& pose() const { return pose_; }

  /// Localizes one scan: points in the sensor frame with per-point timestamps (required
  /// when deskewing), `time_s` the reference time the result refers to (e.g. the first
  /// column). With `odometry_pose` (odometry's sensor pose at time_s) the guess is the last
  /// pose composed with the odometry increment, else a constant-velocity extrapolation.
  LocalizationResult update(const PointCloud& scan, double time_s,
                            const std::optional<Pose3>& odometry_pose = std::nullopt);

  /// Deskew + range crop + voxel filter + cap, as update() does; 3 x N, sensor frame.
  Eigen::Matrix3Xd preprocess(const PointCloud& scan, const SensorMotion& motion, double time_s) const;

  /// Whether the localizer accepts an ICP result (Ok, or NotConverged with a small last
  /// step when accept_not_converged).
  bool acceptable(const IcpResult& result) const;
  /// Whether a result that acceptable() refuses is a partial one: Degenerate along its
  /// weakest translation direction only (the other two translation eigenvalues and every
  /// rotation eigenvalue at their minimum or above), every other check passing, the jump
  /// from `guess` and the convergence (as acceptable()) measured across that direction
  /// (the pose may slide along it without changing the fit).
  bool partiallyAcceptable(const IcpResult& result, const Pose3& guess) const;

 private:
  // Continuous-time registration of the scan (deskewed by `motion`) from `start`; false if
  // the scan has no usable time span.
  bool registerWithSweepMotion(const PointCloud& scan, const SensorMotion& motion, double time_s, const Pose3& start,
                               IcpResult& result, int& points_used) const;

  std::shared_ptr<const VoxelMap> map_;
  IcpLocalizerConfig config_;
  PointToPlaneIcp icp_;
  bool initialized_ = false;
  Pose3 pose_;
  double time_s_ = 0.0;
  std::optional<Pose3> prev_pose_;  // the pose before pose_ (constant-velocity model)
  double prev_time_s_ = 0.0;
  std::optional<Pose3> odometry_;
  Matrix6d covariance_ = Matrix6d::Identity() * 1e-4;
  int failures_ = 0;
};

/// Crops a 3 x N point set to ranges [min, max] from the sensor origin.
Eigen::Matrix3Xd cropRange(const Eigen::Matrix3Xd& points, double min_range_m, double max_range_m);
/// Keeps at most `max_points` columns, evenly strided (deterministic).
Eigen::Matrix3Xd strideSubsample(const Eigen::Matrix3Xd& points, int max_points);

}  // namespace sylva::localization
