#pragma once
// LiDAR odometry: scan-to-local-map registration (the local SLAM of Cartographer that the
// paper used for mapping, Sec. 5): each new scan is deskewed with the current motion
// estimate, downsampled and aligned by point-to-plane ICP against a local map made of the
// last keyframes; the initial guess comes from the motion prior (wheel / IMU odometry) when
// there is one, else from a constant-velocity extrapolation. A registration that fails its
// health checks falls back to the guess (status says so) and is not inserted in the map.
#include <Eigen/Core>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/localization/gyro_stream.hpp"
#include "sylva/localization/point_to_plane_icp.hpp"
#include "sylva/localization/voxel_map.hpp"

namespace sylva::localization {

/// Parameters of scan-to-local-map LiDAR odometry.
struct LidarOdometryConfig {
  /// Points closer than this are dropped (the person carrying the module, the machine's
  /// own body); farther than max_range_m too (sparse, noisy, slow to match).
  double min_range_m = 1.0;
  double max_range_m = 40.0;  ///< see min_range_m
  /// Source (scan) voxel size for registration (m). ~2x the map voxel keeps ICP fast.
  double scan_voxel_size_m = 0.25;
  /// A scan becomes a keyframe (inserted into the local map) when it is this far (m) or
  /// this much rotated (rad) from the last keyframe.
  double keyframe_distance_m = 0.5;
  double keyframe_angle_rad = 0.2;  ///< see keyframe_distance_m
  /// The local map holds the last this-many keyframes (~10-20 m of walk at 1 m spacing).
  int local_map_keyframes = 12;
  /// Deskew each scan with the motion estimate (two passes: guess, then registered pose).
  bool deskew = true;
  /// Deskew the rotation too only when consecutive scans are at most this far apart in
  /// time (s). The rotation rate between scans ~1 s apart says little about the rate within
  /// a 0.1 s sweep of a swaying handheld sensor (gait ~1 Hz), while the walking velocity is
  /// smooth; at full scan rate (0.1 s) both are good estimates.
  double deskew_rotation_max_interval_s = 0.25;
  /// Estimate the rotation within the sweep from the scan itself: the two halves of the
  /// sweep (by time) are registered separately, the rotation between their poses gives the
  /// rotation rate, and the scan is deskewed with it and registered again. This replaces an
  /// IMU for a swaying handheld sensor whose scans are far apart in time (two more ICPs per
  /// scan). Not used when a gyro stream is set: its integrated rotation is the measurement.
  bool estimate_sweep_rotation = true;
  /// Local map (voxel centroids + normals) and registration settings.
  VoxelMapConfig local_map;
  IcpConfig icp = defaultIcp();  ///< registration settings

  /// The module's ICP defaults with a higher iteration cap: offline odometry can afford it,
  /// and sharp turns of a walk (lane ends) need more than 30 iterations with a Cauchy kernel.
  static IcpConfig defaultIcp();

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Result of one scan.
struct OdometryStep {
  IcpStatus status = IcpStatus::InvalidInput;  ///< Ok, or why the guess was kept
  bool registered = false;                      ///< the ICP result was used
  bool keyframe = false;                        ///< inserted into the local map
  Pose3 pose;                                   ///< sensor pose at the scan's start time (odom frame)
  Pose3 initial_guess;  ///< the guess the registration started from (odom frame)
  Matrix6d covariance = Matrix6d::Identity();   ///< of the registration (ICP), when registered
  int iterations = 0;  ///< ICP iterations
  double rmse_m = 0.0;  ///< inlier RMSE of the registration
  double inlier_ratio = 0.0;  ///< inlier fraction of the registration
  std::size_t source_points = 0;                ///< points registered (after cropping and voxels)
};

/// The in-sweep rotation of `scan` (already deskewed in translation, per-point timestamps)
/// estimated from the scan itself: its two time halves are registered on their own against
/// `map` from `pose`, and the rotation between the halves' poses over the time between their
/// centres is the rotation rate. Returns the scan deskewed with that rotation to
/// `reference_time_s`, or nothing when a half does not register (or the scan has no time
/// span). Used by the odometry on every scan and by the MapBuilder on the first one.
std::optional<PointCloud> deskewSweepRotation(const PointToPlaneIcp& icp, const VoxelMap& map, const PointCloud& scan,
                                              const Pose3& pose, double voxel_size_m, double reference_time_s);

/// LiDAR odometry: each scan is deskewed and registered against a local map of the last
/// keyframes (point-to-plane ICP), giving sensor poses in the odom frame. Keeps its local
/// map and trajectory; not thread-safe.
class LidarOdometry {
 public:
  /// Odometry with `config`; InvalidArgument if it is invalid.
  explicit LidarOdometry(LidarOdometryConfig config = LidarOdometryConfig());
  /// The parameters.
  const LidarOdometryConfig& config() const { return config_; }

  /// Processes one scan (sensor frame, per-point timestamps in seconds; `time_s` is its start
  /// time, which the returned pose refers to). `prior` is the motion prior's sensor pose at
  /// time_s in its own odometry frame (only its increments are used). The first scan is
  /// placed at `prior` (or at the identity without one). Scans must come in time order.
  /// InvalidArgument for an empty scan, one without timestamps, or a time going backwards.
  /// With a gyro stream set, InvalidArgument too for a scan outside the stream's time span.
  OdometryStep addScan(const PointCloud& scan, double time_s, const std::optional<Pose3>& prior = std::nullopt);

  /// Deskews every later scan's rotation with `gyro` (sensor frame, the same clock as the
  /// scans' timestamps) instead of estimating it (estimate_sweep_rotation); the translation
  /// still comes from the motion estimate. An empty stream restores the LiDAR-only deskew.
  /// InvalidArgument after the first scan (the first scan's deskew and anchoring depend on it).
  void setGyro(GyroStream gyro);
  /// Whether a gyro stream is set.
  bool hasGyro() const { return !gyro_.empty(); }
  /// The gyro stream (empty without one).
  const GyroStream& gyro() const { return gyro_; }

  /// Sensor pose of every scan so far (odom frame), with their times.
  const std::vector<Pose3>& poses() const { return poses_; }
  /// The start time (s) of every scan so far, as poses().
  const std::vector<double>& times() const { return times_; }
  /// The last scan, deskewed to its start time and cropped (sensor frame), full resolution.
  const PointCloud& lastDeskewedScan() const { return last_deskewed_; }
  /// The first scan, deskewed once the second scan gave a motion estimate (before that, and
  /// without deskewing, as cropped). The local map is updated with it at the second scan.
  const PointCloud& firstDeskewedScan() const { return first_deskewed_; }
  /// Number of scans whose registration failed (pose from the guess).
  std::size_t failures() const { return failures_; }

  /// Crops to [min_range_m, max_range_m] (the scan's own frame).
  PointCloud cropRange(const PointCloud& scan) const;

 private:
  void rebuildLocalMap();

  LidarOdometryConfig config_;
  PointToPlaneIcp icp_;
  std::vector<Pose3> poses_;
  std::vector<double> times_;
  std::optional<Pose3> last_prior_;
  std::deque<Eigen::Matrix3Xd> keyframe_points_;  // odom frame, voxelized
  Pose3 last_keyframe_pose_;
  std::unique_ptr<VoxelMap> local_map_;
  PointCloud last_deskewed_;
  PointCloud first_cropped_, first_deskewed_;
  std::size_t failures_ = 0;
  GyroStream gyro_;
};

}  // namespace sylva::localization
