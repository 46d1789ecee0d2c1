#pragma once
// An SE(3) pose graph (Sparse Pose Adjustment, Konolige et al. 2010, which Cartographer's
// global optimisation follows; paper Sec. 5): nodes are sensor poses, edges relative-pose
// measurements (odometry between consecutive keyframes, loop closures from registration)
// with a 6 x 6 information matrix. Loop-closure edges get a robust loss so that a wrong
// closure that slipped through the registration checks cannot bend the whole map.
// Solved with Ceres (quaternion manifold, sparse Cholesky); see docs/map_building.md.
#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"

namespace sylva::localization {

/// 6 x 6 information matrix of an edge (translation x y z, rotation x y z).
using PoseGraphMatrix6d = Eigen::Matrix<double, 6, 6>;

/// Parameters of the pose-graph optimisation (Ceres, Levenberg-Marquardt).
struct PoseGraphConfig {
  /// Levenberg-Marquardt iteration cap; graphs of a few hundred keyframes converge in < 20.
  int max_iterations = 100;
  /// Robust loss on loop-closure edges: "cauchy" (default, strongly down-weights outliers),
  /// "huber" or "none". The scale is in whitened units (sigmas of the edge's information).
  std::string loop_loss = "cauchy";
  double loop_loss_scale = 3.0;  ///< scale of the loop loss (whitened units, see loop_loss)
  /// Ceres stopping tolerance on the relative cost decrease.
  double function_tolerance = 1e-10;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// A relative pose measurement between two nodes.
struct PoseGraphEdge {
  std::size_t from = 0;  ///< the node the measurement is relative to
  std::size_t to = 0;  ///< the measured node
  /// Measured pose of `to` in the frame of `from`: T_from^-1 * T_to.
  Pose3 measurement;
  /// Information (inverse covariance), order: translation x y z, rotation x y z (the
  /// rotation error is 2 vec(q_meas^-1 q_est), i.e. radians for small errors).
  PoseGraphMatrix6d information = PoseGraphMatrix6d::Identity();
  /// Loop closure (robust loss) or odometry (plain least squares).
  bool loop_closure = false;
};

/// The outcome of an optimisation.
struct PoseGraphResult {
  bool converged = false;   ///< Ceres reported convergence (not hitting the iteration cap or failing)
  int iterations = 0;  ///< Levenberg-Marquardt iterations
  double initial_cost = 0.0;  ///< 0.5 * sum of squared (robustified) whitened residuals
  double final_cost = 0.0;  ///< the cost after optimisation (as initial_cost)
  std::string message;        ///< Ceres' one-line summary
};

/// A pose graph in SE(3): nodes with poses, relative-pose edges (odometry, loop closures
/// with a robust loss) and gravity priors, optimised with Ceres.
class PoseGraph {
 public:
  /// Adds a node with its initial estimate; returns its id (0, 1, ...).
  std::size_t addNode(const Pose3& initial);
  /// Adds an edge; InvalidArgument for unknown nodes, from == to, a non-finite measurement
  /// or an information matrix that is not symmetric positive definite.
  std::size_t addEdge(const PoseGraphEdge& edge);
  /// An absolute attitude prior on a node from gravity (an IMU's accelerometer): the world
  /// up direction expressed in the node's frame, with the tilt uncertainty (rad, 1 sigma).
  /// Only roll and pitch are constrained; it keeps a long trajectory from tilting.
  void addGravityPrior(std::size_t node, const Eigen::Vector3d& up_in_node, double sigma_rad);
  /// Number of gravity priors added.
  std::size_t gravityPriorCount() const { return gravity_.size(); }
  /// Held constant by the optimiser (the gauge; node 0 is fixed when no node is).
  void setFixed(std::size_t node, bool fixed = true);

  /// Number of nodes.
  std::size_t nodeCount() const { return poses_.size(); }
  /// Number of edges.
  std::size_t edgeCount() const { return edges_.size(); }
  /// The current pose of every node (optimised after optimize()).
  const std::vector<Pose3>& poses() const { return poses_; }
  /// The current pose of `node`; InvalidArgument for an unknown node.
  const Pose3& pose(std::size_t node) const;
  /// Sets the current pose of `node` (an initial estimate); InvalidArgument for an unknown node.
  void setPose(std::size_t node, const Pose3& pose);
  /// Every edge, by id.
  const std::vector<PoseGraphEdge>& edges() const { return edges_; }
  /// Removes the given edges (ids from addEdge; later ids shift down).
  void removeEdges(std::vector<std::size_t> edge_ids);

  /// Whitened residual of edge `e` at the current poses: sqrt(r^T I r) (chi, in sigmas).
  double edgeError(std::size_t e) const;

  /// Optimises the poses in place (deterministic: single-threaded Ceres).
  PoseGraphResult optimize(const PoseGraphConfig& config = PoseGraphConfig());

 private:
  std::vector<Pose3> poses_;
  std::vector<bool> fixed_;
  std::vector<PoseGraphEdge> edges_;
  struct GravityPrior {
    std::size_t node;
    Eigen::Vector3d up;
    double sigma_rad;
  };
  std::vector<GravityPrior> gravity_;
};

/// The relative-pose error [t; 2 vec(q)] of `measurement` vs T_a^-1 T_b (unwhitened).
Eigen::Matrix<double, 6, 1> relativePoseError(const Pose3& a, const Pose3& b, const Pose3& measurement);

}  // namespace sylva::localization
