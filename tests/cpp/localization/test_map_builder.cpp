// Map builder: loop closures between lanes of a simulated walk, optimised trajectory and
// map against the ground truth, the scans-directory pipeline, config validation.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "map_building_fixture.hpp"
#include "sylva/core/error.hpp"
#include "sylva/localization/map_builder.hpp"
#include "sylva/localization/scan_directory.hpp"

using namespace sylva;
using namespace sylva::localization;
namespace fs = std::filesystem;

TEST(MapBuilder, LoopClosuresOnAWalkAndAnAccurateMap) {
  const sim::ForestWorld world = sim::ForestWorld::generate(test::smallMappingStand());
  sim::ScanSequenceConfig sc = test::smallMappingSequence(44.0);  // three lanes, 6 m apart
  const sim::ScanSequence seq = sim::simulateScanSequence(world, sc);
  MapBuilderConfig cfg;
  cfg.loop_min_travel_m = 12.0;
  cfg.loop_stride = 3;
  MapBuilder builder(cfg);
  for (std::size_t k = 0; k < seq.scans.size(); ++k) builder.addScan(seq.scans[k], seq.time_s[k], seq.odometry[k]);
  const MapBuildReport r = builder.optimize();
  EXPECT_EQ(r.scans, seq.scans.size());
  EXPECT_GT(r.loop_candidates, 0u);
  EXPECT_GE(r.loops_accepted, 2u);
  for (const LoopClosure& lc : r.loops) {
    EXPECT_LT(lc.from, lc.to);
    EXPECT_LE(lc.rmse_m, cfg.loop_max_rmse_m);
    // An accepted closure agrees with the truth.
    const Pose3 truth = seq.ground_truth[lc.from].inverse() * seq.ground_truth[lc.to];
    if (lc.kept) {
      EXPECT_LT((truth.translation - lc.measurement.translation).norm(), 0.3);
    }
  }
  EXPECT_TRUE(r.graph.converged) << r.graph.message;
  const double ate_odo = absoluteTrajectoryError(builder.odometryPoses(), seq.ground_truth, false);
  const double ate_opt = absoluteTrajectoryError(builder.poses(), seq.ground_truth, false);
  // This coarse sensor (32 x 256) drifts ~0.15 m over 44 m; the loops and gravity priors
  // must remove a good part of it (the full OS-1 figures are in docs/benchmarks.md).
  EXPECT_LT(ate_opt, 0.1) << "odometry " << ate_odo;
  EXPECT_LT(ate_opt, 0.75 * ate_odo);
  // The map: ground points where the terrain is (world frame, because the first pose is the prior's).
  const PointCloud map = builder.buildMap();
  ASSERT_GT(map.size(), 10000u);
  int ground = 0, near = 0;
  for (std::size_t i = 0; i < map.size(); i += 5) {
    const Eigen::Vector3d p = map.point(i);
    if (p.x() < 2 || p.y() < 2 || p.x() > 18 || p.y() > 18) continue;
    const double dz = p.z() - world.terrainHeight(p.x(), p.y());
    if (std::abs(dz) < 0.3) {
      ++ground;
      if (std::abs(dz) < 0.08) ++near;
    }
  }
  ASSERT_GT(ground, 500);
  EXPECT_GT(near, ground * 8 / 10);
}

// Loop closures between lanes from exactly deskewed scans (the simulator's world-frame rays
// moved into each scan's start frame): what remains is the registration's own error. A
// lane's scan seen against the other lane's submap meets stems from their other side; the
// refinement with a steep kernel keeps those points from biasing the loop (4-9 cm without it).
TEST(MapBuilder, LoopClosuresBetweenLanesAreUnbiased) {
  const sim::ForestWorld world = sim::ForestWorld::generate(test::smallMappingStand());
  sim::ScanSequenceConfig sc = test::smallMappingSequence(44.0);
  sc.world_frame = true;
  const sim::ScanSequence seq = sim::simulateScanSequence(world, sc);
  MapBuilderConfig cfg;
  cfg.odometry.deskew = false;  // the scans are exact already
  cfg.loop_min_travel_m = 12.0;
  MapBuilder builder(cfg);
  for (std::size_t k = 0; k < seq.scans.size(); ++k) {
    PointCloud scan = seq.scans[k];
    const Eigen::Isometry3d to_sensor = seq.ground_truth[k].isometry().inverse();
    for (std::size_t i = 0; i < scan.size(); ++i)
      scan.xyz().row(static_cast<Eigen::Index>(i)) = (to_sensor * scan.point(i)).transpose();
    builder.addScan(scan, seq.time_s[k], seq.odometry[k]);
  }
  const MapBuildReport r = builder.optimize();
  ASSERT_GE(r.loops.size(), 4u);
  double sum2 = 0.0;
  for (const LoopClosure& lc : r.loops) {
    const Pose3 truth = seq.ground_truth[lc.from].inverse() * seq.ground_truth[lc.to];
    const double e = (truth.translation - lc.measurement.translation).norm();
    EXPECT_LT(e, 0.05) << "loop " << lc.from << " -> " << lc.to;
    sum2 += e * e;
  }
  EXPECT_LT(std::sqrt(sum2 / static_cast<double>(r.loops.size())), 0.035);
}

