#pragma once
// Internal: the only door to PCL in the perception module. Eigen/std types in and out so
// that only pcl_ops.cpp includes PCL headers (compile time and memory, DESIGN.md).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "sylva/core/point_cloud.hpp"

namespace sylva::perception::detail {

/// Euclidean clusters (PCL EuclideanClusterExtraction over a kd-tree) of `points`;
/// each cluster is a sorted list of indices into `points`. Clusters are returned in
/// a deterministic order (by their smallest index).
std::vector<std::vector<int>> euclideanClusters(const std::vector<Eigen::Vector3f>& points, double tolerance_m,
                                                int min_size, int max_size);

struct RansacCircleResult {
  bool ok = false;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius_m = 0.0;
  std::vector<int> inliers;
};

/// RANSAC circle in the x-y plane (PCL SACMODEL_CIRCLE2D) with radius limits. PCL seeds its
/// generator with a constant, so the result depends on the input only.
RansacCircleResult ransacCircle2d(const std::vector<Eigen::Vector2d>& points, double threshold_m,
                                  double min_radius_m, double max_radius_m, int max_iterations);

struct IcpResult {
  bool converged = false;
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  double fitness = 0.0;  ///< mean squared correspondence distance, m^2
};

/// Point-to-point ICP (PCL IterativeClosestPoint) aligning `source` onto `target`, started
/// from `guess`; returns target_T_source.
IcpResult icp(const PointMatrix& source, const PointMatrix& target, const Eigen::Isometry3d& guess,
              double max_correspondence_m, int max_iterations);

}  // namespace sylva::perception::detail
