#include <gtest/gtest.h>

#include "sylva/core/error.hpp"
#include "sylva/perception/tree_detector.hpp"
#include "synthetic_forest.hpp"

using namespace sylva;
using namespace sylva::perception;
using namespace sylva::perception::test;

namespace {
const TreeDetection* nearest(const DetectionResult& r, const Eigen::Vector2d& xy, double tol) {
  const TreeDetection* best = nullptr;
  double bd = tol;
  for (const auto& t : r.trees) {
    double d = (t.position.head<2>() - xy).norm();
    if (d < bd) {
      bd = d;
      best = &t;
    }
  }
  return best;
}
}  // namespace

TEST(TreeDetector, PaperPipelineFindsIsolatedStems) {
  SynScene s;
  s.stems = {{{1.5, 1.5}, 0.15}, {{4.5, 2.0}, 0.1}, {{3.0, 4.5}, 0.2}};
  s.slope = 0.1;
  PointCloud cloud = makeScene(s);
  TreeDetectorConfig cfg;
  cfg.use_stem_search = false;  // the paper's cluster pipeline alone
  TreeDetector det(cfg);
  DetectionResult r = det.detect(cloud, Eigen::Vector2d(4.0, 2.0));
  ASSERT_EQ(r.status, DetectionStatus::Ok);
  ASSERT_EQ(r.trees.size(), 3u);
  for (const auto& st : s.stems) {
    const TreeDetection* t = nearest(r, st.xy, 0.05);
    ASSERT_NE(t, nullptr) << st.xy.transpose();
    EXPECT_EQ(t->source, DetectionSource::Cluster);
    EXPECT_GT(t->gravity_alignment, 0.95);
    EXPECT_NEAR(t->dbh_m, 2 * st.radius, 0.015);
    EXPECT_NEAR(t->position.z(), s.slope * st.xy.x(), 0.1);
    EXPECT_GT(t->height_m, 7.0);
  }
  ASSERT_NE(r.target(), nullptr);
  EXPECT_NEAR(r.target()->position.x(), 4.5, 0.05);
}

TEST(TreeDetector, FiltersRejectWideLowAndSmallClusters) {
  SynScene s;
  s.stems = {{{3.0, 3.0}, 0.15}};
  s.bushes = 3;  // wide, low, not vertical
  s.seed = 4;
  PointCloud cloud = makeScene(s);
  TreeDetectorConfig cfg;
  cfg.use_stem_search = false;
  cfg.keep_unfitted_clusters = true;
  DetectionResult r = TreeDetector(cfg).detect(cloud);
  EXPECT_EQ(r.trees.size(), 1u);
  EXPECT_GT(r.stats.rejected_alignment + r.stats.rejected_height + r.stats.rejected_width + r.stats.rejected_size, 0u);
  cfg.min_cluster_points = 100000000;
  cfg.max_cluster_points = 100000000;
  DetectionResult none = TreeDetector(cfg).detect(cloud, Eigen::Vector2d(3, 3));
  EXPECT_EQ(none.status, DetectionStatus::NoTrees);
  EXPECT_EQ(none.target_index, -1);
}

TEST(TreeDetector, MergedClusterIsSplitByStemSearch) {
  // Two stems 0.9 m apart joined by branches and touching crowns: the paper's cluster step
  // sees one blob; the slice search finds both.
  SynScene s;
  s.stems = {{{2.5, 3.0}, 0.14, 8.0, 200, 0.0}, {{3.4, 3.0}, 0.12, 8.0, 200, 0.3}};
  s.branches = true;
  s.crowns = true;
  s.bushes = 2;
  s.seed = 9;
  PointCloud cloud = makeScene(s);
  TreeDetectorConfig paper;
  paper.use_stem_search = false;
  DetectionResult rp = TreeDetector(paper).detect(cloud);
  DetectionResult r = TreeDetector().detect(cloud);
  EXPECT_LT(rp.trees.size(), 2u);  // the failure mode of the paper's App.
  ASSERT_EQ(r.trees.size(), 2u);
  for (const auto& st : s.stems) {
    const TreeDetection* t = nearest(r, st.xy, 0.05);
    ASSERT_NE(t, nullptr);
    EXPECT_EQ(t->source, DetectionSource::Stem);
    EXPECT_NEAR(t->dbh_m, 2 * st.radius, 0.02);
  }
}

