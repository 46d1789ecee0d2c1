// VoxelMap and PointToPlaneIcp on small synthetic scenes with known transforms.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>

#include "sylva/core/error.hpp"
#include "sylva/localization/point_to_plane_icp.hpp"
#include "sylva/localization/voxel_map.hpp"

using namespace sylva;
using namespace sylva::localization;

namespace {

// Ground (gently sloped) + vertical cylinders ("trunks") + a tilted wall: every direction
// of SE(3) is constrained. Points on a jittered grid so the scene is not too regular.
Eigen::Matrix3Xd forestScene(std::uint32_t seed, bool ground_only = false) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<Eigen::Vector3d> pts;
  for (double x = -15.0; x <= 15.0; x += 0.15)
    for (double y = -15.0; y <= 15.0; y += 0.15) {
      const double px = x + 0.05 * u(rng), py = y + 0.05 * u(rng);
      pts.emplace_back(px, py, 0.03 * px + 0.1 * std::sin(0.3 * py));
    }
  if (!ground_only) {
    const double trunks[][3] = {{4, 2, 0.2}, {-3, 5, 0.3}, {6, -4, 0.25}, {-7, -6, 0.2}, {1, -9, 0.35},
                                {-10, 3, 0.3}, {9, 8, 0.2}, {-2, -3, 0.15}, {11, -1, 0.25}, {-5, 10, 0.2}};
    for (const auto& t : trunks)
      for (double z = 0.0; z < 6.0; z += 0.1)
        for (double a = 0.0; a < 2.0 * M_PI; a += 0.12)
          pts.emplace_back(t[0] + t[2] * std::cos(a), t[1] + t[2] * std::sin(a), z + 0.02 * u(rng));
  }
  Eigen::Matrix3Xd m(3, static_cast<Eigen::Index>(pts.size()));
  for (std::size_t i = 0; i < pts.size(); ++i) m.col(static_cast<Eigen::Index>(i)) = pts[i];
  return m;
}

Eigen::Matrix3Xd transformPoints(const Pose3& pose, const Eigen::Matrix3Xd& p) {
  Eigen::Matrix3Xd out = (pose.rotation.toRotationMatrix() * p).colwise() + pose.translation;
  return out;
}

}  // namespace

TEST(VoxelDownsample, CentroidsPerVoxel) {
  Eigen::Matrix3Xd p(3, 5);
  p << 0.1, 0.3, 1.2, 1.4, -0.1,  //
      0.1, 0.1, 0.1, 0.1, 0.1,    //
      0.1, 0.1, 0.1, 0.1, 0.1;
  const Eigen::Matrix3Xd d = voxelDownsample(p, 1.0);
  ASSERT_EQ(d.cols(), 3);
  EXPECT_NEAR(d(0, 0), 0.2, 1e-12);   // first voxel hit first
  EXPECT_NEAR(d(0, 1), 1.3, 1e-12);
  EXPECT_NEAR(d(0, 2), -0.1, 1e-12);  // negative coordinates get their own voxel
  EXPECT_THROW(voxelDownsample(p, 0.0), InvalidArgument);
}

TEST(VoxelMap, PlaneNormalsAndNearestMatchBruteForce) {
  const Eigen::Matrix3Xd scene = forestScene(3, true);
  const VoxelMap map = VoxelMap::build(scene);
  ASSERT_GT(map.size(), 1000u);
  // Ground normals point up (the slope is 0.03, the bumps gentle).
  int up = 0, valid = 0;
  for (std::size_t i = 0; i < map.size(); ++i) {
    if (!map.normalValid()[i]) continue;
    ++valid;
    if (map.normals()(2, static_cast<Eigen::Index>(i)) > 0.97) ++up;
  }
  EXPECT_GT(valid, static_cast<int>(map.size() * 9 / 10));
  EXPECT_GT(up, valid * 95 / 100);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-16.0, 16.0);
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector3d q(u(rng), u(rng), 0.1 * u(rng));
    std::size_t idx = 0;
    double d2 = 0;
    ASSERT_TRUE(map.nearest(q, idx, d2));
    const double brute = (map.points().colwise() - q).colwise().squaredNorm().minCoeff();
    EXPECT_NEAR(d2, brute, 1e-12);
    const auto nn = map.knn(q, 5);
    ASSERT_EQ(nn.size(), 5u);
    EXPECT_EQ(nn[0], idx);
    for (std::size_t r : map.radius(q, 0.5)) EXPECT_LE((map.points().col(static_cast<Eigen::Index>(r)) - q).norm(), 0.5);
  }
  // Moving the map keeps its index valid.
  VoxelMap moved = VoxelMap::build(scene);
  VoxelMap other = std::move(moved);
  std::size_t idx = 0;
  double d2 = 0;
  EXPECT_TRUE(other.nearest(Eigen::Vector3d(1, 1, 0), idx, d2));
  EXPECT_LT(d2, 0.05);
}

