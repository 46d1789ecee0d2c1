// Ray casting, LiDAR scans and the handheld walk.
#include <gtest/gtest.h>

#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/sim/handheld_walk.hpp"
#include "sylva/sim/lidar.hpp"

using namespace sylva;
using namespace sylva::sim;

namespace {
// A flat, empty stand: only the ground plane z = 0.
ForestConfig flatEmpty() {
  ForestConfig c;
  c.size_x_m = c.size_y_m = 20.0;
  c.density_trees_per_m2 = 0.0;
  c.applyClutterLevel("none");
  c.terrain.slope_deg = 0.0;
  c.terrain.bump_amplitude_m = 0.0;
  c.terrain.roughness_amplitude_m = 0.0;
  c.terrain.ditch_count = 0;
  c.layout = "uniform";
  return c;
}
}  // namespace

TEST(Raycast, PlaneExact) {
  const ForestWorld w = ForestWorld::generate(flatEmpty());
  RayHit hit;
  const Eigen::Vector3d o(10.0, 10.0, 2.0);
  const Eigen::Vector3d d = Eigen::Vector3d(1.0, 0.5, -0.7).normalized();
  ASSERT_TRUE(w.raycast(o, d, 100.0, 1, hit));
  const double t_true = 2.0 / 0.7 * Eigen::Vector3d(1.0, 0.5, -0.7).norm();
  EXPECT_NEAR(hit.range_m, t_true, 1e-6);
  EXPECT_NEAR(hit.point.z(), 0.0, 1e-6);
  EXPECT_EQ(hit.surface_class, SurfaceClass::Ground);
  EXPECT_NEAR(hit.normal.z(), 1.0, 1e-9);
  // Upwards: nothing. Out of the stand: no ground.
  EXPECT_FALSE(w.raycast(o, Eigen::Vector3d(0.0, 0.6, 0.8), 100.0, 1, hit));
  EXPECT_FALSE(w.raycast(Eigen::Vector3d(10, 10, 2), Eigen::Vector3d(1, 0, -0.01).normalized(), 100.0, 1, hit));
}

TEST(Raycast, SlopedBumpyTerrainMatchesHeightFunction) {
  ForestConfig c = flatEmpty();
  c.terrain = TerrainConfig();
  c.terrain.slope_deg = 15.0;
  const ForestWorld w = ForestWorld::generate(c);
  RayHit hit;
  int hits = 0;
  for (int i = 0; i < 200; ++i) {
    const double az = 0.1 * i, el = -0.05 - 0.004 * i;
    const Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    const Eigen::Vector3d o(10.0, 10.0, w.terrainHeight(10.0, 10.0) + 1.7);
    if (!w.raycast(o, d, 60.0, 1, hit)) continue;
    ++hits;
    // The heightfield used for casting is a 5 cm bilinear sampling of the analytic function.
    EXPECT_NEAR(hit.point.z(), w.terrainHeight(hit.point.x(), hit.point.y()), 3e-3);
  }
  EXPECT_GT(hits, 150);
}

TEST(Raycast, CylinderExactAndOcclusion) {
  const ForestWorld w = ForestWorld::generate(flatEmpty());
  // A vertical cylinder of radius 0.3 at (15, 10) as an extra primitive.
  const std::vector<Primitive> extra = {
      Primitive::cylinder({15.0, 10.0, -0.5}, {15.0, 10.0, 5.0}, 0.3, SurfaceClass::Machine, 9)};
  RayHit hit;
  ASSERT_TRUE(w.raycast({10.0, 10.0, 1.0}, {1.0, 0.0, 0.0}, 100.0, 1, hit, extra));
  EXPECT_NEAR(hit.range_m, 4.7, 1e-9);
  EXPECT_EQ(hit.object_id, 9);
  EXPECT_NEAR(hit.normal.x(), -1.0, 1e-9);
  // Off-centre ray: chord geometry.
  ASSERT_TRUE(w.raycast({10.0, 10.2, 1.0}, {1.0, 0.0, 0.0}, 100.0, 1, hit, extra));
  EXPECT_NEAR(hit.range_m, 5.0 - std::sqrt(0.09 - 0.04), 1e-9);
  // A ground point behind the cylinder is hidden: the ray towards it hits the cylinder first.
  const Eigen::Vector3d behind(18.0, 10.0, 0.0);
  const Eigen::Vector3d o(10.0, 10.0, 1.0);
  ASSERT_TRUE(w.raycast(o, (behind - o).normalized(), 100.0, 1, hit, extra));
  EXPECT_EQ(hit.surface_class, SurfaceClass::Machine);
  EXPECT_LT(hit.range_m, (behind - o).norm() - 2.0);
  // ... and seen without the cylinder.
  ASSERT_TRUE(w.raycast(o, (behind - o).normalized(), 100.0, 1, hit));
  EXPECT_EQ(hit.surface_class, SurfaceClass::Ground);
  EXPECT_NEAR((hit.point - behind).norm(), 0.0, 1e-6);
}

