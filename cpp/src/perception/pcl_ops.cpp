// The PCL-heavy part of perception: Euclidean clustering, RANSAC circles and ICP.

// GCC 12 reports -Warray-bounds inside Eigen's umeyama (SSE loads of a Vector3f) when PCL's ICP
// template is instantiated here: a known false positive of GCC 12 with Eigen 3.4, not in
// sylva's code. Silenced for this PCL translation unit only.
#pragma GCC diagnostic ignored "-Warray-bounds"

#include "pcl_ops.hpp"

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_circle.h>
#include <pcl/console/print.h>
#include <pcl/search/octree.h>
#include <pcl/segmentation/extract_clusters.h>

#include <algorithm>

namespace sylva::perception::detail {

namespace {
// PCL prints an error line for every degenerate RANSAC sample; that is expected on clutter
// (sylva reports failures through result structs instead).
struct QuietPcl {
  QuietPcl() { pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS); }
};
const QuietPcl quiet_pcl;
}  // namespace

std::vector<std::vector<int>> euclideanClusters(const std::vector<Eigen::Vector3f>& points, double tolerance_m,
                                                int min_size, int max_size) {
  std::vector<std::vector<int>> out;
  if (points.empty()) return out;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    (*cloud)[i] = pcl::PointXYZ(points[i].x(), points[i].y(), points[i].z());
  }
  // An octree, not the FLANN kd-tree: FLANN enters an OpenMP region per radius query, which
  // made clustering ~10x slower on this 2-core machine.
  pcl::search::Octree<pcl::PointXYZ>::Ptr tree(new pcl::search::Octree<pcl::PointXYZ>(std::max(0.01, tolerance_m)));
  tree->setInputCloud(cloud);
  pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
  ec.setClusterTolerance(tolerance_m);
  ec.setMinClusterSize(static_cast<pcl::uindex_t>(std::max(1, min_size)));
  ec.setMaxClusterSize(static_cast<pcl::uindex_t>(std::max(1, max_size)));
  ec.setSearchMethod(tree);
  ec.setInputCloud(cloud);
  std::vector<pcl::PointIndices> clusters;
  ec.extract(clusters);
  out.reserve(clusters.size());
  for (auto& c : clusters) {
    std::vector<int> idx(c.indices.begin(), c.indices.end());
    std::sort(idx.begin(), idx.end());
    out.push_back(std::move(idx));
  }
  // PCL orders by size; ties would depend on kd-tree details, so order by first index.
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.front() < b.front(); });
  return out;
}

RansacCircleResult ransacCircle2d(const std::vector<Eigen::Vector2d>& points, double threshold_m,
                                  double min_radius_m, double max_radius_m, int max_iterations) {
  RansacCircleResult result;
  if (points.size() < 3) return result;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    (*cloud)[i] = pcl::PointXYZ(static_cast<float>(points[i].x()), static_cast<float>(points[i].y()), 0.0f);
  }
  // random = false: PCL seeds with a constant, so the fit is reproducible.
  pcl::SampleConsensusModelCircle2D<pcl::PointXYZ>::Ptr model(
      new pcl::SampleConsensusModelCircle2D<pcl::PointXYZ>(cloud, false));
  model->setRadiusLimits(min_radius_m, max_radius_m);
  pcl::RandomSampleConsensus<pcl::PointXYZ> ransac(model, threshold_m);
  ransac.setMaxIterations(max_iterations);
  ransac.setProbability(0.999);
  if (!ransac.computeModel()) return result;
  Eigen::VectorXf coefficients;
  ransac.getModelCoefficients(coefficients);
  if (coefficients.size() < 3) return result;
  ransac.getInliers(result.inliers);
  result.centre = Eigen::Vector2d(static_cast<double>(coefficients[0]), static_cast<double>(coefficients[1]));
  result.radius_m = static_cast<double>(coefficients[2]);
  result.ok = result.inliers.size() >= 3 && result.radius_m >= min_radius_m && result.radius_m <= max_radius_m;
  return result;
}

IcpResult icp(const PointMatrix& source, const PointMatrix& target, const Eigen::Isometry3d& guess,
              double max_correspondence_m, int max_iterations) {
  IcpResult result;
  result.transform = guess;
  if (source.rows() < 3 || target.rows() < 3) return result;
  auto toPcl = [](const PointMatrix& m) {
    pcl::PointCloud<pcl::PointXYZ>::Ptr c(new pcl::PointCloud<pcl::PointXYZ>);
    c->resize(static_cast<std::size_t>(m.rows()));
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
      (*c)[static_cast<std::size_t>(i)] =
          pcl::PointXYZ(static_cast<float>(m(i, 0)), static_cast<float>(m(i, 1)), static_cast<float>(m(i, 2)));
    }
    return c;
  };
  pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> reg;
  reg.setInputSource(toPcl(source));
  reg.setInputTarget(toPcl(target));
  reg.setMaxCorrespondenceDistance(max_correspondence_m);
  reg.setMaximumIterations(max_iterations);
  reg.setTransformationEpsilon(1e-8);
  reg.setEuclideanFitnessEpsilon(1e-8);
  pcl::PointCloud<pcl::PointXYZ> aligned;
  reg.align(aligned, guess.matrix().cast<float>());
  result.converged = reg.hasConverged();
  result.transform.matrix() = reg.getFinalTransformation().cast<double>();
  result.fitness = reg.getFitnessScore(max_correspondence_m);
  return result;
}

}  // namespace sylva::perception::detail
