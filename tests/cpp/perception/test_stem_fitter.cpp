#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "sylva/core/error.hpp"
#include "sylva/io/point_cloud_io.hpp"
#include "sylva/perception/stem_fitter.hpp"

using namespace sylva;
using namespace sylva::perception;

namespace {
Eigen::MatrixXd arc(double cx, double cy, double r, double arc_deg, double noise, int n, unsigned seed,
                    int outliers = 0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, noise);
  std::uniform_real_distribution<double> u(0, 1);
  Eigen::MatrixXd m(n + outliers, 2);
  const double pi = 3.14159265358979323846;
  for (int i = 0; i < n; ++i) {
    double a = (u(rng) - 0.5) * arc_deg * pi / 180.0;
    double rr = r + g(rng);
    m(i, 0) = cx + rr * std::cos(a);
    m(i, 1) = cy + rr * std::sin(a);
  }
  for (int i = 0; i < outliers; ++i) {
    m(n + i, 0) = cx + (u(rng) - 0.5) * 4 * r;
    m(n + i, 1) = cy + (u(rng) - 0.5) * 4 * r;
  }
  return m;
}
}  // namespace

TEST(StemFitter, FullCircleRecoversCentreAndDiameter) {
  StemFitter f;
  CircleFit c = f.fitCircle(arc(1.0, -2.0, 0.2, 360, 0.003, 300, 1));
  ASSERT_TRUE(c.ok);
  EXPECT_NEAR(c.centre.x(), 1.0, 0.005);
  EXPECT_NEAR(c.centre.y(), -2.0, 0.005);
  EXPECT_NEAR(c.diameter_m, 0.4, 0.006);
  EXPECT_GT(c.arc_coverage, 0.95);
  EXPECT_GT(c.score, 0.5);
}

TEST(StemFitter, HalfArcWithNoiseAndOutliers) {
  StemFitter f;
  double worst = 0;
  for (unsigned seed = 1; seed <= 10; ++seed) {
    CircleFit c = f.fitCircle(arc(0.0, 0.0, 0.15, 180, 0.005, 200, seed, 60));
    ASSERT_TRUE(c.ok) << seed;
    worst = std::max(worst, std::abs(c.diameter_m - 0.30));
    // Outliers that fall in the inlier band fill some bins of the far side.
    EXPECT_GT(c.arc_coverage, 0.45);
    EXPECT_LT(c.arc_coverage, 0.8);
    EXPECT_LT(c.inlier_ratio, 0.95);  // the outliers are not inliers
  }
  EXPECT_LT(worst, 0.02);
}

TEST(StemFitter, ShortArcIsNotOkAndTooFewPoints) {
  StemFitter f;
  CircleFit c = f.fitCircle(arc(0, 0, 0.2, 40, 0.003, 100, 3));
  EXPECT_FALSE(c.ok);
  CircleFit d = f.fitCircle(arc(0, 0, 0.2, 360, 0.003, 5, 3));
  EXPECT_FALSE(d.ok);
  EXPECT_EQ(d.num_points, 5);
}

TEST(StemFitter, FitStemGivesAxisAndBreastHeight) {
  // A leaning stem: centre moves 5 cm per metre in x.
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0, 0.004);
  std::vector<Eigen::RowVector3d> rows;
  std::vector<double> h;
  for (double z = 0; z < 3.0; z += 0.02)
    for (double a = -2.0; a <= 2.0; a += 0.1) {
      double r = 0.12 + g(rng);
      rows.emplace_back(0.05 * z + r * std::cos(a), r * std::sin(a), z + 10.0);
      h.push_back(z);
    }
  PointMatrix p(static_cast<Eigen::Index>(rows.size()), 3);
  for (std::size_t i = 0; i < rows.size(); ++i) p.row(static_cast<Eigen::Index>(i)) = rows[i];
  StemFitter f;
  StemFit s = f.fitStem(p, h);
  ASSERT_TRUE(s.axis_ok);
  ASSERT_TRUE(s.breast_height.ok);
  EXPECT_NEAR(s.dbh_m(), 0.24, 0.01);
  EXPECT_NEAR(s.base_xy.x(), 0.0, 0.01);
  EXPECT_NEAR(s.lean_per_m.x(), 0.05, 0.01);
  EXPECT_NEAR(s.breast_height.centre.x(), 0.065, 0.01);
  EXPECT_TRUE(s.grasp_height.ok);
  std::vector<double> wrong(3, 0.0);
  EXPECT_THROW(f.fitStem(p, wrong), InvalidArgument);
}