TEST(Raycast, PrimitiveKinds) {
  double t = 0.0;
  Eigen::Vector3d n;
  // Sphere of radius 1 at x = 5.
  const Primitive s = Primitive::sphere({5, 0, 0}, 1.0);
  ASSERT_TRUE(intersectPrimitive(s, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 0.0, 100.0, 0.5, t, n));
  EXPECT_NEAR(t, 4.0, 1e-12);
  EXPECT_NEAR(n.x(), -1.0, 1e-12);
  // Box rotated 90 deg about z, half extents (2, 0.5, 0.5): along x it is 0.5 thick.
  const Primitive b = Primitive::box({5, 0, 0}, {2.0, 0.5, 0.5},
                                     Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())));
  ASSERT_TRUE(intersectPrimitive(b, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 0.0, 100.0, 0.5, t, n));
  EXPECT_NEAR(t, 4.5, 1e-12);
  // Cone: radius 1 at z = 0 to 0 at z = 2; horizontal ray at z = 1 meets radius 0.5.
  const Primitive c = Primitive::cone({5, 0, 0}, {5, 0, 2}, 1.0, 0.0);
  ASSERT_TRUE(intersectPrimitive(c, {0, 0, 1}, Eigen::Vector3d::UnitX(), 0.0, 100.0, 0.5, t, n));
  EXPECT_NEAR(t, 4.5, 1e-12);
  // Cap: a downward ray onto a cylinder's top disc.
  const Primitive cyl = Primitive::cylinder({0, 0, 0}, {0, 0, 1}, 0.5);
  ASSERT_TRUE(intersectPrimitive(cyl, {0.2, 0, 3}, -Eigen::Vector3d::UnitZ(), 0.0, 100.0, 0.5, t, n));
  EXPECT_NEAR(t, 2.0, 1e-12);
  EXPECT_NEAR(n.z(), 1.0, 1e-12);
  // Elliptic cross-section: semi-axes 1.2 along x, 0.8 along y.
  Primitive e = Primitive::cylinder({0, 0, -1}, {0, 0, 1}, 1.0);
  e.ellipticity = 0.2;
  ASSERT_TRUE(intersectPrimitive(e, {-5, 0, 0}, Eigen::Vector3d::UnitX(), 0.0, 100.0, 0.5, t, n));
  EXPECT_NEAR(t, 5.0 - 1.2, 1e-12);
  ASSERT_TRUE(intersectPrimitive(e, {0, -5, 0}, Eigen::Vector3d::UnitY(), 0.0, 100.0, 0.5, t, n));
  EXPECT_NEAR(t, 5.0 - 0.8, 1e-12);
  // Foliage: stopping depth -log(u)/density into the volume; passes if deeper than the chord.
  Primitive f = Primitive::sphere({5, 0, 0}, 1.0);
  f.foliage_density_per_m = 1.0;
  ASSERT_TRUE(intersectPrimitive(f, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 0.0, 100.0, std::exp(-0.5), t, n));
  EXPECT_NEAR(t, 4.5, 1e-12);
  EXPECT_FALSE(intersectPrimitive(f, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 0.0, 100.0, std::exp(-2.5), t, n));
  Primitive bad = Primitive::cylinder({0, 0, 0}, {0, 0, 0}, 0.5);
  EXPECT_THROW(bad.validate("bad"), InvalidArgument);
}

TEST(Raycast, FoliageTransmissionFollowsBeerLambert) {
  // Rays through the centre of a foliage sphere (chord 2 m, density 0.5/m) are stopped with
  // probability 1 - exp(-1).
  ForestConfig c = flatEmpty();
  const ForestWorld w = ForestWorld::generate(c);
  Primitive f = Primitive::sphere({15, 10, 1}, 1.0, SurfaceClass::Bush);
  f.foliage_density_per_m = 0.5;
  int stopped = 0;
  const int n = 4000;
  RayHit hit;
  for (int i = 0; i < n; ++i) {
    if (w.raycast({10, 10, 1}, {1, 0, 0}, 100.0, static_cast<std::uint64_t>(i), hit, {f}) &&
        hit.surface_class == SurfaceClass::Bush)
      ++stopped;
  }
  const double p = 1.0 - std::exp(-1.0);
  EXPECT_NEAR(static_cast<double>(stopped) / n, p, 4.0 * std::sqrt(p * (1 - p) / n));
}

