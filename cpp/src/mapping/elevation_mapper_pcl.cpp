// PCL's StatisticalOutlierRemoval for the elevation mapper, as an option ("statistical"), for
// parity with grid_map_pcl. Its k-d tree over the whole cloud costs tens of seconds at 10 M
// points, which is why the default is the bucket-based radius filter (cell_clusters.cpp).
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "elevation_detail.hpp"

namespace sylva::mapping::detail {

void pclStatisticalOutliers(const CellBuckets& buckets, int mean_k, double stddev_mul,
                            std::vector<std::uint8_t>& removed) {
  const std::size_t cells = buckets.count.size();
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  std::vector<std::uint64_t> index_of;  // PCL point -> bucket point
  std::size_t total = 0;
  for (std::size_t c = 0; c < cells; ++c) total += buckets.count[c];
  cloud->points.reserve(total);
  index_of.reserve(total);
  for (std::size_t c = 0; c < cells; ++c) {
    const std::uint64_t s = buckets.start[c];
    for (std::uint64_t i = s; i < s + buckets.count[c]; ++i) {
      const CompactPoint& p = buckets.points[i];
      cloud->points.emplace_back(p.x, p.y, p.z);
      index_of.push_back(i);
    }
  }
  cloud->width = static_cast<std::uint32_t>(cloud->points.size());
  cloud->height = 1;
  cloud->is_dense = true;
  if (cloud->points.empty()) return;

  pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor(/*extract_removed_indices=*/true);
  sor.setInputCloud(cloud);
  sor.setMeanK(mean_k);
  sor.setStddevMulThresh(stddev_mul);
  pcl::PointCloud<pcl::PointXYZ> kept;
  sor.filter(kept);
  for (const int r : *sor.getRemovedIndices()) removed[index_of[static_cast<std::size_t>(r)]] = 1;
}

}  // namespace sylva::mapping::detail
