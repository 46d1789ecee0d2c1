// Point-to-plane ICP: IRLS Gauss-Newton with health checks. Equations: docs/localization.md.
#include "sylva/localization/point_to_plane_icp.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>

#include "sylva/core/error.hpp"

namespace sylva::localization {

const char* robustKernelName(RobustKernel kernel) {
  switch (kernel) {
    case RobustKernel::None: return "none";
    case RobustKernel::Huber: return "huber";
    case RobustKernel::Cauchy: return "cauchy";
    case RobustKernel::GemanMcClure: return "geman_mcclure";
  }
  return "unknown";
}

RobustKernel parseRobustKernel(const std::string& name) {
  if (name == "none") return RobustKernel::None;
  if (name == "huber") return RobustKernel::Huber;
  if (name == "cauchy") return RobustKernel::Cauchy;
  if (name == "geman_mcclure") return RobustKernel::GemanMcClure;
  throw InvalidArgument("robust_kernel must be one of none, huber, cauchy, geman_mcclure (got '" + name + "')");
}

double robustWeight(RobustKernel kernel, double r, double c) {
  const double a = std::abs(r);
  switch (kernel) {
    case RobustKernel::None: return 1.0;
    case RobustKernel::Huber: return a <= c ? 1.0 : c / a;
    case RobustKernel::Cauchy: return 1.0 / (1.0 + (r * r) / (c * c));
    case RobustKernel::GemanMcClure: {
      const double d = c * c + r * r;
      return (c * c * c * c) / (d * d);
    }
  }
  return 1.0;
}

const char* icpStatusName(IcpStatus status) {
  switch (status) {
    case IcpStatus::Ok: return "ok";
    case IcpStatus::NotConverged: return "not_converged";
    case IcpStatus::TooFewCorrespondences: return "too_few_correspondences";
    case IcpStatus::LowOverlap: return "low_overlap";
    case IcpStatus::HighResidual: return "high_residual";
    case IcpStatus::Degenerate: return "degenerate";
    case IcpStatus::PoseJump: return "pose_jump";
    case IcpStatus::InvalidInput: return "invalid_input";
  }
  return "unknown";
}

void IcpConfig::visitFields(FieldVisitor& v) {
  v.field("max_iterations", max_iterations);
  v.field("max_correspondence_distance_m", max_correspondence_distance_m);
  v.field("robust_kernel", robust_kernel);
  v.field("kernel_scale_m", kernel_scale_m);
  v.field("convergence_translation_m", convergence_translation_m);
  v.field("convergence_rotation_rad", convergence_rotation_rad);
  v.field("min_correspondences", min_correspondences);
  v.field("inlier_distance_m", inlier_distance_m);
  v.field("min_inlier_ratio", min_inlier_ratio);
  v.field("max_rmse_m", max_rmse_m);
  v.field("min_translation_information", min_translation_information);
  v.field("min_rotation_information_m2", min_rotation_information_m2);
  v.field("max_pose_jump_m", max_pose_jump_m);
  v.field("max_pose_jump_rad", max_pose_jump_rad);
  v.field("min_planarity", min_planarity);
}

void IcpConfig::validate() const {
  require(max_iterations >= 1, "IcpConfig.max_iterations must be >= 1");
  require(max_correspondence_distance_m > 0.0, "IcpConfig.max_correspondence_distance_m must be > 0");
  parseRobustKernel(robust_kernel);
  require(kernel_scale_m > 0.0, "IcpConfig.kernel_scale_m must be > 0");
  require(convergence_translation_m > 0.0, "IcpConfig.convergence_translation_m must be > 0");
  require(convergence_rotation_rad > 0.0, "IcpConfig.convergence_rotation_rad must be > 0");
  require(min_correspondences >= 6, "IcpConfig.min_correspondences must be >= 6 (six unknowns)");
  require(inlier_distance_m > 0.0, "IcpConfig.inlier_distance_m must be > 0");
  require(min_inlier_ratio >= 0.0 && min_inlier_ratio <= 1.0, "IcpConfig.min_inlier_ratio must be in [0, 1]");
  require(max_rmse_m > 0.0, "IcpConfig.max_rmse_m must be > 0");
  require(min_translation_information >= 0.0, "IcpConfig.min_translation_information must be >= 0");
  require(min_rotation_information_m2 >= 0.0, "IcpConfig.min_rotation_information_m2 must be >= 0");
  require(max_pose_jump_m > 0.0, "IcpConfig.max_pose_jump_m must be > 0");
  require(max_pose_jump_rad > 0.0, "IcpConfig.max_pose_jump_rad must be > 0");
  require(min_planarity >= 0.0 && min_planarity < 1.0, "IcpConfig.min_planarity must be in [0, 1)");
}

Pose3 applyIncrement(const Pose3& pose, const Vector6d& delta) {
  const Eigen::Vector3d w = delta.tail<3>();
  const double angle = w.norm();
  const Eigen::Quaterniond dq =
      angle > 1e-12 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle)) : Eigen::Quaterniond::Identity();
  return {pose.translation + delta.head<3>(), (dq * pose.rotation).normalized()};
}