TEST(TreeDetector, GravityTransformAndFlatGround) {
  SynScene s;
  s.stems = {{{3.0, 3.0}, 0.15}};
  PointCloud cloud = makeScene(s);
  // Tilt the cloud by 10 degrees; the detector is told how to undo it.
  Eigen::Isometry3d tilt = Eigen::Isometry3d::Identity();
  tilt.linear() = Eigen::AngleAxisd(0.17, Eigen::Vector3d::UnitX()).toRotationMatrix();
  PointCloud tilted = cloud;
  for (Eigen::Index i = 0; i < tilted.xyz().rows(); ++i)
    tilted.xyz().row(i) = (tilt * Eigen::Vector3d(cloud.xyz().row(i).transpose())).transpose();
  TreeDetectorConfig cfg;
  cfg.ground_mode = "flat";
  DetectionResult r = TreeDetector(cfg).detect(tilted, std::nullopt, tilt.inverse());
  ASSERT_EQ(r.trees.size(), 1u);
  EXPECT_NEAR(r.trees[0].position.x(), 3.0, 0.03);
  EXPECT_NEAR(r.trees[0].position.y(), 3.0, 0.03);
}

TEST(TreeDetector, CropDuplicatesAndBadInput) {
  SynScene s;
  s.stems = {{{1.0, 1.0}, 0.15}, {{5.0, 5.0}, 0.15}};
  PointCloud cloud = makeScene(s);
  TreeDetectorConfig cfg;
  cfg.crop_box_xy_m = {0.0, 0.0, 3.0, 3.0};
  DetectionResult r = TreeDetector(cfg).detect(cloud, Eigen::Vector2d(5, 5));
  ASSERT_EQ(r.trees.size(), 1u);  // one stem, not one per source (cluster + stem merged)
  EXPECT_GE(r.stats.merged_duplicates, 1u);
  EXPECT_EQ(r.status, DetectionStatus::NoTargetNearExpected);
  cfg.crop_box_xy_m = {1, 2, 3};
  EXPECT_THROW(TreeDetector{cfg}, InvalidArgument);
  TreeDetectorConfig bad;
  bad.ground_mode = "plane";
  EXPECT_THROW(TreeDetector{bad}, InvalidArgument);
  PointCloud nan_cloud = cloud;
  nan_cloud.xyz()(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(TreeDetector().detect(nan_cloud), InvalidArgument);
  EXPECT_EQ(TreeDetector().detect(PointCloud()).status, DetectionStatus::EmptyInput);
  TreeDetectorConfig def;
  TreeDetectorConfig back = configFromYaml<TreeDetectorConfig>(configToYaml(def));
  EXPECT_EQ(back.min_cluster_points, 1000);
  EXPECT_DOUBLE_EQ(back.max_cluster_width_m, 2.5);
  EXPECT_DOUBLE_EQ(back.min_gravity_alignment, 0.8);
}

TEST(TreeDetector, VoxelCapKeepsOnePointPerVoxel) {
  PointMatrix p(4, 3);
  p << 0, 0, 0, 0.001, 0.001, 0.001, 0.5, 0, 0, 0.501, 0, 0;
  auto k = voxelDownsampleIndices(p, 0.1);
  ASSERT_EQ(k.size(), 2u);
  EXPECT_EQ(k[0], 0u);
  EXPECT_EQ(k[1], 2u);
}

TEST(TreeDetector, RepeatedScansFitOnAllPoints) {
  // A sweep's local map holds the same bark many times (dozens of revolutions), each with
  // its own range noise (1.5 cm, a VLP-16) along the ray. The density cap keeps the first
  // point per 2 cm voxel, which flattens the noise into a uniform shell; fitting on all band
  // points keeps the Gaussian: a few millimetres of DBH error on one-sided (170 deg) arcs.
  const double pi = 3.14159265358979323846;
  struct S { Eigen::Vector2d xy; double r; double view; };
  std::vector<S> stems;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ur(0.10, 0.25), uv(-3.0, 3.0);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) stems.push_back({{1.5 + 3.0 * i, 1.5 + 3.0 * j}, ur(rng), uv(rng)});
  std::normal_distribution<double> noise(0.0, 0.015);
  std::vector<Eigen::Vector3d> pts;
  for (double x = 0; x <= 9.0; x += 0.05)
    for (double y = 0; y <= 9.0; y += 0.05) pts.emplace_back(x, y, 0.0);
  for (int pass = 0; pass < 10; ++pass)
    for (const auto& st : stems) {
      const Eigen::Vector2d sensor = st.xy + 4.5 * Eigen::Vector2d(std::cos(st.view), std::sin(st.view));
      for (double z = 0.0; z <= 3.2; z += 0.025)
        for (double phi = -85.0; phi <= 85.0; phi += 100.0 * 0.02 / (st.r * pi)) {
          const double a = st.view + phi * pi / 180.0;
          const Eigen::Vector2d q = st.xy + st.r * Eigen::Vector2d(std::cos(a), std::sin(a));
          const Eigen::Vector2d p = q + noise(rng) * (q - sensor).normalized();
          pts.emplace_back(p.x(), p.y(), z);
        }
    }
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  const PointCloud cloud(std::move(m));
  auto dbhErrors = [&](bool all_points) {
    TreeDetectorConfig cfg;
    cfg.fit_on_all_points = all_points;
    const DetectionResult r = TreeDetector(cfg).detect(cloud);
    std::vector<double> err;
    for (const auto& st : stems) {
      const TreeDetection* d = nearest(r, st.xy, 0.1);
      EXPECT_NE(d, nullptr) << "stem at " << st.xy.transpose() << (all_points ? " (all points)" : " (capped)");
      if (d && std::isfinite(d->dbh_m)) err.push_back(d->dbh_m - 2.0 * st.r);
      else err.push_back(1.0);
    }
    return err;
  };
  auto rms = [](const std::vector<double>& e) {
    double s = 0;
    for (double x : e) s += x * x;
    return std::sqrt(s / static_cast<double>(e.size()));
  };
  const auto all = dbhErrors(true), capped = dbhErrors(false);
  EXPECT_LT(rms(all), 0.006);
  EXPECT_LT(rms(all), 0.8 * rms(capped)) << "all points " << rms(all) << " m, capped " << rms(capped) << " m";
}

