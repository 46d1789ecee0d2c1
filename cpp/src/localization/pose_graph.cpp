// SE(3) pose graph with Ceres: relative-pose residuals (as in Ceres' pose_graph_3d
// example), a quaternion manifold per node and a robust loss on loop closures.
#include "sylva/localization/pose_graph.hpp"

#include <ceres/ceres.h>
#include <ceres/manifold.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <memory>

#include "sylva/core/error.hpp"

namespace sylva::localization {

void PoseGraphConfig::visitFields(FieldVisitor& v) {
  v.field("max_iterations", max_iterations);
  v.field("loop_loss", loop_loss);
  v.field("loop_loss_scale", loop_loss_scale);
  v.field("function_tolerance", function_tolerance);
}

void PoseGraphConfig::validate() const {
  require(max_iterations >= 1 && max_iterations <= 10000, "PoseGraphConfig.max_iterations must be in [1, 10000]");
  require(loop_loss == "cauchy" || loop_loss == "huber" || loop_loss == "none",
          "PoseGraphConfig.loop_loss must be 'cauchy', 'huber' or 'none', got '" + loop_loss + "'");
  require(std::isfinite(loop_loss_scale) && loop_loss_scale > 0.0, "PoseGraphConfig.loop_loss_scale must be > 0");
  require(std::isfinite(function_tolerance) && function_tolerance > 0.0 && function_tolerance < 1.0,
          "PoseGraphConfig.function_tolerance must be in (0, 1)");
}

namespace {

// r = sqrt(I) * [R_a^T (p_b - p_a) - p_meas; 2 vec(q_meas^-1 * q_a^-1 q_b)].
struct RelativePoseCost {
  RelativePoseCost(const Pose3& measurement, const Eigen::Matrix<double, 6, 6>& sqrt_information)
      : p_(measurement.translation), q_(measurement.rotation), sqrt_info_(sqrt_information) {}

  template <typename T>
  bool operator()(const T* const pa, const T* const qa, const T* const pb, const T* const qb, T* residual) const {
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> p_a(pa), p_b(pb);
    Eigen::Map<const Eigen::Quaternion<T>> q_a(qa), q_b(qb);
    const Eigen::Quaternion<T> q_a_inv = q_a.conjugate();
    const Eigen::Quaternion<T> q_ab = q_a_inv * q_b;
    const Eigen::Matrix<T, 3, 1> p_ab = q_a_inv * (p_b - p_a);
    const Eigen::Quaternion<T> dq = q_.template cast<T>().conjugate() * q_ab;
    Eigen::Map<Eigen::Matrix<T, 6, 1>> r(residual);
    r.template head<3>() = p_ab - p_.template cast<T>();
    // The double cover: q and -q are the same rotation; take the short way.
    const T sign = dq.w() < T(0) ? T(-1) : T(1);
    r.template tail<3>() = T(2) * sign * dq.vec();
    r.applyOnTheLeft(sqrt_info_.template cast<T>());
    return true;
  }

