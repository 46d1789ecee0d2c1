// Relocalizer: recovers from a 5 m / 90 deg initial error; refuses a scan from elsewhere.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "localization/localization_test_world.hpp"
#include "sylva/core/error.hpp"
#include "sylva/localization/deskew.hpp"
#include "sylva/localization/relocalizer.hpp"

using namespace sylva;
using namespace sylva::localization;

TEST(Relocalizer, RecoversFromFiveMetresAndNinetyDegrees) {
  const auto& stand = loctest::testStand();
  const auto& d = stand.drive;
  const Relocalizer reloc(stand.map);
  EXPECT_GT(reloc.coarseMap().size(), 100u);
  EXPECT_LT(reloc.coarseMap().size(), stand.map->size());
  int ok = 0;
  for (std::size_t k : {2u, 6u, 10u}) {
    // The simulator's pose reaches ground_truth_end at the last column's timestamp.
    const double t_end = *std::max_element(d.scans[k].timestamp.begin(), d.scans[k].timestamp.end());
    const PointCloud scan = deskewScan(d.scans[k], SensorMotion(d.ground_truth[k], d.time_s[k], d.ground_truth_end[k], t_end), d.time_s[k]);
    const double dir = 0.7 * static_cast<double>(k);
    Pose3 guess = d.ground_truth[k];
    guess.translation += Eigen::Vector3d(5.0 * std::cos(dir), 5.0 * std::sin(dir), 0.0);
    guess.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())) * guess.rotation;
    const RelocalizationResult r = reloc.relocalize(scan, guess);
    const double e = (r.pose.translation - d.ground_truth[k].translation).norm();
    std::printf("reloc scan %zu: %s err %.3f inliers %.2f structure %.3f runner-up %.2f %.0f ms\n", k,
                relocalizationStatusName(r.status), e, r.icp.inlier_ratio, r.structure_ratio, r.runner_up_inlier_ratio, r.time_ms);
    EXPECT_EQ(r.status, RelocalizationStatus::Ok) << "scan " << k << " error " << e;
    EXPECT_LT(e, 0.15) << "scan " << k;
    EXPECT_LT(rotationAngle(r.pose, d.ground_truth[k]), 0.02) << "scan " << k;
    EXPECT_GT(r.candidates_scored, 1000);
    ok += r.ok() ? 1 : 0;
  }
  EXPECT_EQ(ok, 3);
}

TEST(Relocalizer, ScanFromAnotherStandIsNotOk) {
  const auto& stand = loctest::testStand();
  sim::ForestConfig fc = loctest::testForestConfig();
  fc.seed = 99;
  fc.layout = "uniform";
  const sim::ForestWorld other = sim::ForestWorld::generate(fc);
  sim::ScanSequenceConfig sc;
  sc.platform = "machine";
  sc.max_length_m = 1.0;
  sc.seed = 8;
  const sim::ScanSequence d = sim::simulateScanSequence(other, sc);
  ASSERT_FALSE(d.scans.empty());
  const Relocalizer reloc(stand.map);
  const RelocalizationResult r = reloc.relocalize(d.scans[0], d.ground_truth[0]);
  std::printf("other stand: %s inliers %.2f structure %.3f\n", relocalizationStatusName(r.status), r.icp.inlier_ratio,
              r.structure_ratio);
  EXPECT_NE(r.status, RelocalizationStatus::Ok) << "inlier ratio " << r.icp.inlier_ratio;
}

TEST(Relocalizer, BadConfig) {
  RelocalizerConfig c;
  c.fine_candidates = 20;
  try {
    c.validate();
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("fine_candidates"), std::string::npos);
  }
  EXPECT_THROW(Relocalizer(nullptr), InvalidArgument);
}