TEST(TreeDetector, LeaningStemsGiveTheSectionPerpendicularToTheAxis) {
  // A horizontal slice of a stem leaning by a is an ellipse 1 / cos(a) long along the lean
  // (+3.5 % at 15 deg); the fits take the section perpendicular to the axis, as a calliper.
  UniformStandOptions o;
  o.size_m = 8.0;
  o.points_per_m2 = 600.0;
  o.slope = 0.2;
  o.crown_base_m = 9.0;
  std::vector<UniformStand::Stem> stems = {{{2.5, 2.5}, 0.40, 15.0, 0.3}, {{5.5, 5.0}, 0.25, 10.0, 2.0}};
  const UniformStand st = sampleUniformStand(stems, o);
  const DetectionResult r = TreeDetector().detect(st.cloud);
  const StandScore s = scoreStand(r.trees, st);
  EXPECT_EQ(s.tp, 2);
  EXPECT_EQ(s.fp, 0);
  EXPECT_LT(s.dbh_rmse_m, 0.006);
  for (const auto& t : st.stems) {
    const TreeDetection* d = nullptr;
    for (const auto& x : r.trees)
      if ((x.breast_height_xy - t.breastHeight()).norm() < 0.05) d = &x;
    ASSERT_NE(d, nullptr) << t.base.transpose();
    EXPECT_NEAR(std::acos(d->gravity_alignment) *
                    180.0 / 3.14159265358979323846,
                t.lean_deg, 1.5);
  }
}

