// Voxel map: centroid downsampling, PCA normals and a nanoflann k-d tree.
#include "sylva/localization/voxel_map.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdint>
#include <nanoflann.hpp>
#include <string>
#include <unordered_map>

#include "sylva/core/error.hpp"

namespace sylva::localization {

namespace {

// nanoflann dataset adaptor over the columns of a 3 x N matrix.
struct ColumnAdaptor {
  const Eigen::Matrix3Xd* points = nullptr;
  std::size_t kdtree_get_point_count() const { return static_cast<std::size_t>(points->cols()); }
  double kdtree_get_pt(std::size_t idx, std::size_t dim) const {
    return (*points)(static_cast<Eigen::Index>(dim), static_cast<Eigen::Index>(idx));
  }
  template <class Bbox>
  bool kdtree_get_bbox(Bbox& /*bb*/) const {
    return false;
  }
};

using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, ColumnAdaptor>,
                                                    ColumnAdaptor, 3, std::uint32_t>;

// Packs three 21-bit signed voxel coordinates into one key (+-1e6 voxels per axis: at
// 0.05 m that is +-52 km, more than any stand).
std::uint64_t voxelKey(const Eigen::Vector3d& p, double inv_size) {
  const auto pack = [](double v) {
    const auto i = static_cast<std::int64_t>(std::floor(v));
    return static_cast<std::uint64_t>(i + (std::int64_t{1} << 20)) & ((std::uint64_t{1} << 21) - 1);
  };
  return (pack(p.x() * inv_size) << 42) | (pack(p.y() * inv_size) << 21) | pack(p.z() * inv_size);
}

}  // namespace

struct VoxelMap::Index {
  ColumnAdaptor adaptor;
  KdTree tree;
  explicit Index(const Eigen::Matrix3Xd* points)
      : adaptor{points}, tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10)) {
    tree.buildIndex();
  }
};

Eigen::Matrix3Xd voxelDownsample(const Eigen::Matrix3Xd& points, double voxel_size_m) {
  require(voxel_size_m > 0.0 && std::isfinite(voxel_size_m),
          "voxelDownsample: voxel_size_m must be > 0 (got " + std::to_string(voxel_size_m) + ")");
  const double inv = 1.0 / voxel_size_m;
  std::unordered_map<std::uint64_t, std::uint32_t> slot;
  slot.reserve(static_cast<std::size_t>(points.cols()));
  std::vector<Eigen::Vector3d> sums;
  std::vector<int> counts;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d p = points.col(i);
    if (!p.allFinite()) continue;  // dropped returns may be NaN in a driver's organized cloud
    const auto [it, inserted] = slot.emplace(voxelKey(p, inv), static_cast<std::uint32_t>(sums.size()));
    if (inserted) {
      sums.push_back(p);
      counts.push_back(1);
    } else {
      sums[it->second] += p;
      ++counts[it->second];
    }
  }
  Eigen::Matrix3Xd out(3, static_cast<Eigen::Index>(sums.size()));
  for (std::size_t k = 0; k < sums.size(); ++k) out.col(static_cast<Eigen::Index>(k)) = sums[k] / counts[k];
  return out;
}

Eigen::Matrix3Xd toMatrix3X(const PointCloud& cloud) { return cloud.xyz().transpose(); }

Eigen::Matrix3Xd voxelDownsample(const PointCloud& cloud, double voxel_size_m) {
  return voxelDownsample(toMatrix3X(cloud), voxel_size_m);
}

void VoxelMapConfig::visitFields(FieldVisitor& v) {
  v.field("voxel_size_m", voxel_size_m);
  v.field("normal_neighbours", normal_neighbours);
  v.field("normal_radius_m", normal_radius_m);
}

void VoxelMapConfig::validate() const {
  require(voxel_size_m > 0.0, "VoxelMapConfig.voxel_size_m must be > 0");
  require(normal_neighbours >= 3, "VoxelMapConfig.normal_neighbours must be >= 3");
  require(normal_radius_m > 0.0, "VoxelMapConfig.normal_radius_m must be > 0");
}

VoxelMap::VoxelMap() = default;
VoxelMap::~VoxelMap() = default;
VoxelMap::VoxelMap(VoxelMap&& other) noexcept { *this = std::move(other); }
VoxelMap& VoxelMap::operator=(VoxelMap&& other) noexcept {
  if (this == &other) return *this;
  config_ = other.config_;
  points_ = std::move(other.points_);
  normals_ = std::move(other.normals_);
  normal_valid_ = std::move(other.normal_valid_);
  planarity_ = std::move(other.planarity_);
  origin_ = other.origin_;
  min_bound_ = other.min_bound_;
  max_bound_ = other.max_bound_;
  // The k-d tree's adaptor points at points_, whose heap buffer moved with it; rebuild
  // the adaptor pointer (the tree itself only stores indices).
  index_ = std::move(other.index_);
  if (index_) index_->adaptor.points = &points_;
  return *this;
}

VoxelMap VoxelMap::build(const Eigen::Matrix3Xd& points, const VoxelMapConfig& config) {
  config.validate();
  require(points.cols() > 0, "VoxelMap::build: the map cloud is empty");
  require(points.allFinite(), "VoxelMap::build: the map cloud has non-finite coordinates");
  VoxelMap map;
  map.config_ = config;
  map.points_ = voxelDownsample(points, config.voxel_size_m);
  map.buildIndex();
  map.estimateNormals();
  return map;
}

