// fitStemWithKnownDiameter: the machine's view of a stem (one side, a few LiDAR rings).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/perception/known_diameter_stem.hpp"

namespace {

using sylva::PointMatrix;
using namespace sylva::perception;

constexpr double kPi = 3.14159265358979323846;

struct View {
  Eigen::Vector2d base{5.0, 0.0};     // stem axis at ground (z = 0)
  Eigen::Vector2d lean{0.04, -0.03};  // m per m of height
  double radius = 0.2;
  Eigen::Vector2d viewpoint{0.0, 0.0};
  double arc_deg = 150.0;             // seen arc, centred on the viewpoint's direction
  std::vector<double> rings{0.62, 0.95, 1.31, 1.72, 2.15, 2.55};  // 16-beam rings at ~5 m
  bool sapling = false;               // a 6 cm stem 0.12 m beside the trunk surface
};

PointMatrix scan(const View& v, unsigned seed = 3) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::vector<Eigen::Vector3d> pts;
  for (double x = 3.0; x <= 7.0; x += 0.1)
    for (double y = -2.0; y <= 2.0; y += 0.1) pts.emplace_back(x, y, noise(rng));
  const auto ring = [&](const Eigen::Vector2d& base, const Eigen::Vector2d& lean, double r, double arc_deg) {
    for (double z : v.rings) {
      const Eigen::Vector2d c = base + lean * z;
      const Eigen::Vector2d to_view = v.viewpoint - c;
      const double mid = std::atan2(to_view.y(), to_view.x());
      const double half = arc_deg * kPi / 360.0;
      for (double a = -half; a <= half; a += 0.006 / r) {
        const double rr = r + noise(rng);
        pts.emplace_back(c.x() + rr * std::cos(mid + a), c.y() + rr * std::sin(mid + a), z + 0.3 * noise(rng));
      }
    }
  };
  ring(v.base, v.lean, v.radius, v.arc_deg);
  if (v.sapling) ring(v.base + Eigen::Vector2d(0.0, v.radius + 0.15), Eigen::Vector2d::Zero(), 0.03, 170.0);
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  return m;
}

TEST(KnownDiameterStem, RecoversALeaningAxisFromAFewRingsOnOneSide) {
  const View v;
  const KnownDiameterStemFit f =
      fitStemWithKnownDiameter(scan(v), v.base + Eigen::Vector2d(0.06, -0.05), 0.0, v.viewpoint, 2.0 * v.radius);
  ASSERT_TRUE(f.ok) << f.why;
  EXPECT_LT((f.centreAt(1.0) - (v.base + v.lean)).norm(), 0.015);
  EXPECT_LT((f.lean_per_m - v.lean).norm(), 0.02);
  EXPECT_NEAR(f.ground_z_m, 0.0, 0.05);
  EXPECT_GT(f.inliers, 100);
  EXPECT_GT(f.arc_coverage, 0.3);
  EXPECT_LT(f.arc_coverage, 0.5);  // one side only
}

TEST(KnownDiameterStem, IsNotPulledOntoASaplingBesideTheStem) {
  View v;
  v.sapling = true;
  // Seeded off the axis towards the sapling, up to the position prior's standard deviation
  // (0.15 m; the mission's map positions are a few cm off, 0.1 m at worst).
  for (double off : {0.05, 0.1, 0.15}) {
    const Eigen::Vector2d seed = v.base + Eigen::Vector2d(0.0, off);
    const KnownDiameterStemFit f = fitStemWithKnownDiameter(scan(v), seed, 0.0, v.viewpoint, 2.0 * v.radius);
    ASSERT_TRUE(f.ok) << "seed " << off << " m off: " << f.why;
    EXPECT_LT((f.centreAt(1.0) - (v.base + v.lean)).norm(), 0.02) << "seed " << off << " m off";
  }
}

TEST(KnownDiameterStem, ComparesTheSeedWithALeaningAxisAtTheSeedsHeight) {
  // A stem leaning 18.5 deg, seeded at its base (the stand detection's position, at the
  // ground): at mid-band (1.55 m) its axis is 0.52 m from the seed, at the ground on it.
  View v;
  v.lean = Eigen::Vector2d(0.30, 0.15);
  const KnownDiameterStemFit f = fitStemWithKnownDiameter(scan(v), v.base, 0.0, v.viewpoint, 2.0 * v.radius);
  ASSERT_TRUE(f.ok) << f.why;
  EXPECT_LT((f.centreAt(1.0) - (v.base + v.lean)).norm(), 0.03);
  // The same stem seeded by its breast-height centre (a field inventory's position).
  const KnownDiameterStemFit at_bh =
      fitStemWithKnownDiameter(scan(v), v.base + 1.3 * v.lean, 1.3, v.viewpoint, 2.0 * v.radius);
  ASSERT_TRUE(at_bh.ok) << at_bh.why;
  EXPECT_LT((at_bh.centreAt(1.0) - (v.base + v.lean)).norm(), 0.03);
}