TEST(VoxelMap, BadInputNamesTheProblem) {
  EXPECT_THROW(VoxelMap::build(Eigen::Matrix3Xd(3, 0)), InvalidArgument);
  Eigen::Matrix3Xd bad = Eigen::Matrix3Xd::Zero(3, 4);
  bad(0, 2) = std::nan("");
  try {
    VoxelMap::build(bad);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("non-finite"), std::string::npos);
  }
  VoxelMapConfig c;
  c.voxel_size_m = -1.0;
  try {
    c.validate();
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("voxel_size_m"), std::string::npos);
  }
}

TEST(RobustKernel, WeightsAndNames) {
  for (const char* name : {"none", "huber", "cauchy", "geman_mcclure"}) {
    const RobustKernel k = parseRobustKernel(name);
    EXPECT_STREQ(robustKernelName(k), name);
    EXPECT_NEAR(robustWeight(k, 0.0, 0.1), 1.0, 1e-12);
  }
  EXPECT_NEAR(robustWeight(RobustKernel::Huber, 0.4, 0.1), 0.25, 1e-12);
  EXPECT_NEAR(robustWeight(RobustKernel::Cauchy, 0.1, 0.1), 0.5, 1e-12);
  EXPECT_NEAR(robustWeight(RobustKernel::GemanMcClure, 0.1, 0.1), 0.25, 1e-12);
  EXPECT_LT(robustWeight(RobustKernel::GemanMcClure, 1.0, 0.1), robustWeight(RobustKernel::Cauchy, 1.0, 0.1));
  EXPECT_THROW(parseRobustKernel("tukey"), InvalidArgument);
}

TEST(PointToPlaneIcp, RecoversAKnownTransformWithEveryKernel) {
  const VoxelMap map = VoxelMap::build(forestScene(1));
  // The "scan": a different sampling of the same scene, in a sensor frame displaced by truth.
  const Pose3 truth = Pose3::fromRpy({1.2, -0.8, 0.3}, 0.02, -0.015, 0.12);
  const Eigen::Matrix3Xd scan_world = voxelDownsample(forestScene(2), 0.3);
  const Eigen::Matrix3Xd scan = transformPoints(truth.inverse(), scan_world);
  for (const char* kernel : {"none", "huber", "cauchy", "geman_mcclure"}) {
    IcpConfig cfg;
    cfg.robust_kernel = kernel;
    cfg.max_iterations = 60;
    cfg.max_correspondence_distance_m = 2.0;
    cfg.max_pose_jump_m = 3.0;  // the truth is 1.5 m from the guess
    const IcpResult r = PointToPlaneIcp(cfg).align(map, scan, Pose3());
    EXPECT_EQ(r.status, IcpStatus::Ok) << kernel << ": " << icpStatusName(r.status);
    EXPECT_LT((r.pose.translation - truth.translation).norm(), 0.02) << kernel;
    EXPECT_LT(rotationAngle(r.pose, truth), 0.003) << kernel;
    EXPECT_GT(r.inlier_ratio, 0.9) << kernel;
    EXPECT_LT(r.rmse_m, 0.05) << kernel;
    EXPECT_GT(r.translation_eigenvalues(0), 0.01) << kernel;
    // Covariance: symmetric positive definite, centimetre-level standard deviations.
    const Eigen::SelfAdjointEigenSolver<Matrix6d> es(r.covariance);
    EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
    EXPECT_LT(std::sqrt(r.covariance(0, 0)), 0.01);
  }
}

