#pragma once
// A registration target: a point cloud reduced to one centroid per voxel, with a surface
// normal per centroid (PCA of its neighbours) and a k-d tree for nearest-neighbour queries.
// This is what point-to-plane ICP aligns a scan against (paper Sec. 5: the scan is
// registered to the prior map cloud). Immutable after construction; queries are
// thread-safe, so one map can be shared by const reference between localizers.
#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/point_cloud.hpp"

namespace sylva::localization {

/// Voxel-grid downsampling: the centroid of the points in each occupied cube of edge
/// `voxel_size_m`. Output order is the order in which voxels are first hit, so the result
/// is deterministic for a given input. Throws InvalidArgument if voxel_size_m <= 0.
Eigen::Matrix3Xd voxelDownsample(const Eigen::Matrix3Xd& points, double voxel_size_m);
/// Same for a PointCloud's stored coordinates (the origin is not added).
Eigen::Matrix3Xd voxelDownsample(const PointCloud& cloud, double voxel_size_m);
/// The stored coordinates of a cloud as a 3 x N matrix.
Eigen::Matrix3Xd toMatrix3X(const PointCloud& cloud);

/// Parameters of a VoxelMap: voxel size and the normal estimation.
struct VoxelMapConfig {
  /// Map voxel edge. 0.2 m keeps trunk surfaces (DBH 0.2-0.5 m, paper Sec. 9.2) resolved
  /// while a 40 x 40 m stand stays ~10^5 centroids.
  double voxel_size_m = 0.2;
  /// Neighbours used for each normal (PCA). 10-20 is the usual range for ICP normals.
  int normal_neighbours = 12;
  /// Neighbours farther than this are not used for the normal (m); a centroid with fewer
  /// than 3 neighbours inside gets no normal (normal_valid false).
  double normal_radius_m = 1.0;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// A point cloud map for registration: voxel centroids with PCA normals and planarity,
/// and a k-d tree (nanoflann) over them. Immutable after building; share by const pointer.
class VoxelMap {
 public:
  /// An empty map.
  VoxelMap();
  ~VoxelMap();
  /// Moves the map (and its k-d tree).
  VoxelMap(VoxelMap&&) noexcept;
  /// Moves the map (and its k-d tree).
  VoxelMap& operator=(VoxelMap&&) noexcept;
  VoxelMap(const VoxelMap&) = delete;
  VoxelMap& operator=(const VoxelMap&) = delete;

  /// Builds the map from points (3 x N, the map frame). Throws InvalidArgument for an
  /// empty input, non-finite coordinates or a bad config.
  static VoxelMap build(const Eigen::Matrix3Xd& points, const VoxelMapConfig& config = VoxelMapConfig());
  /// From a cloud's stored coordinates; the cloud's origin is kept as origin(): poses
  /// estimated against this map are in the stored (re-centred) frame.
  static VoxelMap build(const PointCloud& cloud, const VoxelMapConfig& config = VoxelMapConfig());
  /// Builds from already-voxelized centroids and their normals (no downsampling or PCA).
  static VoxelMap fromPointsAndNormals(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                                       const VoxelMapConfig& config = VoxelMapConfig());

  /// Number of centroids.
  std::size_t size() const { return static_cast<std::size_t>(points_.cols()); }
  /// Whether the map has no centroid.
  bool empty() const { return points_.cols() == 0; }
  /// The parameters it was built with.
  const VoxelMapConfig& config() const { return config_; }
  /// Voxel centroids (3 x N).
  const Eigen::Matrix3Xd& points() const { return points_; }
  /// Unit normals (3 x N), oriented towards +z where ambiguous (zero where invalid).
  const Eigen::Matrix3Xd& normals() const { return normals_; }
  /// Whether a centroid has a usable normal (enough neighbours, a clear plane).
  const std::vector<bool>& normalValid() const { return normal_valid_; }
  /// Planarity (l2 - l1) / l3 of the neighbourhood's covariance eigenvalues l1<=l2<=l3.
  const std::vector<float>& planarity() const { return planarity_; }
  /// Offset (m) of the stored frame in the source frame (as PointCloud::origin()).
  const Eigen::Vector3d& origin() const { return origin_; }
  /// Sets that offset (m) without moving the centroids.
  void setOrigin(const Eigen::Vector3d& origin) { origin_ = origin; }
  /// Lower corner of the centroids' axis-aligned bounds (m).
  Eigen::Vector3d minBound() const { return min_bound_; }
  /// Upper corner of the centroids' axis-aligned bounds (m).
  Eigen::Vector3d maxBound() const { return max_bound_; }

  /// Nearest centroid of `query`; returns false for an empty map. `dist_sq` is squared metres.
  bool nearest(const Eigen::Vector3d& query, std::size_t& index, double& dist_sq) const;
  /// The k nearest centroids (sorted by distance; fewer if the map is smaller).
  std::vector<std::size_t> knn(const Eigen::Vector3d& query, std::size_t k,
                               std::vector<double>* dist_sq = nullptr) const;
  /// Centroids within `radius_m` of `query` (sorted by distance).
  std::vector<std::size_t> radius(const Eigen::Vector3d& query, double radius_m) const;

 private:
  struct Index;
  void buildIndex();
  void estimateNormals();

  VoxelMapConfig config_;
  Eigen::Matrix3Xd points_;
  Eigen::Matrix3Xd normals_;
  std::vector<bool> normal_valid_;
  std::vector<float> planarity_;
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d min_bound_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d max_bound_ = Eigen::Vector3d::Zero();
  std::unique_ptr<Index> index_;
};

}  // namespace sylva::localization
