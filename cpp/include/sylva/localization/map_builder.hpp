#pragma once
// Offline map building (paper Sec. 5: the prior map was built offline with Cartographer,
// "bundle adjusted", with more loop-closure search than online): LiDAR odometry over the
// scan sequence, then loop closures found by registering scans against submaps of
// earlier parts of the trajectory that are near in space but far along the walk, then an
// SE(3) pose-graph optimisation (odometry + loop edges, robust loss on loops), repeated
// for a second round of loop search from the corrected poses, and finally the map cloud:
// every deskewed scan placed at its optimised pose and voxel-filtered. The map feeds the
// mapping module's elevation mapper. Equations and the format in docs/map_building.md.
#include <Eigen/Core>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/localization/lidar_odometry.hpp"
#include "sylva/localization/point_to_plane_icp.hpp"
#include "sylva/localization/pose_graph.hpp"
#include "sylva/localization/scan_directory.hpp"

namespace sylva::localization {

/// Parameters of offline map building: odometry, loop closures, pose graph and map cloud.
struct MapBuilderConfig {
  LidarOdometryConfig odometry;  ///< the odometry over the scans
  /// Odometry edge uncertainty per scan-to-scan step (1 sigma): scan-to-local-map ICP in a
  /// stand is good to ~1-2 cm / ~0.1 deg per step; a step whose registration failed gets
  /// 10x the sigmas (its pose came from the motion prior).
  double odometry_sigma_translation_m = 0.02;
  double odometry_sigma_rotation_rad = 0.002;  ///< see odometry_sigma_translation_m
  /// Loop-closure edge uncertainty (1 sigma): registration against a submap.
  double loop_sigma_translation_m = 0.03;
  double loop_sigma_rotation_rad = 0.003;  ///< see loop_sigma_translation_m
  /// Tilt uncertainty (rad, 1 sigma) of the motion prior's roll and pitch, used as gravity
  /// priors on every scan that has a prior (an IMU's attitude is absolute in roll/pitch: it
  /// keeps a 200 m walk from tilting, which loops between neighbouring lanes cannot see).
  /// 0 disables them.
  double gravity_sigma_rad = 0.005;
  /// The first scan fixes the map frame (its pose is the prior's), but the odometry can only
  /// deskew it in translation (no motion is known before it; in-sweep rotation is estimated
  /// against a local map, which for the first scan is itself). Its in-sweep sway then
  /// biases every later pose: ~3-5 cm in z on the simulated handheld walks. With this on,
  /// optimize() re-registers the first scan against the odometry's next
  /// `anchor_submap_scans` scans, estimates its in-sweep rotation there, and ties it to them
  /// with that registration instead of the first odometry step. With a gyro stream the first
  /// scan's rotation is measured and only the registration is done.
  bool anchor_first_scan = true;
  int anchor_submap_scans = 8;  ///< see anchor_first_scan
  /// Search loop closures at all (false: the map is the odometry's).
  bool loop_closure = true;
  /// A loop candidate is an earlier scan within this distance of the current estimate (m)
  /// (the walk's lanes are ~8 m apart, so the next lane is a candidate) ...
  double loop_search_radius_m = 10.0;
  /// ... at least this far back along the trajectory (m), so that it is not odometry again.
  double loop_min_travel_m = 20.0;
  /// Try loops from every n-th scan, with up to this many candidates (nearest first) each.
  int loop_stride = 2;
  int loop_candidates = 2;  ///< see loop_stride
  /// Candidates of one scan are at least this far apart along the trajectory (m).
  double loop_candidate_separation_m = 10.0;
  /// The submap around a candidate holds the scans within this many on each side.
  int loop_submap_half_width = 4;
  /// Loop search + optimisation rounds (the second searches from corrected poses).
  int loop_rounds = 2;
  /// Registration of loop closures: a wider basin than odometry (the drift before the
  /// loop can be metres), stricter acceptance (a wrong loop is worse than none).
  IcpConfig loop_icp = defaultLoopIcp();
  /// A loop's second registration, from the first one's result: a narrow, steep kernel. The
  /// wide Cauchy kernel of loop_icp lets points of one lane pull on the surfaces that the
  /// other lane saw from the other side (a stem's far side is 0.2-0.5 m behind its near side):
  /// against the exact map that biased loops by 4-9 cm towards the submap's lane.
  IcpConfig loop_refine_icp = defaultLoopRefineIcp();
  double loop_max_rmse_m = 0.08;  ///< loop acceptance: inlier RMSE at most this
  double loop_min_inlier_ratio = 0.5;  ///< loop acceptance: inlier ratio at least this
  /// After optimising, loop edges whose whitened error exceeds this (sigmas) are removed
  /// as outliers and the graph is optimised again.
  double loop_outlier_chi = 8.0;
  PoseGraphConfig graph;  ///< the pose-graph optimisation
  /// Map cloud: voxel size (m) and range crop (m) of the scans placed in it.
  double map_voxel_size_m = 0.05;
  double map_max_range_m = 30.0;  ///< see map_voxel_size_m