TEST(KnownDiameterStem, SaysWhyWithoutAStemOfThatDiameter) {
  View v;
  v.rings = {1.3};  // one ring only
  v.arc_deg = 20.0;
  const KnownDiameterStemFit few = fitStemWithKnownDiameter(scan(v), v.base, 0.0, v.viewpoint, 2.0 * v.radius);
  EXPECT_FALSE(few.ok);
  EXPECT_FALSE(few.why.empty());

  // Only ground near the seed (the stem 2.6 m away, beyond what a leaning stem's band reaches).
  const View far;
  const KnownDiameterStemFit none =
      fitStemWithKnownDiameter(scan(far), Eigen::Vector2d(3.2, 1.9), 0.0, far.viewpoint, 2.0 * far.radius);
  EXPECT_FALSE(none.ok);
  EXPECT_NE(none.why.find("too few points"), std::string::npos) << none.why;
}

TEST(KnownDiameterStem, RefusesACircleWithReturnsInsideIt) {
  // A bush where the map expects a 0.4 m stem: returns scattered through a 0.5 m wide clump.
  // Circles of the stem's radius find inliers all round it, but a LiDAR sees no further than
  // a stem's surface: the returns the circle would have hidden say it is not one.
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector3d> pts;
  for (double x = 3.0; x <= 7.0; x += 0.1)
    for (double y = -2.0; y <= 2.0; y += 0.1) pts.emplace_back(x, y, 0.0);
  for (int i = 0; i < 1500; ++i) {
    const double rr = 0.25 * std::sqrt(u(rng)), a = 2.0 * kPi * u(rng);
    pts.emplace_back(5.0 + rr * std::cos(a), rr * std::sin(a), 0.5 + 1.5 * u(rng));
  }
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  const KnownDiameterStemFit f = fitStemWithKnownDiameter(m, Eigen::Vector2d(5.0, 0.0), 0.0, Eigen::Vector2d::Zero(), 0.4);
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.why.find("behind the fitted cross-section"), std::string::npos) << f.why;
  EXPECT_GT(f.shadowed_points, 0);
  EXPECT_GT(f.candidates, 0);

  // The stem of the other tests leaves nothing behind its surface.
  const View v;
  const KnownDiameterStemFit stem = fitStemWithKnownDiameter(scan(v), v.base, 0.0, v.viewpoint, 2.0 * v.radius);
  ASSERT_TRUE(stem.ok) << stem.why;
  EXPECT_LT(stem.shadowed_points, stem.inliers / 50);
}

TEST(KnownDiameterStem, RejectsBadInput) {
  const View v;
  const PointMatrix p = scan(v);
  EXPECT_THROW(fitStemWithKnownDiameter(p, v.base, 0.0, v.viewpoint, std::nan("")), sylva::InvalidArgument);
  EXPECT_THROW(fitStemWithKnownDiameter(p, v.base, 0.0, v.viewpoint, 0.0), sylva::InvalidArgument);
  EXPECT_THROW(fitStemWithKnownDiameter(p, Eigen::Vector2d(std::nan(""), 0.0), 0.0, v.viewpoint, 0.4),
               sylva::InvalidArgument);
  EXPECT_THROW(fitStemWithKnownDiameter(p, v.base, std::nan(""), v.viewpoint, 0.4), sylva::InvalidArgument);
  KnownDiameterStemConfig bad;
  bad.max_height_m = bad.min_height_m;
  EXPECT_THROW(fitStemWithKnownDiameter(p, v.base, 0.0, v.viewpoint, 0.4, bad), sylva::InvalidArgument);
  for (auto breaks : {+[](KnownDiameterStemConfig& c) { c.max_shadowed_share = -0.1; },
                      +[](KnownDiameterStemConfig& c) { c.max_candidates = 0; },
                      +[](KnownDiameterStemConfig& c) { c.position_prior_sd_m = 0.0; },
                      +[](KnownDiameterStemConfig& c) { c.max_offset_m = std::nan(""); }}) {
    KnownDiameterStemConfig c;
    breaks(c);
    EXPECT_THROW(fitStemWithKnownDiameter(p, v.base, 0.0, v.viewpoint, 0.4, c), sylva::InvalidArgument);
  }
  PointMatrix nan_point = p;
  nan_point(0, 2) = std::nan("");
  EXPECT_THROW(fitStemWithKnownDiameter(nan_point, v.base, 0.0, v.viewpoint, 0.4), sylva::InvalidArgument);
}

}  // namespace
