// Circle fits to bark returns for the elevation mapper's stem footprints (PCL RANSAC with
// the 2D circle model). Kept out of elevation_mapper.cpp so that only the files named
// *_pcl.cpp include PCL (each costs ~10 s and 0.7 GB to compile).
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_circle.h>

#include <cmath>

#include "elevation_detail.hpp"

namespace sylva::mapping::detail {

CircleFit fitCircle2d(const std::vector<float>& xy, double tolerance_m, double r_min, double r_max,
                      std::size_t min_inliers, int max_iterations) {
  CircleFit fit;
  const std::size_t n = xy.size() / 2;
  if (n < std::max<std::size_t>(3, min_inliers)) return fit;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->points.reserve(n);
  for (std::size_t i = 0; i < n; ++i) cloud->points.emplace_back(xy[2 * i], xy[2 * i + 1], 0.0f);
  cloud->width = static_cast<std::uint32_t>(n);
  cloud->height = 1;
  cloud->is_dense = true;
  // random = false: PCL seeds its generators with a fixed value, so fits are reproducible.
  pcl::SampleConsensusModelCircle2D<pcl::PointXYZ>::Ptr model(
      new pcl::SampleConsensusModelCircle2D<pcl::PointXYZ>(cloud, /*random=*/false));
  model->setRadiusLimits(r_min, r_max);
  pcl::RandomSampleConsensus<pcl::PointXYZ> ransac(model, tolerance_m);
  ransac.setMaxIterations(max_iterations);
  ransac.setProbability(0.999);
  if (!ransac.computeModel()) return fit;
  pcl::Indices inliers;
  ransac.getInliers(inliers);
  if (inliers.size() < min_inliers) return fit;
  Eigen::VectorXf coeff, refined;
  ransac.getModelCoefficients(coeff);
  model->optimizeModelCoefficients(inliers, coeff, refined);
  if (refined.size() != 3 || !refined.allFinite()) refined = coeff;
  if (static_cast<double>(refined[2]) < r_min || static_cast<double>(refined[2]) > r_max) refined = coeff;
  model->selectWithinDistance(refined, tolerance_m, inliers);
  if (inliers.size() < min_inliers) return fit;
  fit.cx = static_cast<double>(refined[0]);
  fit.cy = static_cast<double>(refined[1]);
  fit.r = static_cast<double>(refined[2]);
  fit.inliers = inliers.size();
  double sq = 0.0;
  std::uint32_t sectors = 0;
  fit.inlier_index.reserve(inliers.size());
  for (const auto i : inliers) {
    const auto k = static_cast<std::size_t>(i);
    const double dx = static_cast<double>(xy[2 * k]) - fit.cx, dy = static_cast<double>(xy[2 * k + 1]) - fit.cy;
    const double e = std::hypot(dx, dy) - fit.r;
    sq += e * e;
    const double a = std::atan2(dy, dx) + M_PI;  // [0, 2 pi]
    const auto sector = std::min(15, static_cast<int>(a / (2.0 * M_PI) * 16.0));
    sectors |= 1u << sector;
    fit.inlier_index.push_back(static_cast<std::uint32_t>(k));
  }
  fit.rms_m = std::sqrt(sq / static_cast<double>(inliers.size()));
  fit.arc_coverage_rad = static_cast<double>(__builtin_popcount(sectors)) * (2.0 * M_PI / 16.0);
  fit.ok = true;
  return fit;
}

}  // namespace sylva::mapping::detail