  /// The loop-closure ICP defaults (loop_icp): 50 iterations, a 2 m correspondence distance and
  /// a 4 m / 0.6 rad jump limit, since the drift before a loop can reach a metre.
  static IcpConfig defaultLoopIcp();
  /// The loop refinement defaults (loop_refine_icp): Geman-McClure kernel at 5 cm (about the
  /// scan noise plus voxel quantization), 0.5 m correspondence distance, 0.5 m / 0.1 rad jump
  /// limit from the first registration.
  static IcpConfig defaultLoopRefineIcp();
  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// One loop-closure registration.
struct LoopClosure {
  std::size_t from = 0;   ///< the earlier scan (submap centre)
  std::size_t to = 0;     ///< the later scan
  Pose3 measurement;      ///< pose of `to` in the frame of `from`
  double rmse_m = 0.0;  ///< inlier RMSE of the registration
  double inlier_ratio = 0.0;  ///< inlier fraction of the registration
  int round = 0;  ///< the loop search pass that found it (0 = first)
  bool kept = true;       ///< false: removed as an outlier after optimisation
};

/// What optimize() did.
struct MapBuildReport {
  std::size_t scans = 0;  ///< scans in the graph
  std::size_t odometry_failures = 0;      ///< scans whose registration failed (prior kept)
  std::size_t loop_candidates = 0;        ///< registrations tried
  std::size_t loops_accepted = 0;         ///< passed the registration checks
  std::size_t loops_rejected_outlier = 0; ///< removed after optimisation
  std::vector<LoopClosure> loops;  ///< every loop tried that passed the registration checks
  PoseGraphResult graph;                  ///< last optimisation
  double odometry_time_s = 0.0;  ///< wall time of the odometry
  double loop_time_s = 0.0;  ///< wall time of the loop registrations
  double optimization_time_s = 0.0;  ///< wall time of the graph optimisations
  double trajectory_length_m = 0.0;       ///< of the optimised trajectory
  /// The first scan's re-registration (anchor_first_scan): done, and how far (m, rad) it
  /// moved the first scan relative to the rest against the odometry's first step.
  bool first_scan_anchored = false;
  double first_scan_correction_m = 0.0;  ///< see first_scan_anchored
  double first_scan_correction_rad = 0.0;  ///< see first_scan_anchored
};

/// Offline map building (paper Sec. 5, in place of Cartographer): LiDAR odometry, loop
/// closures between lanes registered against submaps, a pose graph with gravity priors
/// (Ceres), and the map cloud from the optimised poses. Not thread-safe.
class MapBuilder {
 public:
  /// A builder with `config`; InvalidArgument if it is invalid.
  explicit MapBuilder(MapBuilderConfig config = MapBuilderConfig());
  /// The parameters.
  const MapBuilderConfig& config() const { return config_; }