TEST(Lidar, ModelsAndValidation) {
  const LidarModel os1 = LidarModel::ousterOs1_64();
  EXPECT_EQ(os1.beams, 64);
  EXPECT_EQ(os1.raysPerScan(), 64u * 1024u);
  const LidarModel vlp = LidarModel::velodyneVlp16();
  EXPECT_EQ(vlp.beams, 16);
  LidarModel half = os1;
  half.horizontal_fov_rad = M_PI;
  EXPECT_EQ(half.raysPerScan(), 64u * 512u);
  LidarModel bad = os1;
  bad.beams = 0;
  EXPECT_THROW(bad.validate(), InvalidArgument);
  bad = os1;
  bad.max_range_m = 0.1;
  EXPECT_THROW(bad.validate(), InvalidArgument);
  bad = os1;
  bad.horizontal_fov_rad = 7.0;
  EXPECT_THROW(LidarSimulator{bad}, InvalidArgument);
}

TEST(Lidar, NoiseStatisticsOnAPlane) {
  const ForestWorld w = ForestWorld::generate(flatEmpty());
  LidarModel m = LidarModel::ousterOs1_64();
  m.horizontal_samples = 256;
  m.dropout_probability = 0.0;
  m.range_noise_sigma_m = 0.03;
  const LidarSimulator sim(m);
  const Pose3 pose = Pose3::fromRpy({10, 10, 1.5}, 0, 0, 0);
  const LidarScan scan = sim.scan(w, pose, pose, 5, {ScanFrame::Sensor, 0.0, {}});
  ASSERT_GT(scan.cloud.size(), 1000u);
  // Range error along each ray vs the exact plane intersection.
  double sum = 0, sum2 = 0;
  int n = 0;
  for (std::size_t i = 0; i < scan.cloud.size(); ++i) {
    const Eigen::Vector3d p = scan.cloud.point(i);
    const Eigen::Vector3d d = sim.rayDirection(scan.beam[i], scan.column[i]);
    ASSERT_LT(d.z(), 0.0);
    const double err = p.norm() - 1.5 / -d.z();
    sum += err;
    sum2 += err * err;
    ++n;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.003);
  EXPECT_NEAR(sd, 0.03, 0.003);
  // Only downward beams see the plane; upward ones see the empty sky.
  for (std::size_t i = 0; i < scan.cloud.size(); ++i) EXPECT_LT(scan.cloud.xyz()(static_cast<Eigen::Index>(i), 2), 0.0);
}

TEST(Lidar, DeterministicAndSeedDependent) {
  ForestConfig c;
  c.size_x_m = c.size_y_m = 20.0;
  c.seed = 3;
  const ForestWorld w = ForestWorld::generate(c);
  LidarModel m = LidarModel::velodyneVlp16();
  m.horizontal_samples = 360;
  const LidarSimulator sim(m);
  const Pose3 a = Pose3::fromRpy({10, 5, w.terrainHeight(10, 5) + 1.5}, 0, 0, 0.3);
  const Pose3 b = Pose3::fromRpy({10.5, 5, w.terrainHeight(10.5, 5) + 1.5}, 0, 0, 0.35);
  const LidarScan s1 = sim.scan(w, a, b, 42);
  const LidarScan s2 = sim.scan(w, a, b, 42);
  const LidarScan s3 = sim.scan(w, a, b, 43);
  ASSERT_EQ(s1.cloud.size(), s2.cloud.size());
  EXPECT_TRUE(s1.cloud.xyz() == s2.cloud.xyz());
  EXPECT_EQ(s1.cloud.timestamp, s2.cloud.timestamp);
  EXPECT_FALSE(s1.cloud.size() == s3.cloud.size() && s1.cloud.xyz() == s3.cloud.xyz());
  // Timestamps increase with the column over one revolution.
  ASSERT_GT(s1.cloud.size(), 100u);
  EXPECT_GE(s1.cloud.timestamp.back(), s1.cloud.timestamp.front());
  EXPECT_LT(s1.cloud.timestamp.back(), 1.0 / m.rate_hz);
  // World frame = sensor frame transformed by the per-column pose.
  ScanOptions opt;
  opt.frame = ScanFrame::World;
  const LidarScan sw = sim.scan(w, a, a, 42, opt);
  const LidarScan ss = sim.scan(w, a, a, 42);
  ASSERT_EQ(sw.cloud.size(), ss.cloud.size());
  for (std::size_t i = 0; i < sw.cloud.size(); i += 97)
    EXPECT_NEAR((a.transform(ss.cloud.point(i)) - sw.cloud.point(i)).norm(), 0.0, 1e-9);
}