double rotationAngle(const Pose3& a, const Pose3& b) {
  return a.rotation.angularDistance(b.rotation);
}

namespace {

// Eigenvalues (ascending) and the weakest eigenvector of the Schur complement of the
// block `keep` (0 = translation, 1 = rotation) of a 6 x 6 information matrix: the
// information about that block left after the other block is estimated too.
void schurEigen(const Matrix6d& h, int keep, Eigen::Vector3d& values, Eigen::Vector3d* weakest) {
  const Eigen::Index a = keep == 0 ? 0 : 3;
  const Eigen::Index b = keep == 0 ? 3 : 0;
  const Eigen::Matrix3d haa = h.block<3, 3>(a, a);
  const Eigen::Matrix3d hab = h.block<3, 3>(a, b);
  const Eigen::Matrix3d hbb = h.block<3, 3>(b, b);
  // Pseudo-inverse of hbb through its eigen decomposition (hbb may itself be singular).
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eb(hbb);
  Eigen::Vector3d inv = Eigen::Vector3d::Zero();
  const double top = std::max(eb.eigenvalues().maxCoeff(), 0.0);
  for (int i = 0; i < 3; ++i) {
    const double l = eb.eigenvalues()(i);
    if (l > 1e-12 * std::max(top, 1e-300)) inv(i) = 1.0 / l;
  }
  const Eigen::Matrix3d hbb_pinv = eb.eigenvectors() * inv.asDiagonal() * eb.eigenvectors().transpose();
  const Eigen::Matrix3d s = haa - hab * hbb_pinv * hab.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(0.5 * (s + s.transpose()));
  values = es.eigenvalues().cwiseMax(0.0);
  if (weakest) *weakest = es.eigenvectors().col(0);
}

}  // namespace

PointToPlaneIcp::PointToPlaneIcp(IcpConfig config) : config_(std::move(config)) {
  config_.validate();
  kernel_ = parseRobustKernel(config_.robust_kernel);
}

IcpResult PointToPlaneIcp::align(const VoxelMap& target, const PointCloud& source, const Pose3& initial_guess) const {
  Eigen::Matrix3Xd pts = toMatrix3X(source);
  const Eigen::Vector3d shift = source.origin() - target.origin();
  if (!shift.isZero(0.0)) pts.colwise() += shift;
  return align(target, pts, initial_guess);
}

