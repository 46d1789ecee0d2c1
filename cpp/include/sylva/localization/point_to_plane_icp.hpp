#pragma once
// Point-to-plane ICP (Chen & Medioni 1992) with a robust kernel, solved by iteratively
// re-weighted Gauss-Newton on SE(3), and health checks that say when a result must not
// be trusted: a degenerate geometry (small eigenvalues of the normal equations), too few
// correspondences, low overlap, a large residual, a jump away from the initial guess or
// no convergence. A wrong convergence is reported with a non-Ok status, never as success.
// See docs/localization.md for the equations.
#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "sylva/core/config.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/localization/voxel_map.hpp"

namespace sylva::localization {

/// 6 x 6 matrix of a pose's covariance or information (translation x y z, rotation x y z).
using Matrix6d = Eigen::Matrix<double, 6, 6>;
/// A pose increment or gradient (translation x y z, rotation x y z).
using Vector6d = Eigen::Matrix<double, 6, 1>;

/// Robust kernels: weight w(r) of a residual r for a scale c.
enum class RobustKernel : std::uint8_t { None = 0, Huber = 1, Cauchy = 2, GemanMcClure = 3 };
/// The kernel's name as parseRobustKernel reads it.
const char* robustKernelName(RobustKernel kernel);
/// Parses "none", "huber", "cauchy", "geman_mcclure"; InvalidArgument otherwise.
RobustKernel parseRobustKernel(const std::string& name);
/// IRLS weight of residual `r` (m) for kernel scale `c` (m).
double robustWeight(RobustKernel kernel, double r, double c);

/// Parameters of point-to-plane ICP and its health checks.
struct IcpConfig {
  /// Iteration cap; a fixed cap keeps the online path's run time bounded (> 20 Hz on one core).
  int max_iterations = 30;
  /// Correspondences farther than this (point to nearest map centroid) are dropped (m).
  /// Large enough for odometry drift between two 10 Hz scans, small enough to reject
  /// unmapped objects.
  double max_correspondence_distance_m = 1.0;
  /// Robust kernel and its scale (m): a few times the LiDAR noise (2 cm, OS-1 datasheet)
  /// plus the map's voxel quantization.
  std::string robust_kernel = "cauchy";
  double kernel_scale_m = 0.1;  ///< the robust kernel's scale (see robust_kernel)
  /// Converged when an update moves less than these.
  double convergence_translation_m = 1e-4;
  double convergence_rotation_rad = 1e-4;  ///< see convergence_translation_m
  /// Health: fewer correspondences than this -> TooFewCorrespondences.
  int min_correspondences = 50;
  /// Health: fraction of source points with a correspondence inside
  /// inlier_distance_m after convergence; below min_inlier_ratio -> LowOverlap.
  double inlier_distance_m = 0.3;
  double min_inlier_ratio = 0.4;  ///< see inlier_distance_m
  /// Health: RMSE of the inliers' point-to-plane residuals above this -> HighResidual (m).
  double max_rmse_m = 0.15;
  /// Health: smallest eigenvalue of the translation / rotation information per
  /// correspondence (Schur complements of the Gauss-Newton Hessian divided by the number of
  /// correspondences; translation unitless, rotation m^2). An isotropic scene has ~1/3 for
  /// translation; a flat clearing has ~0 along x and y -> Degenerate.
  double min_translation_information = 0.01;
  double min_rotation_information_m2 = 0.05;  ///< see min_translation_information
  /// Health: the result moved more than this from the initial guess -> PoseJump. The
  /// guess comes from odometry, which drifts far less than this in one scan period.
  double max_pose_jump_m = 1.0;
  double max_pose_jump_rad = 0.35;  ///< see max_pose_jump_m
  /// Map centroids whose neighbourhood planarity (VoxelMap::planarity) is below this are
  /// not used as planes (foliage, scattered clutter); 0 uses every valid normal.
  double min_planarity = 0.0;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Outcome of one alignment, worst problem first.
enum class IcpStatus : std::uint8_t {
  Ok = 0,                     ///< converged and every health check passed
  NotConverged = 1,           ///< the iteration cap was hit while the pose still moved
  TooFewCorrespondences = 2,  ///< not enough source points near the map
  LowOverlap = 3,             ///< too small a fraction of the scan agrees with the map
  HighResidual = 4,           ///< the scan agrees with the map only loosely
  Degenerate = 5,             ///< the geometry does not constrain every direction
  PoseJump = 6,               ///< the result is implausibly far from the initial guess
  InvalidInput = 7,           ///< empty map or scan
};
/// The status as a lower-case name ("ok", "not_converged", ...).
const char* icpStatusName(IcpStatus status);

/// Every health check, independently (status holds the worst of them).
struct IcpHealth {
  bool converged = false;  ///< the update fell below the convergence tolerances
  bool too_few_correspondences = false;  ///< fewer than min_correspondences
  bool low_overlap = false;  ///< inlier ratio below min_inlier_ratio
  bool high_residual = false;  ///< inlier RMSE above max_rmse_m
  bool degenerate = false;  ///< an information eigenvalue below its minimum
  bool pose_jump = false;  ///< moved more than max_pose_jump_m / _rad from the guess
  /// Whether the alignment converged and passed every check.
  bool ok() const {
    return converged && !too_few_correspondences && !low_overlap && !high_residual && !degenerate && !pose_jump;
  }
};

/// The outcome of one alignment.
struct IcpResult {
  IcpStatus status = IcpStatus::InvalidInput;  ///< the worst problem found (Ok if none)
  /// Source-to-target transform (the sensor pose in the map frame for a scan).
  Pose3 pose;
  /// Covariance of the pose (6 x 6, order: translation x y z, rotation x y z as a
  /// perturbation on the left, pose <- exp(delta) * pose): H^-1 * sigma^2 with the
  /// Gauss-Newton Hessian H and the residual variance sigma^2.
  Matrix6d covariance = Matrix6d::Identity();
  /// Gauss-Newton Hessian at the solution (information matrix without sigma^2).
  Matrix6d hessian = Matrix6d::Zero();
  int iterations = 0;  ///< Gauss-Newton iterations run
  int correspondences = 0;    ///< source points with a map point within max distance
  double inlier_ratio = 0.0;  ///< fraction of source points within inlier_distance_m
  double rmse_m = 0.0;        ///< RMSE of the inliers' point-to-plane residuals
  double fitness_m = 0.0;     ///< mean |point-to-plane residual| over inliers
  /// Eigenvalues (ascending) of the translation and rotation information per
  /// correspondence (see IcpConfig::min_translation_information).
  Eigen::Vector3d translation_eigenvalues = Eigen::Vector3d::Zero();
  Eigen::Vector3d rotation_eigenvalues = Eigen::Vector3d::Zero();  ///< see translation_eigenvalues (m^2)
  /// Direction (unit, map frame) of the least-constrained translation.
  Eigen::Vector3d weakest_direction = Eigen::Vector3d::Zero();
  IcpHealth health;  ///< every check on its own
  double jump_m = 0.0;     ///< distance of the result from the initial guess
  double jump_rad = 0.0;   ///< rotation angle between the result and the initial guess
  /// Size of the last Gauss-Newton update (m, rad): tells a result that stopped at the
  /// iteration cap just short of the tolerance from one still sliding or oscillating.
  double last_step_m = 0.0;
  double last_step_rad = 0.0;  ///< see last_step_m
  /// The last Gauss-Newton update itself (translation x y z, rotation x y z): along a
  /// degenerate direction the pose may still slide while the rest has converged.
  Vector6d last_step = Vector6d::Zero();
  /// Whether status is Ok.
  bool ok() const { return status == IcpStatus::Ok; }
};

/// Point-to-plane ICP (Gauss-Newton with a robust kernel, IRLS) of points against a VoxelMap's
/// centroids and normals, with health checks. Immutable; single-threaded per call.
class PointToPlaneIcp {
 public:
  /// ICP with `config`; InvalidArgument if it is invalid.
  explicit PointToPlaneIcp(IcpConfig config = IcpConfig());
  /// The parameters.
  const IcpConfig& config() const { return config_; }