TEST(MapBuilder, DirectoryPipelineAndNoLoopMode) {
  const sim::ForestWorld world = sim::ForestWorld::generate(test::smallMappingStand());
  const sim::ScanSequence seq = sim::simulateScanSequence(world, test::smallMappingSequence(6.0));
  const fs::path dir = fs::temp_directory_path() / "sylva_map_builder_dir_test";
  fs::remove_all(dir);
  writeScanDirectory(dir.string(), seq.scans, seq.time_s, seq.ground_truth, seq.odometry);
  MapBuilderConfig cfg;
  cfg.loop_closure = false;
  cfg.gravity_sigma_rad = 0.0;  // no graph at all: the map is the odometry's
  cfg.anchor_first_scan = false;
  std::vector<std::string> stages;
  const MapBuildOutput out = buildMapFromDirectory(ScanDirectory::open(dir.string()), cfg, true,
                                                   [&](const std::string& s, double) { stages.push_back(s); });
  ASSERT_EQ(out.poses.size(), seq.scans.size());
  EXPECT_EQ(out.report.loop_candidates, 0u);
  EXPECT_GT(out.map.size(), 1000u);
  EXPECT_FALSE(stages.empty());
  EXPECT_EQ(out.times[2], seq.time_s[2]);
  EXPECT_LT(absoluteTrajectoryError(out.poses, seq.ground_truth, false), 0.06);
  // Without loops, the optimised poses are the odometry's.
  for (std::size_t i = 0; i < out.poses.size(); ++i)
    EXPECT_LT((out.poses[i].translation - out.odometry_poses[i].translation).norm(), 1e-9);
  // With the first scan re-anchored, the poses after it are the odometry's moved rigidly:
  // the first scan stays, every later relative pose is the odometry's.
  cfg.anchor_first_scan = true;
  const MapBuildOutput anchored = buildMapFromDirectory(ScanDirectory::open(dir.string()), cfg, true);
  ASSERT_TRUE(anchored.report.first_scan_anchored);
  EXPECT_GT(anchored.report.first_scan_correction_m, 1e-4);
  EXPECT_LT(anchored.report.first_scan_correction_m, 0.2);
  EXPECT_LT((anchored.poses[0].translation - out.odometry_poses[0].translation).norm(), 1e-12);
  for (std::size_t i = 2; i < anchored.poses.size(); ++i) {
    const Pose3 a = anchored.poses[i - 1].inverse() * anchored.poses[i];
    const Pose3 o = out.odometry_poses[i - 1].inverse() * out.odometry_poses[i];
    EXPECT_LT((a.translation - o.translation).norm(), 1e-9) << i;
    EXPECT_LT(rotationAngle(a, o), 1e-9) << i;
  }
  EXPECT_LT(absoluteTrajectoryError(anchored.poses, seq.ground_truth, false), 0.06);
  fs::remove_all(dir);
}

TEST(MapBuilder, ConfigValidationNamesTheField) {
  MapBuilderConfig c;
  c.loop_search_radius_m = -1.0;
  try {
    c.validate();
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("loop_search_radius_m"), std::string::npos);
  }
  c = MapBuilderConfig();
  c.loop_rounds = 0;
  EXPECT_THROW(MapBuilder{c}, InvalidArgument);
  MapBuilder empty;
  EXPECT_THROW(empty.buildMap(), InvalidArgument);
  EXPECT_EQ(empty.optimize().scans, 0u);
}

// The rigid alignment behind the aligned ATE recovers a known transform and names bad input.
TEST(TrajectoryAlignment, RecoversARigidTransformAndRejectsBadInput) {
  std::vector<Pose3> truth, estimate;
  const Pose3 moved = Pose3::fromRpy(Eigen::Vector3d(1.5, -0.7, 0.2), 0.02, -0.01, 0.6);
  for (int i = 0; i < 20; ++i) {
    const Pose3 p = Pose3::fromRpy(Eigen::Vector3d(0.5 * i, std::sin(0.3 * i), 0.05 * i), 0.0, 0.0, 0.1 * i);
    truth.push_back(p);
    estimate.push_back(moved.inverse() * p);  // the estimate lives in a frame moved by `moved`
  }
  const Pose3 a = trajectoryAlignment(estimate, truth);
  EXPECT_LT((a.translation - moved.translation).norm(), 1e-9);
  EXPECT_LT(a.rotation.angularDistance(moved.rotation), 1e-9);
  EXPECT_LT(absoluteTrajectoryError(estimate, truth, true), 1e-9);
  EXPECT_GT(absoluteTrajectoryError(estimate, truth, false), 0.5);
  EXPECT_THROW(trajectoryAlignment({truth[0], truth[1]}, {truth[0], truth[1]}), InvalidArgument);
  EXPECT_THROW(trajectoryAlignment(estimate, {truth[0], truth[1], truth[2]}), InvalidArgument);
}