namespace {
// An elliptic stem (semi-axes r(1 +- e), major axis at azimuth phi) seen from a viewer at
// `view_m` along +x, as a scanner sees it: only the side facing the viewer, range noise along
// the ray. Points every 2 cm in height from 0.3 to 3 m.
PointMatrix ellipticStemView(double r, double e, double phi, double view_m, double noise, unsigned seed,
                             std::vector<double>& heights, bool all_round = false) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, noise);
  const Eigen::Vector2d viewer(view_m, 0.0);
  const Eigen::Vector2d u(std::cos(phi), std::sin(phi)), v(-std::sin(phi), std::cos(phi));
  std::vector<Eigen::RowVector3d> rows;
  heights.clear();
  for (double z = 0.3; z < 3.0; z += 0.02)
    for (int k = 0; k < 400; ++k) {
      const double t = 2.0 * 3.14159265358979323846 * k / 400.0;
      const Eigen::Vector2d q = r * (1 + e) * std::cos(t) * u + r * (1 - e) * std::sin(t) * v;
      // Outward normal of the ellipse at q.
      const Eigen::Vector2d nrm = (std::cos(t) / (1 + e) * u + std::sin(t) / (1 - e) * v).normalized();
      const Eigen::Vector2d ray = (q - viewer).normalized();
      if (!all_round && nrm.dot(ray) >= 0) continue;  // faces away from the viewer
      const Eigen::Vector2d p = q + g(rng) * ray;
      rows.emplace_back(p.x(), p.y(), z);
      heights.push_back(z);
    }
  PointMatrix m(static_cast<Eigen::Index>(rows.size()), 3);
  for (std::size_t i = 0; i < rows.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = rows[i];
  return m;
}
}  // namespace

TEST(StemFitter, EllipticSectionRemovesTheOneSidedEllipseError) {
  // D = 0.4 m, e = 0.08: the circle of the visible half is off by up to ~1.4 D e = 4.6 cm
  // depending on the major axis direction; the shared elliptic section recovers the mean diameter.
  StemFitter f;
  double worst_circle = 0.0, worst_section = 0.0;
  for (int k = 0; k < 8; ++k) {
    const double phi = k * 3.14159265358979323846 / 8.0;
    std::vector<double> h;
    const PointMatrix p = ellipticStemView(0.2, 0.08, phi, 4.0, 0.01, 10 + static_cast<unsigned>(k), h);
    const StemFit s = f.fitStem(p, h);
    ASSERT_TRUE(s.breast_height.ok) << k;
    ASSERT_TRUE(s.breast_section.ok) << k;
    worst_circle = std::max(worst_circle, std::abs(s.breast_height.diameter_m - 0.4));
    worst_section = std::max(worst_section, std::abs(s.dbh_m() - 0.4));
    EXPECT_NEAR(s.breast_section.ellipticity, 0.08, 0.03) << k;
    EXPECT_NEAR(s.breast_section.height_m, 1.3, 1e-9);
    EXPECT_GE(s.breast_section.num_slices, 15) << k;
    EXPECT_TRUE(s.grasp_section.ok) << k;
    EXPECT_NEAR(s.graspDiameter(), 0.4, 0.02) << k;
  }
  // Measured: circle errors -4.3 ... +5.1 cm over the 8 directions, section errors within
  // +-1.2 cm (e = 0.08 is the top of the prior's range: the prior shrinks it a little).
  EXPECT_GT(worst_circle, 0.03);  // the condition the section fit is for
  EXPECT_LT(worst_section, 0.015);
  EXPECT_LT(worst_section, worst_circle / 3.0);
}