IcpResult PointToPlaneIcp::align(const VoxelMap& target, const Eigen::Matrix3Xd& source,
                                 const Pose3& initial_guess) const {
  IcpResult result;
  result.pose = initial_guess;
  if (target.empty() || source.cols() == 0) {
    result.status = IcpStatus::InvalidInput;
    return result;
  }
  const double max_d2 = config_.max_correspondence_distance_m * config_.max_correspondence_distance_m;
  const double inlier_d2 = config_.inlier_distance_m * config_.inlier_distance_m;
  const auto& normals = target.normals();
  const auto& points = target.points();
  const auto& valid = target.normalValid();
  const auto& planarity = target.planarity();
  const auto min_planarity = static_cast<float>(config_.min_planarity);

  // One pass over the source at `pose`: accumulates H = sum w J J^T and g = sum w J r with
  // J = [n; (q - t) x n] (translation, then rotation about the sensor position t).
  struct Pass {
    Matrix6d h = Matrix6d::Zero();
    Vector6d g = Vector6d::Zero();
    double weight_sum = 0.0;
    double weighted_r2 = 0.0;
    double inlier_r2 = 0.0;
    double inlier_abs = 0.0;
    int correspondences = 0;
    int inliers = 0;
  };
  const auto pass = [&](const Pose3& pose) {
    Pass p;
    const Eigen::Matrix3d rot = pose.rotation.toRotationMatrix();
    std::size_t j = 0;
    double d2 = 0.0;
    for (Eigen::Index i = 0; i < source.cols(); ++i) {
      const Eigen::Vector3d q = rot * source.col(i) + pose.translation;
      if (!target.nearest(q, j, d2) || d2 > max_d2) continue;
      if (!valid[j] || planarity[j] < min_planarity) continue;
      const Eigen::Vector3d n = normals.col(static_cast<Eigen::Index>(j));
      const double r = n.dot(q - points.col(static_cast<Eigen::Index>(j)));
      const double w = robustWeight(kernel_, r, config_.kernel_scale_m);
      Vector6d jac;
      jac.head<3>() = n;
      jac.tail<3>() = (q - pose.translation).cross(n);
      p.h.selfadjointView<Eigen::Lower>().rankUpdate(jac, w);
      p.g += w * r * jac;
      p.weight_sum += w;
      p.weighted_r2 += w * r * r;
      ++p.correspondences;
      if (d2 <= inlier_d2) {
        ++p.inliers;
        p.inlier_r2 += r * r;
        p.inlier_abs += std::abs(r);
      }
    }
    p.h = p.h.selfadjointView<Eigen::Lower>();
    return p;
  };

  Pose3 pose = initial_guess;
  bool converged = false;
  int iterations = 0;
  double last_step_m = 0.0, last_step_rad = 0.0;
  Vector6d last_step = Vector6d::Zero();
  for (; iterations < config_.max_iterations && !converged;) {
    const Pass p = pass(pose);
    if (p.correspondences < config_.min_correspondences) break;
    ++iterations;
    // Small Levenberg damping: directions the geometry does not constrain (sliding on a
    // flat clearing) stay at the guess instead of drifting on noise.
    Matrix6d damped = p.h;
    damped.diagonal().array() += 1e-4 * std::max(p.weight_sum, 1.0);
    const Vector6d delta = -damped.ldlt().solve(p.g);
    if (!delta.allFinite()) break;
    pose = applyIncrement(pose, delta);
    last_step = delta;
    last_step_m = delta.head<3>().norm();
    last_step_rad = delta.tail<3>().norm();
    converged = delta.head<3>().norm() < config_.convergence_translation_m &&
                delta.tail<3>().norm() < config_.convergence_rotation_rad;
  }

  // Statistics and health at the final pose.
  const Pass fin = pass(pose);
  result.pose = pose;
  result.iterations = iterations;
  result.last_step_m = last_step_m;
  result.last_step_rad = last_step_rad;
  result.last_step = last_step;
  result.correspondences = fin.correspondences;
  result.hessian = fin.h;
  const auto n_src = static_cast<double>(source.cols());
  result.inlier_ratio = static_cast<double>(fin.inliers) / n_src;
  if (fin.inliers > 0) {
    result.rmse_m = std::sqrt(fin.inlier_r2 / fin.inliers);
    result.fitness_m = fin.inlier_abs / fin.inliers;
  }
  if (fin.weight_sum > 0.0) {
    const Matrix6d info = fin.h / fin.weight_sum;
    schurEigen(info, 0, result.translation_eigenvalues, &result.weakest_direction);
    schurEigen(info, 1, result.rotation_eigenvalues, nullptr);
    // Covariance = sigma^2 H^-1 (eigenvalues floored so a degenerate H gives a huge,
    // finite variance along its null space instead of inf/NaN).
    // sigma^2: the weighted mean squared residual, corrected for the six fitted unknowns.
    const double n_corr = static_cast<double>(fin.correspondences);
    const double sigma2 = (fin.weighted_r2 / fin.weight_sum) * n_corr / std::max(1.0, n_corr - 6.0);
    const Eigen::SelfAdjointEigenSolver<Matrix6d> es(fin.h);
    Vector6d inv = es.eigenvalues();
    const double floor = 1e-9 * std::max(inv.maxCoeff(), 1e-12);
    for (int i = 0; i < 6; ++i) inv(i) = 1.0 / std::max(inv(i), floor);
    result.covariance = sigma2 * (es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose());
  }
  result.jump_m = (pose.translation - initial_guess.translation).norm();
  result.jump_rad = rotationAngle(initial_guess, pose);

  IcpHealth& h = result.health;
  h.converged = converged;
  h.too_few_correspondences = fin.correspondences < config_.min_correspondences;
  h.low_overlap = result.inlier_ratio < config_.min_inlier_ratio;
  h.high_residual = fin.inliers == 0 || result.rmse_m > config_.max_rmse_m;
  h.degenerate = fin.weight_sum <= 0.0 ||
                 result.translation_eigenvalues(0) < config_.min_translation_information ||
                 result.rotation_eigenvalues(0) < config_.min_rotation_information_m2;
  h.pose_jump = result.jump_m > config_.max_pose_jump_m || result.jump_rad > config_.max_pose_jump_rad;

  // Worst problem first: without data nothing else means anything; a scan that does not
  // overlap the map or cannot fix every direction is untrustworthy however small its
  // residual; a jump or loose fit is suspect; not converging is the mildest.
  if (h.too_few_correspondences) result.status = IcpStatus::TooFewCorrespondences;
  else if (h.low_overlap) result.status = IcpStatus::LowOverlap;
  else if (h.degenerate) result.status = IcpStatus::Degenerate;
  else if (h.pose_jump) result.status = IcpStatus::PoseJump;
  else if (h.high_residual) result.status = IcpStatus::HighResidual;
  else if (!h.converged) result.status = IcpStatus::NotConverged;
  else result.status = IcpStatus::Ok;
  return result;
}