TEST(TreeDetector, StumpsAndSnagsEndingNearBreastHeightAreNoStems) {
  // Two trees and three objects with bark up to 0.6, 1.5 and 1.7 m and nothing above (a
  // stump, snags broken off near breast height), densely and sparsely sampled: the trees are
  // found, the short objects are not; without the top test the snags are taken for stems.
  for (double spacing : {0.02, 0.07}) {
    SynScene s;
    s.stems = {{{1.5, 1.5}, 0.12}, {{4.5, 4.5}, 0.09}};
    s.stems.push_back({{4.5, 1.5}, 0.15, 0.6});
    s.stems.push_back({{1.5, 4.5}, 0.10, 1.5});
    s.stems.push_back({{3.0, 3.0}, 0.12, 1.7});
    s.spacing_m = spacing;
    s.slope = 0.15;
    const PointCloud cloud = makeScene(s);
    const DetectionResult r = TreeDetector().detect(cloud);
    SCOPED_TRACE("bark sampling step " + std::to_string(spacing) + " m");
    EXPECT_EQ(r.trees.size(), 2u);
    EXPECT_NE(nearest(r, s.stems[0].xy, 0.05), nullptr);
    EXPECT_NE(nearest(r, s.stems[1].xy, 0.05), nullptr);
    EXPECT_GE(r.stats.rejected_short_stems, 2u);

    TreeDetectorConfig no_top;
    no_top.stem_min_top_height_m = 0.0;
    const DetectionResult all = TreeDetector(no_top).detect(cloud);
    EXPECT_NE(nearest(all, s.stems[3].xy, 0.05), nullptr);
    EXPECT_NE(nearest(all, s.stems[4].xy, 0.05), nullptr);
  }
  TreeDetectorConfig bad;
  bad.stem_min_top_height_m = bad.stem_max_height_m + 0.1;
  EXPECT_THROW(TreeDetector{bad}, InvalidArgument);
}

TEST(TreeDetector, StemsFadingOutOfViewOrEndingInTheirCrownAreNoSnags) {
  // Two live trees whose tops show no crown around their last bark, as a ground scanner sees
  // them, and a snag broken off at 5 m in the open. The first tree's bark thins out from 5 m
  // to 11 m and nothing above it is sampled (its crown is beyond the scanner's vertical field
  // of view); the second is seen densely to 8 m and its crown starts 0.5 m over that. Both
  // were marked snags while the mark only asked for no branches around the last bark; the
  // snag, densely seen to its end with nothing over it, still is one.
  SynScene snag;
  snag.extent = Eigen::Vector2d(9.0, 6.0);
  snag.slope = 0.1;
  snag.stems = {{{7.0, 4.5}, 0.12, 5.0}};
  const PointCloud base = makeScene(snag);
  std::vector<Eigen::Vector3d> pts;
  for (Eigen::Index i = 0; i < base.xyz().rows(); ++i) pts.emplace_back(base.xyz().row(i).transpose());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double pi = 3.14159265358979323846;
  // Bark sampled about once per 0.1 m voxel (0.08 m steps), as a mobile scan sees a stem's
  // upper metres, so that the voxels show the fading.
  auto bark = [&](const Eigen::Vector2d& xy, double radius, double top, auto keep) {
    const double z0 = groundZ(snag, xy.x());
    for (double z = 0.0; z <= top; z += 0.08)
      for (double a = 0.0; a < 2 * pi; a += 0.08 / radius)
        if (u(rng) < keep(z)) pts.emplace_back(xy.x() + radius * std::cos(a), xy.y() + radius * std::sin(a), z0 + z);
  };
  const Eigen::Vector2d faded(2.0, 2.0), crowned(4.5, 4.0);
  bark(faded, 0.12, 11.0, [](double z) { return z < 5.0 ? 1.0 : 1.0 - 0.9 * (z - 5.0) / 6.0; });
  bark(crowned, 0.15, 8.0, [](double) { return 1.0; });
  for (int k = 0; k < 20000; ++k) {  // the second tree's crown: an ellipsoid from 8.5 to 12.5 m
    const Eigen::Vector3d d(2 * u(rng) - 1, 2 * u(rng) - 1, 2 * u(rng) - 1);
    if (d.norm() > 1 || 2.0 * d.head<2>().norm() < 0.4) continue;  // foliage, not its stem's bark
    pts.emplace_back(crowned.x() + 2.0 * d.x(), crowned.y() + 2.0 * d.y(), groundZ(snag, crowned.x()) + 10.5 + 2.0 * d.z());
  }
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  const PointCloud cloud(std::move(m));
  const DetectionResult r = TreeDetector().detect(cloud);
  ASSERT_EQ(r.trees.size(), 3u);
  const TreeDetection* f = nearest(r, faded, 0.05);
  const TreeDetection* c = nearest(r, crowned, 0.05);
  const TreeDetection* s = nearest(r, snag.stems[0].xy, 0.05);
  ASSERT_TRUE(f && c && s);
  EXPECT_FALSE(f->snag);
  EXPECT_GT(f->stem_top_m, 9.0);
  EXPECT_FALSE(c->snag);
  EXPECT_NEAR(c->stem_top_m, 8.0, 0.1);
  EXPECT_TRUE(s->snag);
  EXPECT_NEAR(s->stem_top_m, 5.0, 0.1);
  // Without the seen-to-top test the fading stem is taken for a snag.
  TreeDetectorConfig blind;
  blind.snag_seen_to_top_fraction = 0.0;
  const DetectionResult rb = TreeDetector(blind).detect(cloud);
  const TreeDetection* fb = nearest(rb, faded, 0.05);
  ASSERT_NE(fb, nullptr);
  EXPECT_TRUE(fb->snag);
  TreeDetectorConfig bad;
  bad.snag_seen_to_top_fraction = -0.1;
  EXPECT_THROW(TreeDetector{bad}, InvalidArgument);
}