TEST(StemFitter, EllipticSectionOnARoundStemSeenAllRound) {
  StemFitter f;
  std::vector<double> h;
  const PointMatrix p = ellipticStemView(0.15, 0.0, 0.0, 4.0, 0.005, 3, h, true);
  const StemFit s = f.fitStem(p, h);
  ASSERT_TRUE(s.breast_section.ok);
  EXPECT_LT(s.breast_section.ellipticity, 0.01);
  EXPECT_NEAR(s.dbh_m(), 0.3, 0.003);
  EXPECT_NEAR(s.dbh_m(), s.breast_height.diameter_m, 0.003);
  // Disabled: the circle is the DBH.
  StemFitterConfig c;
  c.elliptic_section = false;
  const StemFit t = StemFitter(c).fitStem(p, h);
  EXPECT_FALSE(t.breast_section.ok);
  EXPECT_DOUBLE_EQ(t.dbh_m(), t.breast_height.diameter_m);
}

TEST(StemFitter, ConfigValidation) {
  StemFitterConfig c;
  c.max_radius_m = 0.01;
  EXPECT_THROW(StemFitter{c}, InvalidArgument);
  StemFitterConfig d;
  EXPECT_NO_THROW(configFromYaml<StemFitterConfig>(configToYaml(d)));
  EXPECT_THROW(configFromYaml<StemFitterConfig>("slice_thickness_m: -1\n"), InvalidArgument);
  EXPECT_THROW(configFromYaml<StemFitterConfig>("ellipticity_prior_sd: 0\n"), InvalidArgument);
  EXPECT_THROW(configFromYaml<StemFitterConfig>("section_min_height_m: 2.0\nsection_max_height_m: 1.0\n"),
               InvalidArgument);
  EXPECT_THROW(configFromYaml<StemFitterConfig>("max_ellipticity: 1.5\n"), InvalidArgument);
  StemFitter f;
  EXPECT_THROW(f.fitCircle(Eigen::MatrixXd(3, 1)), InvalidArgument);
}

TEST(StemFitter, RealTrunkSliceLidr) {
  const std::string path = std::string(SYLVA_REAL_DATA_DIR) + "/lidr_dbh_slice.las";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "real data not present: " << path;
  PointCloud cloud = io::readPointCloud(path);
  ASSERT_EQ(cloud.size(), 1369u);
  StemFitterConfig cfg;
  cfg.inlier_threshold_m = 0.02;  // a 16-beam scanner: ~2 cm range noise
  StemFitter f(cfg);
  CircleFit c = f.fitCircle(Eigen::MatrixXd(cloud.xyz()));
  ASSERT_TRUE(c.ok);
  // A mature trunk seen over part of its circumference: the fitted circle must pass through
  // the arc (most points are inliers) and have a plausible diameter.
  EXPECT_GT(c.inlier_ratio, 0.5);
  EXPECT_GT(c.diameter_m, 0.2);
  EXPECT_LT(c.diameter_m, 1.0);
  EXPECT_GT(c.arc_coverage, 0.2);
  std::printf("lidr_dbh_slice: centre %.3f %.3f (+origin), D = %.3f m, inliers %.2f, arc %.2f, rms %.4f m\n",
              c.centre.x(), c.centre.y(), c.diameter_m, c.inlier_ratio, c.arc_coverage, c.rms_residual_m);
}

TEST(StemFitter, SparseFullRingHasFullCoverage) {
  // 8 points around a circle: the coverage counts bins the inliers can fill (one per inlier),
  // so a sparse full ring is not mistaken for a short arc.
  std::vector<Eigen::Vector2d> pts;
  for (int k = 0; k < 8; ++k) {
    const double a = k * 2.0 * 3.14159265358979323846 / 8.0 + 0.1;
    pts.emplace_back(1.0 + 0.2 * std::cos(a), 2.0 + 0.2 * std::sin(a));
  }
  StemFitterConfig c;
  c.min_points = 5;
  const CircleFit f = StemFitter(c).fitCircle(pts);
  EXPECT_TRUE(f.ok);
  EXPECT_NEAR(f.radius_m, 0.2, 1e-3);
  EXPECT_GT(f.arc_coverage, 0.9);
  std::vector<Eigen::Vector2d> half(pts.begin(), pts.begin() + 4);
  half.push_back(Eigen::Vector2d(1.0 + 0.2 * std::cos(3.0), 2.0 + 0.2 * std::sin(3.0)));
  EXPECT_LT(StemFitter(c).fitCircle(half).arc_coverage, 0.7);
}