  /// Runs the odometry on one scan and keeps what the later steps need (downsampled copies,
  /// not the raw scan). Same contract as LidarOdometry::addScan.
  OdometryStep addScan(const PointCloud& scan, double time_s, const std::optional<Pose3>& prior = std::nullopt);
  /// Deskews the rotation of every later scan with `gyro` (LidarOdometry::setGyro), the first
  /// scan's too; anchor_first_scan then only re-registers the first scan against the next ones.
  /// InvalidArgument after the first scan.
  void setGyro(GyroStream gyro) { odometry_.setGyro(std::move(gyro)); }
  /// Whether a gyro stream is set.
  bool hasGyro() const { return odometry_.hasGyro(); }
  /// Number of scans added.
  std::size_t size() const { return odometry_poses_.size(); }

  /// Loop closures + pose-graph optimisation (no-op for the loops when loop_closure is off).
  /// May be called again after more scans (it restarts from the odometry).
  MapBuildReport optimize(const ProgressCallback& progress = {});

  /// Sensor poses of the scans: optimised after optimize(), the odometry's before.
  const std::vector<Pose3>& poses() const { return poses_; }
  /// Sensor poses of the scans as the odometry gave them.
  const std::vector<Pose3>& odometryPoses() const { return odometry_poses_; }
  /// Scan start times (s).
  const std::vector<double>& times() const { return times_; }
  /// The report of the last optimize().
  const MapBuildReport& report() const { return report_; }

  /// The map cloud (frame of the first pose), voxel-filtered at map_voxel_size_m.
  PointCloud buildMap() const;

 private:
  void storeScan(const PointCloud& deskewed, std::size_t index);
  /// The first scan's pose in the odometry frame registered against the next scans, after
  /// estimating its in-sweep rotation there (its stored points are replaced), or nothing.
  std::optional<Pose3> anchorFirstScan();

  MapBuilderConfig config_;
  LidarOdometry odometry_;
  std::vector<Pose3> odometry_poses_, poses_;
  std::vector<double> times_;
  std::vector<bool> registered_;
  std::vector<std::optional<Eigen::Vector3d>> prior_up_;  // world up in the sensor frame, from the prior
  std::vector<Eigen::Matrix3Xd> source_points_;  // sensor frame, scan voxel size
  std::vector<Eigen::Matrix3Xd> target_points_;  // sensor frame, local-map voxel size
  std::vector<Eigen::Matrix3Xf> map_points_;     // sensor frame, map voxel size
  PointCloud first_scan_;                        // first scan, cropped, deskewed in translation, with times
  MapBuildReport report_;
};

/// What buildMapFromDirectory returns.
struct MapBuildOutput {
  PointCloud map;                     ///< the map cloud (frame of the first pose)
  std::vector<Pose3> poses;           ///< optimised sensor poses, one per scan
  std::vector<Pose3> odometry_poses;  ///< before optimisation
  std::vector<double> times;          ///< scan start times (s)
  MapBuildReport report;              ///< loops, failures and timings
};
/// The whole pipeline over a scans directory: odometry over every scan (with the
/// directory's odometry.csv as the motion prior when `use_odometry_prior` and it exists, and
/// its gyro.csv deskewing the sweeps' rotation when `use_gyro` and it exists), optimisation
/// and the map. Progress reports each stage. IoError for unreadable scans; InvalidArgument
/// for a scan outside the gyro stream.
MapBuildOutput buildMapFromDirectory(const ScanDirectory& directory, const MapBuilderConfig& config = MapBuilderConfig(),
                                     bool use_odometry_prior = true, const ProgressCallback& progress = {},
                                     bool use_gyro = true);

/// The rigid transform (Horn / Umeyama without scale) that best maps the positions of
/// `estimate` onto those of `truth` (same length >= 3): T minimising sum |truth - T est|^2.
/// InvalidArgument on different lengths or fewer than 3 poses.
Pose3 trajectoryAlignment(const std::vector<Pose3>& estimate, const std::vector<Pose3>& truth);

/// Absolute trajectory error: RMSE of the position differences (m) after the best rigid
/// alignment (Horn / Umeyama without scale) of `estimate` onto `truth` (same length >= 3),
/// or without alignment when `align` is false.
double absoluteTrajectoryError(const std::vector<Pose3>& estimate, const std::vector<Pose3>& truth, bool align = true);

}  // namespace sylva::localization