  /// Aligns `source` (3 x N, source frame) to `target`, starting at `initial_guess`
  /// (source frame -> map frame). Single-threaded: the online path's cost is one core.
  IcpResult align(const VoxelMap& target, const Eigen::Matrix3Xd& source, const Pose3& initial_guess) const;
  /// Same for a cloud's stored coordinates; the difference of the cloud's origin and the
  /// map's origin is added so that both are in the map's stored frame.
  IcpResult align(const VoxelMap& target, const PointCloud& source, const Pose3& initial_guess) const;

  /// Continuous-time ("sweep") alignment: every source point i carries its normalized time
  /// tau_i in [0, 1] within the sweep, and the pose is estimated at both ends of the sweep,
  /// T(tau) interpolating linearly in translation and geodesically in rotation between the
  /// start pose and the end pose (12 unknowns, as in CT-ICP). The relative motion over the
  /// sweep gets a weak prior towards the guess's (zero: the source is taken as deskewed by
  /// the prior motion already) with 1-sigma motion_sigma_m / motion_sigma_rad. For a sensor
  /// whose motion within the sweep the deskewing did not know (a machine rocking over a
  /// root). The points are then re-expressed at tau = 0 and refined by align(), whose
  /// health checks and covariance the result carries; `end_pose` (optional) gets T(1).
  IcpResult alignSweep(const VoxelMap& target, const Eigen::Matrix3Xd& source, const Eigen::VectorXd& tau,
                       const Pose3& initial_guess, double motion_sigma_m, double motion_sigma_rad,
                       Pose3* end_pose = nullptr) const;

 private:
  IcpConfig config_;
  RobustKernel kernel_;
};

/// The 6 x 6 exponential map (left perturbation): exp([t; w]) as a pose with rotation
/// exp(w) and translation t (first-order decoupled, exact for the small ICP updates).
Pose3 applyIncrement(const Pose3& pose, const Vector6d& delta);
/// Rotation angle (rad) of a.inverse() * b.
double rotationAngle(const Pose3& a, const Pose3& b);

}  // namespace sylva::localization