TEST(TreeDetector, SnagsAreStemsWithTheirBrokenTopAsHeight) {
  // Two live trees with crowns (one whose bark is hidden above 7 m inside its crown) and two
  // snags, bare stems broken off at 3.5 m in the open and at 4.5 m under the first tree's
  // crown (which starts 2.5 m above that top): every one is a stem with its DBH; the snags are
  // marked, their height is their top (not the crown above the second), the trees keep their
  // crowns' height.
  SynScene trees;
  trees.extent = Eigen::Vector2d(10.0, 6.0);
  trees.crowns = true;
  trees.stems = {{{2.0, 3.0}, 0.15, 12.0}, {{8.0, 1.5}, 0.12, 7.0}};
  trees.slope = 0.1;
  SynScene snags = trees;
  snags.crowns = false;
  snags.seed = 2;
  snags.stems = {{{5.5, 4.5}, 0.13, 3.5}, {{3.2, 3.6}, 0.11, 4.5}};
  const PointCloud a = makeScene(trees), b = makeScene(snags);
  PointMatrix m(a.xyz().rows() + b.xyz().rows(), 3);
  m << a.xyz(), b.xyz();
  const DetectionResult r = TreeDetector().detect(PointCloud(std::move(m)));
  ASSERT_EQ(r.trees.size(), 4u);
  for (const auto& st : trees.stems) {
    const TreeDetection* t = nearest(r, st.xy, 0.05);
    ASSERT_NE(t, nullptr) << st.xy.transpose();
    EXPECT_FALSE(t->snag) << st.xy.transpose();
    EXPECT_GT(t->height_m, st.height) << st.xy.transpose();
    EXPECT_GT(t->stem_top_m, st.height - 0.5) << st.xy.transpose();
  }
  for (const auto& st : snags.stems) {
    const TreeDetection* t = nearest(r, st.xy, 0.05);
    ASSERT_NE(t, nullptr) << st.xy.transpose();
    EXPECT_TRUE(t->snag) << st.xy.transpose();
    EXPECT_NEAR(t->dbh_m, 2 * st.radius, 0.015);
    EXPECT_NEAR(t->stem_top_m, st.height, 0.1) << st.xy.transpose();
    EXPECT_DOUBLE_EQ(t->height_m, t->stem_top_m);
  }
  TreeDetectorConfig bad;
  bad.crown_reach_m = bad.stem_point_margin_m;
  EXPECT_THROW(TreeDetector{bad}, InvalidArgument);
  bad = TreeDetectorConfig{};
  bad.stem_top_gap_m = 0.0;
  EXPECT_THROW(TreeDetector{bad}, InvalidArgument);
}