TEST(PointToPlaneIcp, FlatGroundIsDegenerateNotSuccess) {
  const VoxelMap map = VoxelMap::build(forestScene(1, true));
  const Eigen::Matrix3Xd scan = voxelDownsample(forestScene(2, true), 0.3);
  const Pose3 guess = Pose3::fromRpy({0.3, 0.2, 0.05}, 0, 0, 0.02);
  const IcpResult r = PointToPlaneIcp().align(map, scan, guess);
  EXPECT_TRUE(r.health.degenerate);
  EXPECT_EQ(r.status, IcpStatus::Degenerate);
  EXPECT_FALSE(r.ok());
  // The weakest direction is horizontal (sliding on the ground), z is well fixed.
  EXPECT_LT(std::abs(r.weakest_direction.z()), 0.3);
  EXPECT_LT(r.translation_eigenvalues(0), 0.01);
  EXPECT_GT(r.translation_eigenvalues(2), 0.5);
}

TEST(PointToPlaneIcp, NoOverlapAndJumpsAreReported) {
  const VoxelMap map = VoxelMap::build(forestScene(1));
  const Eigen::Matrix3Xd scan = voxelDownsample(forestScene(2), 0.3);
  // Scan placed 100 m away: nothing corresponds.
  const IcpResult far = PointToPlaneIcp().align(map, scan, Pose3::fromRpy({100, 0, 0}, 0, 0, 0));
  EXPECT_EQ(far.status, IcpStatus::TooFewCorrespondences);
  EXPECT_FALSE(far.ok());
  // Only the part of the scan inside the map overlaps (shifted 20 m): low overlap.
  const IcpResult half = PointToPlaneIcp().align(map, scan, Pose3::fromRpy({20, 0, 0}, 0, 0, 0));
  EXPECT_TRUE(half.health.low_overlap);
  EXPECT_FALSE(half.ok());
  // A correct alignment that moves further from the guess than allowed is a PoseJump.
  IcpConfig cfg;
  cfg.max_pose_jump_m = 0.1;
  cfg.max_correspondence_distance_m = 2.0;
  const IcpResult jump = PointToPlaneIcp(cfg).align(map, scan, Pose3::fromRpy({0.5, 0, 0}, 0, 0, 0));
  EXPECT_TRUE(jump.health.pose_jump);
  EXPECT_EQ(jump.status, IcpStatus::PoseJump);
  EXPECT_NEAR(jump.jump_m, 0.5, 0.05);
  // Empty input.
  EXPECT_EQ(PointToPlaneIcp().align(map, Eigen::Matrix3Xd(3, 0), Pose3()).status, IcpStatus::InvalidInput);
}

TEST(PointToPlaneIcp, IterationCapWithoutConvergenceIsNotOk) {
  const VoxelMap map = VoxelMap::build(forestScene(1));
  const Eigen::Matrix3Xd scan = voxelDownsample(forestScene(2), 0.3);
  IcpConfig cfg;
  cfg.max_iterations = 1;
  cfg.max_correspondence_distance_m = 2.0;
  const IcpResult r = PointToPlaneIcp(cfg).align(map, scan, Pose3::fromRpy({0.6, -0.4, 0}, 0, 0, 0.1));
  EXPECT_EQ(r.iterations, 1);
  EXPECT_FALSE(r.health.converged);
  EXPECT_FALSE(r.ok());
}

TEST(IcpConfig, ValidateNamesTheField) {
  IcpConfig c;
  c.robust_kernel = "tukey";
  EXPECT_THROW(c.validate(), InvalidArgument);
  c = IcpConfig();
  c.min_inlier_ratio = 1.5;
  try {
    c.validate();
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("min_inlier_ratio"), std::string::npos);
  }
  const IcpConfig back = configFromYaml<IcpConfig>(configToYaml(IcpConfig()));
  EXPECT_EQ(back.robust_kernel, "cauchy");
  EXPECT_THROW(configFromYaml<IcpConfig>("max_iteration: 3\n"), InvalidArgument);
}
