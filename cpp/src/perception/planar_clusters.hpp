#pragma once
// Internal: Euclidean clusters of 2D points (single linkage: two points closer than the
// tolerance are in one cluster) on a hash grid of tolerance-sized cells, for the slices of the
// stem search. Same clusters as PCL's EuclideanClusterExtraction on the points with z = 0, at a
// fraction of its cost (no kd-tree or octree, one pass over neighbouring cells).
#include <Eigen/Core>
#include <vector>

namespace sylva::perception::detail {

/// Clusters of at least `min_size` points; each a sorted list of indices into `points`,
/// the clusters ordered by their smallest index (deterministic).
std::vector<std::vector<int>> planarClusters(const std::vector<Eigen::Vector2d>& points, double tolerance_m,
                                             int min_size);

}  // namespace sylva::perception::detail