  Eigen::Vector3d p_;
  Eigen::Quaterniond q_;
  Eigen::Matrix<double, 6, 6> sqrt_info_;
};

// r = (R^T e_z - up_measured) / sigma: the tilt error (rad for small errors).
struct GravityCost {
  GravityCost(const Eigen::Vector3d& up, double sigma) : up_(up), inv_sigma_(1.0 / sigma) {}
  template <typename T>
  bool operator()(const T* const q, T* residual) const {
    Eigen::Map<const Eigen::Quaternion<T>> qq(q);
    const Eigen::Matrix<T, 3, 1> up_est = qq.conjugate() * Eigen::Matrix<T, 3, 1>(T(0), T(0), T(1));
    for (int i = 0; i < 3; ++i) residual[i] = (up_est[i] - T(up_[i])) * T(inv_sigma_);
    return true;
  }
  Eigen::Vector3d up_;
  double inv_sigma_;
};

Eigen::Matrix<double, 6, 6> sqrtInformation(const PoseGraphMatrix6d& info) {
  // Upper-triangular U with U^T U = I: r^T I r = |U r|^2.
  const Eigen::LLT<PoseGraphMatrix6d> llt(info);
  return llt.matrixU();
}

}  // namespace

Eigen::Matrix<double, 6, 1> relativePoseError(const Pose3& a, const Pose3& b, const Pose3& measurement) {
  RelativePoseCost cost(measurement, Eigen::Matrix<double, 6, 6>::Identity());
  Eigen::Matrix<double, 6, 1> r;
  const Eigen::Quaterniond qa = a.rotation.normalized(), qb = b.rotation.normalized();
  cost(a.translation.data(), qa.coeffs().data(), b.translation.data(), qb.coeffs().data(), r.data());
  return r;
}

std::size_t PoseGraph::addNode(const Pose3& initial) {
  require(initial.translation.allFinite() && initial.rotation.coeffs().allFinite() && initial.rotation.norm() > 1e-9,
          "PoseGraph.addNode: the pose must be finite with a non-zero quaternion");
  poses_.emplace_back(initial.translation, initial.rotation.normalized());
  fixed_.push_back(false);
  return poses_.size() - 1;
}

std::size_t PoseGraph::addEdge(const PoseGraphEdge& edge) {
  require(edge.from < poses_.size() && edge.to < poses_.size(),
          "PoseGraph.addEdge: node " + std::to_string(std::max(edge.from, edge.to)) + " does not exist (" +
              std::to_string(poses_.size()) + " nodes)");
  require(edge.from != edge.to, "PoseGraph.addEdge: an edge needs two different nodes");
  require(edge.measurement.translation.allFinite() && edge.measurement.rotation.coeffs().allFinite(),
          "PoseGraph.addEdge: the measurement must be finite");
  require(edge.information.allFinite() && (edge.information - edge.information.transpose()).norm() <=
                                              1e-9 * std::max(1.0, edge.information.norm()),
          "PoseGraph.addEdge: the information matrix must be finite and symmetric");
  const Eigen::LLT<PoseGraphMatrix6d> llt(edge.information);
  require(llt.info() == Eigen::Success, "PoseGraph.addEdge: the information matrix must be positive definite");
  PoseGraphEdge e = edge;
  e.measurement.rotation.normalize();
  edges_.push_back(e);
  return edges_.size() - 1;
}

void PoseGraph::addGravityPrior(std::size_t node, const Eigen::Vector3d& up_in_node, double sigma_rad) {
  require(node < poses_.size(), "PoseGraph.addGravityPrior: node " + std::to_string(node) + " does not exist");
  require(up_in_node.allFinite() && up_in_node.norm() > 1e-9, "PoseGraph.addGravityPrior: up must be a finite non-zero vector");
  require(std::isfinite(sigma_rad) && sigma_rad > 0.0, "PoseGraph.addGravityPrior: sigma_rad must be > 0");
  gravity_.push_back({node, up_in_node.normalized(), sigma_rad});
}

void PoseGraph::setFixed(std::size_t node, bool fixed) {
  require(node < poses_.size(), "PoseGraph.setFixed: node " + std::to_string(node) + " does not exist");
  fixed_[node] = fixed;
}

const Pose3& PoseGraph::pose(std::size_t node) const {
  require(node < poses_.size(), "PoseGraph.pose: node " + std::to_string(node) + " does not exist");
  return poses_[node];
}

void PoseGraph::setPose(std::size_t node, const Pose3& pose) {
  require(node < poses_.size(), "PoseGraph.setPose: node " + std::to_string(node) + " does not exist");
  poses_[node] = Pose3(pose.translation, pose.rotation.normalized());
}

void PoseGraph::removeEdges(std::vector<std::size_t> edge_ids) {
  std::sort(edge_ids.begin(), edge_ids.end());
  edge_ids.erase(std::unique(edge_ids.begin(), edge_ids.end()), edge_ids.end());
  for (auto it = edge_ids.rbegin(); it != edge_ids.rend(); ++it) {
    require(*it < edges_.size(), "PoseGraph.removeEdges: edge " + std::to_string(*it) + " does not exist");
    edges_.erase(edges_.begin() + static_cast<std::ptrdiff_t>(*it));
  }
}

double PoseGraph::edgeError(std::size_t e) const {
  require(e < edges_.size(), "PoseGraph.edgeError: edge " + std::to_string(e) + " does not exist");
  const PoseGraphEdge& edge = edges_[e];
  const Eigen::Matrix<double, 6, 1> r = relativePoseError(poses_[edge.from], poses_[edge.to], edge.measurement);
  return std::sqrt(std::max(0.0, r.dot(edge.information * r)));
}

PoseGraphResult PoseGraph::optimize(const PoseGraphConfig& config) {
  config.validate();
  PoseGraphResult result;
  if (poses_.empty() || edges_.empty()) {
    result.converged = true;
    result.message = "nothing to optimise";
    return result;
  }
  // Ceres works on raw parameter blocks: positions and quaternions (x, y, z, w as Eigen stores them).
  std::vector<Eigen::Vector3d> p(poses_.size());
  std::vector<Eigen::Quaterniond> q(poses_.size());
  for (std::size_t i = 0; i < poses_.size(); ++i) {
    p[i] = poses_[i].translation;
    q[i] = poses_[i].rotation.normalized();
  }
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::EigenQuaternionManifold quaternion_manifold;
  std::vector<bool> used(poses_.size(), false);
  for (const PoseGraphEdge& e : edges_) {
    ceres::LossFunction* loss = nullptr;
    if (e.loop_closure && config.loop_loss == "cauchy") loss = new ceres::CauchyLoss(config.loop_loss_scale);
    if (e.loop_closure && config.loop_loss == "huber") loss = new ceres::HuberLoss(config.loop_loss_scale);
    auto* cost = new ceres::AutoDiffCostFunction<RelativePoseCost, 6, 3, 4, 3, 4>(
        new RelativePoseCost(e.measurement, sqrtInformation(e.information)));
    problem.AddResidualBlock(cost, loss, p[e.from].data(), q[e.from].coeffs().data(), p[e.to].data(),
                             q[e.to].coeffs().data());
    used[e.from] = used[e.to] = true;
  }
  for (const GravityPrior& g : gravity_) {
    if (!used[g.node]) continue;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<GravityCost, 3, 4>(new GravityCost(g.up, g.sigma_rad)), nullptr,
                             q[g.node].coeffs().data());
  }
  bool any_fixed = false;
  for (std::size_t i = 0; i < poses_.size(); ++i) any_fixed = any_fixed || (fixed_[i] && used[i]);
  for (std::size_t i = 0; i < poses_.size(); ++i) {
    if (!used[i]) continue;
    problem.SetManifold(q[i].coeffs().data(), &quaternion_manifold);
    // The gauge: without a fixed node the graph floats freely; fix the first used node.
    const bool first_used = std::find(used.begin(), used.end(), true) - used.begin() == static_cast<std::ptrdiff_t>(i);
    if (fixed_[i] || (!any_fixed && first_used)) {
      problem.SetParameterBlockConstant(p[i].data());
      problem.SetParameterBlockConstant(q[i].coeffs().data());
    }
  }
  ceres::Solver::Options options;
  options.max_num_iterations = config.max_iterations;
  options.function_tolerance = config.function_tolerance;
  options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) {
    options.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  } else {
    options.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  }
  options.num_threads = 1;  // deterministic, and the graphs are small
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  result.iterations = static_cast<int>(summary.iterations.size());
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  result.message = summary.BriefReport();
  if (summary.termination_type != ceres::FAILURE) {
    for (std::size_t i = 0; i < poses_.size(); ++i) poses_[i] = Pose3(p[i], q[i].normalized());
  }
  return result;
}

}  // namespace sylva::localization