namespace {

// Pose at normalized sweep time tau between a (tau = 0) and b (tau = 1): linear
// translation, geodesic rotation R(tau) = exp(tau log(R_b R_a^T)) R_a.
Pose3 interpolatePose(const Pose3& a, const Pose3& b, double tau) {
  const Eigen::AngleAxisd rel(b.rotation * a.rotation.conjugate());
  const Eigen::Quaterniond q(Eigen::AngleAxisd(tau * rel.angle(), rel.axis()));
  return {a.translation + tau * (b.translation - a.translation), (q * a.rotation).normalized()};
}

}  // namespace

IcpResult PointToPlaneIcp::alignSweep(const VoxelMap& target, const Eigen::Matrix3Xd& source, const Eigen::VectorXd& tau,
                                      const Pose3& initial_guess, double motion_sigma_m, double motion_sigma_rad,
                                      Pose3* end_pose) const {
  require(tau.size() == source.cols(), "PointToPlaneIcp.alignSweep: tau has " + std::to_string(tau.size()) +
                                           " entries for " + std::to_string(source.cols()) + " points");
  require(motion_sigma_m > 0.0 && motion_sigma_rad > 0.0,
          "PointToPlaneIcp.alignSweep: motion_sigma_m and motion_sigma_rad must be > 0");
  if (target.empty() || source.cols() == 0) return align(target, source, initial_guess);
  using Matrix12d = Eigen::Matrix<double, 12, 12>;
  using Vector12d = Eigen::Matrix<double, 12, 1>;
  const double max_d2 = config_.max_correspondence_distance_m * config_.max_correspondence_distance_m;
  const auto& normals = target.normals();
  const auto& points = target.points();
  const auto& valid = target.normalValid();
  const auto& planarity = target.planarity();
  const auto min_planarity = static_cast<float>(config_.min_planarity);
  // The prior on the sweep's relative motion, in the point residuals' units (residuals of
  // nominal size kernel_scale_m): lambda = (c / sigma)^2.
  const double c2 = config_.kernel_scale_m * config_.kernel_scale_m;
  const double lambda_t = c2 / (motion_sigma_m * motion_sigma_m);
  const double lambda_r = c2 / (motion_sigma_rad * motion_sigma_rad);

  Pose3 a = initial_guess, b = initial_guess;
  for (int it = 0; it < config_.max_iterations; ++it) {
    Matrix12d h = Matrix12d::Zero();
    Vector12d g = Vector12d::Zero();
    double weight_sum = 0.0;
    int corr = 0;
    std::size_t j = 0;
    double d2 = 0.0;
    // The relative rotation once per iteration; per point only exp(tau * angle * axis).
    const Eigen::AngleAxisd rel_ab(b.rotation * a.rotation.conjugate());
    const Eigen::Vector3d dt_ab = b.translation - a.translation;
    for (Eigen::Index i = 0; i < source.cols(); ++i) {
      const double t = std::clamp(tau(i), 0.0, 1.0);
      const Pose3 p(a.translation + t * dt_ab, Eigen::Quaterniond(Eigen::AngleAxisd(t * rel_ab.angle(), rel_ab.axis())) * a.rotation);
      const Eigen::Vector3d q = p.rotation * source.col(i) + p.translation;
      if (!target.nearest(q, j, d2) || d2 > max_d2) continue;
      if (!valid[j] || planarity[j] < min_planarity) continue;
      const Eigen::Vector3d n = normals.col(static_cast<Eigen::Index>(j));
      const double r = n.dot(q - points.col(static_cast<Eigen::Index>(j)));
      const double w = robustWeight(kernel_, r, config_.kernel_scale_m);
      Vector6d j6;
      j6.head<3>() = n;
      j6.tail<3>() = (q - p.translation).cross(n);
      Vector12d jac;
      jac.head<6>() = (1.0 - t) * j6;
      jac.tail<6>() = t * j6;
      h.selfadjointView<Eigen::Lower>().rankUpdate(jac, w);
      g += w * r * jac;
      weight_sum += w;
      ++corr;
    }
    if (corr < config_.min_correspondences) break;
    h = h.selfadjointView<Eigen::Lower>();
    // Prior: e = [t_b - t_a; log(R_b R_a^T)] ~ 0, de/d(delta_a) = -I, de/d(delta_b) = I.
    Vector6d e;
    e.head<3>() = b.translation - a.translation;
    const Eigen::AngleAxisd rel(b.rotation * a.rotation.conjugate());
    e.tail<3>() = rel.angle() * rel.axis();
    Vector6d lam;
    lam << Eigen::Vector3d::Constant(lambda_t), Eigen::Vector3d::Constant(lambda_r);
    for (int k = 0; k < 6; ++k) {
      h(k, k) += lam(k);
      h(k + 6, k + 6) += lam(k);
      h(k, k + 6) -= lam(k);
      h(k + 6, k) -= lam(k);
      g(k) -= lam(k) * e(k);
      g(k + 6) += lam(k) * e(k);
    }
    h.diagonal().array() += 1e-4 * std::max(weight_sum, 1.0);
    const Vector12d delta = -h.ldlt().solve(g);
    if (!delta.allFinite()) break;
    a = applyIncrement(a, delta.head<6>());
    b = applyIncrement(b, delta.tail<6>());
    if (delta.head<3>().norm() < config_.convergence_translation_m && delta.tail<3>().norm() < config_.convergence_translation_m &&
        delta.segment<3>(3).norm() < config_.convergence_rotation_rad &&
        delta.segment<3>(9).norm() < config_.convergence_rotation_rad)
      break;
  }
  // Re-express every point at tau = 0 with the estimated motion and refine (health, covariance).
  Eigen::Matrix3Xd at_start(3, source.cols());
  const Pose3 inv_a = a.inverse();
  for (Eigen::Index i = 0; i < source.cols(); ++i) {
    const Pose3 p = inv_a * interpolatePose(a, b, std::clamp(tau(i), 0.0, 1.0));
    at_start.col(i) = p.rotation * source.col(i) + p.translation;
  }
  if (end_pose) *end_pose = b;
  IcpResult result = align(target, at_start, a);
  // The jump is measured from the caller's guess, not from the sweep estimate.
  result.jump_m = (result.pose.translation - initial_guess.translation).norm();
  result.jump_rad = rotationAngle(initial_guess, result.pose);
  result.health.pose_jump = result.jump_m > config_.max_pose_jump_m || result.jump_rad > config_.max_pose_jump_rad;
  if (result.health.pose_jump && (result.status == IcpStatus::Ok || result.status == IcpStatus::NotConverged ||
                                  result.status == IcpStatus::HighResidual))
    result.status = IcpStatus::PoseJump;
  return result;
}

}  // namespace sylva::localization