TEST(Lidar, SeesTrunksWithTruthLabels) {
  ForestConfig c;
  c.size_x_m = c.size_y_m = 20.0;
  c.density_trees_per_m2 = 0.1;
  c.layout = "uniform";
  c.seed = 9;
  const ForestWorld w = ForestWorld::generate(c);
  ASSERT_FALSE(w.trees().empty());
  const LidarSimulator sim(LidarModel::ousterOs1_64());
  const Pose3 pose = Pose3::fromRpy({10, 10, w.terrainHeight(10, 10) + 1.6}, 0, 0, 0);
  ScanOptions opt;
  opt.frame = ScanFrame::World;
  const LidarScan s = sim.scan(w, pose, pose, 1, opt);
  std::size_t trunk = 0, ground = 0;
  for (std::size_t i = 0; i < s.cloud.size(); ++i) {
    if (s.surface_class[i] == static_cast<std::uint8_t>(SurfaceClass::Trunk)) {
      ++trunk;
      // A trunk return lies on that tree's stem surface (within noise and taper/lean).
      const TreeTruth& t = w.trees()[static_cast<std::size_t>(s.object_id[i])];
      const Eigen::Vector3d p = s.cloud.point(i);
      const double dxy = (p.head<2>() - t.position).norm();
      EXPECT_LT(dxy, 0.5 * t.dbh_m * 1.3 + 0.1 + std::tan(t.lean_rad) * (p.z() - t.base_z) + 0.01 * t.height_m);
    } else if (s.surface_class[i] == static_cast<std::uint8_t>(SurfaceClass::Ground)) {
      ++ground;
    }
  }
  EXPECT_GT(trunk, 100u);
  EXPECT_GT(ground, 1000u);
}

TEST(HandheldWalk, SmallStandMapIsDeterministicAndCoversTheStand) {
  ForestConfig c;
  c.size_x_m = c.size_y_m = 16.0;
  c.density_trees_per_m2 = 0.1;
  c.seed = 4;
  const ForestWorld w = ForestWorld::generate(c);
  HandheldWalkConfig hw;
  hw.lane_spacing_m = 6.0;
  hw.keyframe_spacing_m = 4.0;
  hw.lidar.horizontal_samples = 256;
  hw.voxel_size_m = 0.05;
  const MappingRun r1 = simulateHandheldWalk(w, hw);
  const MappingRun r2 = simulateHandheldWalk(w, hw);
  ASSERT_GT(r1.cloud.size(), 5000u);
  EXPECT_TRUE(r1.cloud.xyz() == r2.cloud.xyz());
  EXPECT_LT(r1.cloud.size(), r1.raw_points);
  EXPECT_EQ(r1.surface_class.size(), r1.cloud.size());
  EXPECT_EQ(r1.trajectory.size(), r1.trajectory_time_s.size());
  // The walk keeps clear of trunks.
  for (const Pose3& p : r1.trajectory)
    for (const TreeTruth& t : w.trees()) EXPECT_GT((p.translation.head<2>() - t.position).norm(), 0.5 * t.dbh_m);
  // Points cover the stand.
  Eigen::Vector3d lo, hi;
  r1.cloud.bounds(lo, hi);
  EXPECT_LT(lo.x(), 1.0);
  EXPECT_GT(hi.x(), 15.0);
  EXPECT_LT(lo.y(), 1.0);
  EXPECT_GT(hi.y(), 15.0);
  HandheldWalkConfig bad = hw;
  bad.walking_speed_mps = 0.0;
  EXPECT_THROW(simulateHandheldWalk(w, bad), InvalidArgument);
}

TEST(HandheldWalk, VoxelDownsampleKeepsOnePointPerVoxel) {
  PointMatrix m(5, 3);
  // Voxels are anchored at the cloud's minimum (0, 0, 0 here).
  m << 0.0, 0.0, 0.0, 0.02, 0.02, 0.02, 0.53, 0.53, 0.53, 0.55, 0.56, 0.57, 2.0, 0.0, 0.0;
  const std::vector<std::size_t> keep = voxelDownsampleIndices(m, 0.1);
  EXPECT_EQ(keep, (std::vector<std::size_t>{0, 2, 4}));
  EXPECT_THROW(voxelDownsampleIndices(m, 0.0), InvalidArgument);
}
