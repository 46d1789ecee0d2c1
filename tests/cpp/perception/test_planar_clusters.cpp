#include <gtest/gtest.h>

#include <random>

#include "../../../cpp/src/perception/pcl_ops.hpp"
#include "../../../cpp/src/perception/planar_clusters.hpp"

using namespace sylva::perception;

// The stem search's slab clusters: the same clusters, in the same order, as PCL's Euclidean
// cluster extraction on the points at z = 0, on blobs, rings and scattered points at the
// tolerances of the search scales.
TEST(PlanarClusters, SameClustersAsPclEuclideanClusters) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> n(0.0, 1.0);
  for (double tol : {0.05, 0.083, 0.2}) {
    std::vector<Eigen::Vector2d> pts;
    for (int b = 0; b < 12; ++b) {  // blobs and rings of several sizes and densities
      const Eigen::Vector2d c(10 * u(rng), 10 * u(rng));
      const double r = 0.05 + 0.3 * u(rng);
      const int count = 5 + static_cast<int>(200 * u(rng));
      for (int i = 0; i < count; ++i) {
        const double a = 6.283185307179586 * u(rng);
        pts.push_back(b % 2 ? Eigen::Vector2d(c + r * Eigen::Vector2d(std::cos(a), std::sin(a)) + 0.005 * Eigen::Vector2d(n(rng), n(rng)))
                            : Eigen::Vector2d(c + r * Eigen::Vector2d(n(rng), n(rng))));
      }
    }
    for (int i = 0; i < 800; ++i) pts.emplace_back(10 * u(rng), 10 * u(rng));  // scattered: pairs near the tolerance
    std::vector<Eigen::Vector3f> p3;
    for (const auto& p : pts) p3.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), 0.0f);
    for (int min_size : {1, 5, 12}) {
      const auto ref = detail::euclideanClusters(p3, tol, min_size, std::numeric_limits<int>::max());
      const auto got = detail::planarClusters(pts, tol, min_size);
      SCOPED_TRACE("tolerance " + std::to_string(tol) + " m, min size " + std::to_string(min_size));
      ASSERT_GT(ref.size(), 3u);
      EXPECT_EQ(got, ref);
    }
  }
  EXPECT_TRUE(detail::planarClusters({}, 0.05, 1).empty());
  EXPECT_TRUE(detail::planarClusters({Eigen::Vector2d(0, 0)}, 0.0, 1).empty());
}