VoxelMap VoxelMap::build(const PointCloud& cloud, const VoxelMapConfig& config) {
  VoxelMap map = build(toMatrix3X(cloud), config);
  map.origin_ = cloud.origin();
  return map;
}

VoxelMap VoxelMap::fromPointsAndNormals(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                                        const VoxelMapConfig& config) {
  config.validate();
  require(points.cols() > 0, "VoxelMap::fromPointsAndNormals: points is empty");
  require(normals.cols() == points.cols(), "VoxelMap::fromPointsAndNormals: normals has " +
                                               std::to_string(normals.cols()) + " columns, points " +
                                               std::to_string(points.cols()));
  require(points.allFinite() && normals.allFinite(),
          "VoxelMap::fromPointsAndNormals: non-finite points or normals");
  VoxelMap map;
  map.config_ = config;
  map.points_ = points;
  map.normals_ = normals;
  map.normal_valid_.assign(map.size(), false);
  map.planarity_.assign(map.size(), 1.0f);
  for (Eigen::Index i = 0; i < normals.cols(); ++i) {
    const double n = normals.col(i).norm();
    if (n > 1e-9) {
      map.normals_.col(i) /= n;
      map.normal_valid_[static_cast<std::size_t>(i)] = true;
    }
  }
  map.buildIndex();
  return map;
}

void VoxelMap::buildIndex() {
  min_bound_ = points_.rowwise().minCoeff();
  max_bound_ = points_.rowwise().maxCoeff();
  index_ = std::make_unique<Index>(&points_);
}

void VoxelMap::estimateNormals() {
  const std::size_t n = size();
  normals_.setZero(3, static_cast<Eigen::Index>(n));
  planarity_.assign(n, 0.0f);
  std::vector<char> valid(n, 0);  // vector<bool> is not safe to write from several threads
  const auto k = static_cast<std::size_t>(config_.normal_neighbours);
  const double r2 = config_.normal_radius_m * config_.normal_radius_m;
  // Each centroid's normal depends only on the (immutable) tree: any thread count gives
  // the same normals.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 512), [&](const tbb::blocked_range<std::size_t>& range) {
    std::vector<std::uint32_t> idx(k);
    std::vector<double> d2(k);
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      const Eigen::Vector3d q = points_.col(static_cast<Eigen::Index>(i));
      const std::size_t found = index_->tree.knnSearch(q.data(), k, idx.data(), d2.data());
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      int m = 0;
      for (std::size_t j = 0; j < found; ++j) {
        if (d2[j] > r2) continue;
        mean += points_.col(static_cast<Eigen::Index>(idx[j]));
        ++m;
      }
      if (m < 3) continue;
      mean /= m;
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
      for (std::size_t j = 0; j < found; ++j) {
        if (d2[j] > r2) continue;
        const Eigen::Vector3d d = points_.col(static_cast<Eigen::Index>(idx[j])) - mean;
        cov += d * d.transpose();
      }
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
      const Eigen::Vector3d ev = es.eigenvalues();  // ascending
      if (!(ev(2) > 0.0)) continue;
      Eigen::Vector3d normal = es.eigenvectors().col(0);
      // Orient up (ground) so normals of neighbouring voxels agree; the residual n.(p - q)
      // is sign-invariant in the least squares, this only makes the output readable.
      if (normal.z() < 0.0) normal = -normal;
      normals_.col(static_cast<Eigen::Index>(i)) = normal;
      planarity_[i] = static_cast<float>((ev(1) - ev(0)) / ev(2));
      valid[i] = 1;
    }
  });
  normal_valid_.assign(valid.begin(), valid.end());
}

bool VoxelMap::nearest(const Eigen::Vector3d& query, std::size_t& index, double& dist_sq) const {
  if (!index_ || empty()) return false;
  std::uint32_t i = 0;
  double d2 = 0.0;
  if (index_->tree.knnSearch(query.data(), 1, &i, &d2) == 0) return false;
  index = i;
  dist_sq = d2;
  return true;
}

std::vector<std::size_t> VoxelMap::knn(const Eigen::Vector3d& query, std::size_t k,
                                       std::vector<double>* dist_sq) const {
  std::vector<std::size_t> out;
  if (!index_ || empty() || k == 0) return out;
  std::vector<std::uint32_t> idx(k);
  std::vector<double> d2(k);
  const std::size_t found = index_->tree.knnSearch(query.data(), k, idx.data(), d2.data());
  out.assign(idx.begin(), idx.begin() + static_cast<std::ptrdiff_t>(found));
  if (dist_sq) dist_sq->assign(d2.begin(), d2.begin() + static_cast<std::ptrdiff_t>(found));
  return out;
}

std::vector<std::size_t> VoxelMap::radius(const Eigen::Vector3d& query, double radius_m) const {
  std::vector<std::size_t> out;
  if (!index_ || empty() || !(radius_m > 0.0)) return out;
  std::vector<std::pair<std::uint32_t, double>> matches;
  nanoflann::SearchParams params;
  params.sorted = true;
  index_->tree.radiusSearch(query.data(), radius_m * radius_m, matches, params);
  out.reserve(matches.size());
  for (const auto& m : matches) out.push_back(m.first);
  return out;
}

}  // namespace sylva::localization
