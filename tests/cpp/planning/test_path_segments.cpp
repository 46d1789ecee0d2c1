// The split of a planned path into segments of one driving direction: every segment moves,
// consecutive segments differ in direction, and a plan's cusps are its real direction changes.
#include <gtest/gtest.h>

#include <ompl/base/ScopedState.h>

#include <cmath>
#include <memory>
#include <random>
#include <utility>
#include <vector>

#include "../../../cpp/src/planning/rs_motion.hpp"
#include "planning_test_helpers.hpp"
#include "sylva/planning/base_planner.hpp"

using namespace sylva;
using namespace sylva::planning;
namespace ob = ompl::base;

namespace {
const machine::MachineModel kModel = machine::MachineModel::heapDefault();

double segmentLength(const PathSegment& s) { return pathLength(s.poses); }

// The segments of the dense path through `poses` (consecutive poses joined by Reeds-Shepp
// curves), as the planner splits its path: 0.1 m dense step, 0.05 m check step.
std::vector<PathSegment> segmentsThrough(const std::vector<Pose2>& poses) {
  const detail::RsSpace space(kModel.turning_radius_m);
  std::vector<ob::State*> states;
  for (const Pose2& p : poses) {
    states.push_back(space.allocState());
    detail::setSe2State(p, states.back());
  }
  std::vector<PathSegment> out = detail::denseSegments(space, states, 0.1, detail::checkSubdivision(0.1, 0.05));
  for (ob::State* s : states) space.freeState(s);
  return out;
}

// Every segment moves and consecutive segments differ in direction; the path starts at the
// first pose and ends at the last.
void expectCleanSegments(const std::vector<PathSegment>& segs, const Pose2& from, const Pose2& to) {
  ASSERT_FALSE(segs.empty());
  for (std::size_t i = 0; i < segs.size(); ++i) {
    EXPECT_GE(segs[i].poses.size(), 2u) << "segment " << i;
    EXPECT_GT(segmentLength(segs[i]), 1e-7) << "segment " << i << " of " << segs.size() << " does not move";
    if (i > 0) {
      EXPECT_NE(segs[i].direction, segs[i - 1].direction) << "segments " << i - 1 << " and " << i;
    }
  }
  EXPECT_NEAR(segs.front().poses.front().x, from.x, 1e-12);
  EXPECT_NEAR(segs.front().poses.front().y, from.y, 1e-12);
  // The curve's end: OMPL solves the words to about 1e-6 of a turning radius.
  EXPECT_NEAR(segs.back().poses.back().x, to.x, 1e-5);
  EXPECT_NEAR(segs.back().poses.back().y, to.y, 1e-5);
  EXPECT_NEAR(wrapAngle(segs.back().poses.back().yaw_rad - to.yaw_rad), 0.0, 1e-6);
}

// The pose one hybrid A* primitive reaches: arc length `step` in direction `dir`, turning
// left (+1), right (-1) or straight (0) at the turning radius (hybrid_astar.cpp's expansion).
Pose2 primitive(const Pose2& p, int dir, int turn, double step) {
  const double L = step * dir;
  if (turn == 0) return {p.x + L * std::cos(p.yaw_rad), p.y + L * std::sin(p.yaw_rad), p.yaw_rad};
  const double k = turn / kModel.turning_radius_m;
  const double psi = p.yaw_rad, dpsi = L * k;
  return {p.x + (std::sin(psi + dpsi) - std::sin(psi)) / k, p.y - (std::cos(psi + dpsi) - std::cos(psi)) / k,
          wrapAngle(psi + dpsi)};
}

// Direction changes of the motion itself: the sign of each step's advance along the heading,
// over steps longer than a micrometre (independent of the segments' labels).
int realDirectionChanges(const std::vector<Pose2>& poses) {
  int changes = 0, last = 0;
  for (std::size_t i = 1; i < poses.size(); ++i) {
    const Pose2& a = poses[i - 1];
    const Pose2& b = poses[i];
    if (std::hypot(b.x - a.x, b.y - a.y) < 1e-6) continue;
    const int dir = std::cos(a.yaw_rad) * (b.x - a.x) + std::sin(a.yaw_rad) * (b.y - a.y) >= 0.0 ? 1 : -1;
    if (last != 0 && dir != last) ++changes;
    last = dir;
  }
  return changes;
}
}  // namespace

TEST(PathSegments, EveryLatticePrimitiveIsOneSegmentOfItsDirection) {
  // The six primitives of the lattice (0.75 m: 1.5 cells of 0.5 m) from every heading bin
  // and a few positions. The Reeds-Shepp word OMPL returns for a backward arc is a
  // time-flipped forward word whose first piece can be numerically zero with the other sign.
  for (int dir : {1, -1}) {
    for (int turn : {-1, 0, 1}) {
      for (int h = 0; h < 72; ++h) {
        for (const auto& xy : {std::pair{3.0, 4.0}, std::pair{17.25, 9.5}, std::pair{31.7, 22.1}}) {
          const Pose2 a(xy.first, xy.second, wrapAngle(-M_PI + h * 2.0 * M_PI / 72));
          const Pose2 b = primitive(a, dir, turn, 0.75);
          const std::vector<PathSegment> segs = segmentsThrough({a, b});
          ASSERT_EQ(segs.size(), 1u) << "dir " << dir << " turn " << turn << " heading bin " << h;
          EXPECT_EQ(segs[0].direction, dir);
          EXPECT_NEAR(segmentLength(segs[0]), 0.75, 1e-3);
          expectCleanSegments(segs, a, b);
        }
      }
    }
  }
}

TEST(PathSegments, AChainOfBackwardPrimitivesIsOneBackwardSegment) {
  // Twenty backward primitives, turning as a lattice path weaves between trunks.
  std::vector<Pose2> poses = {Pose2(20, 15, 0.3)};
  const int turns[] = {1, 1, 0, -1, -1};
  for (int i = 0; i < 20; ++i) poses.push_back(primitive(poses.back(), -1, turns[i % 5], 0.75));
  const std::vector<PathSegment> segs = segmentsThrough(poses);
  ASSERT_EQ(segs.size(), 1u);
  EXPECT_EQ(segs[0].direction, -1);
  EXPECT_NEAR(segmentLength(segs[0]), 15.0, 0.02);
  expectCleanSegments(segs, poses.front(), poses.back());
  // Forward, then back: one cusp, at the turn-round state.
  std::vector<Pose2> there_and_back = {Pose2(5, 5, 0.0)};
  for (int i = 0; i < 4; ++i) there_and_back.push_back(primitive(there_and_back.back(), 1, 1, 0.75));
  for (int i = 0; i < 4; ++i) there_and_back.push_back(primitive(there_and_back.back(), -1, 0, 0.75));
  const std::vector<PathSegment> two = segmentsThrough(there_and_back);
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0].direction, 1);
  EXPECT_EQ(two[1].direction, -1);
  EXPECT_NEAR(two[1].poses.front().x, there_and_back[4].x, 1e-9);
  expectCleanSegments(two, there_and_back.front(), there_and_back.back());
}

TEST(PathSegments, AnyCurveSplitsIntoMovingSegmentsOfAlternatingDirection) {
  // Random pose pairs, from far apart to a few centimetres (the shortcutting's short edges).
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> yaw(-M_PI, M_PI);
  for (double spread : {10.0, 2.0, 0.3, 0.03}) {
    std::uniform_real_distribution<double> d(-spread, spread);
    for (int i = 0; i < 500; ++i) {
      const Pose2 a(20 + d(rng), 15 + d(rng), yaw(rng));
      const Pose2 b(20 + d(rng), 15 + d(rng), yaw(rng));
      expectCleanSegments(segmentsThrough({a, b}), a, b);
      if (HasFailure()) return;
    }
  }
}

TEST(PathSegments, APieceOfNoLengthGetsNoSample) {
  // A backward L-S-L word whose middle piece is numerically zero with the other sign.
  using RsPath = ob::ReedsSheppStateSpace::ReedsSheppPath;
  const RsPath rs(ob::ReedsSheppStateSpace::reedsSheppPathType[14], -0.05, 1e-16, -0.04);
  std::vector<detail::RsSample> samples;
  detail::sampleReedsShepp(rs, 8.3, 0.1, 2, samples);
  // 0.415 m: 5 dense steps, 0.332 m: 4, two check steps each; none for the zero piece.
  ASSERT_EQ(samples.size(), 18u);
  double prev_t = 0.0;
  for (const detail::RsSample& s : samples) {
    EXPECT_EQ(s.direction, -1);
    EXPECT_GT(s.t, prev_t);
    prev_t = s.t;
  }
  EXPECT_EQ(samples.back().t, 1.0);
  EXPECT_TRUE(samples.back().dense);
  // The second arc's samples lie where it is on the curve (after the first's 0.05 of 0.09).
  EXPECT_NEAR(samples[10].t, (0.05 + 1e-16 + 0.04 / 8) / (0.09 + 1e-16), 1e-12);
  // A curve of no length at all has no samples.
  detail::sampleReedsShepp(RsPath(ob::ReedsSheppStateSpace::reedsSheppPathType[14], 1e-17, 0.0, -1e-16), 8.3, 0.1, 2,
                           samples);
  EXPECT_TRUE(samples.empty());
}

TEST(PathSegments, PlansInATightStandHaveOnlyTheirRealCusps) {
  // A uniform stand of 0.2 trees/m^2 around a 10 x 10 m clearing: the lattice paths out of
  // it reverse and turn between the trunks (backward turning primitives).
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 40.0), rad(0.1, 0.3);
  std::vector<plantest::Circle> trunks;
  while (trunks.size() < 320) {
    const plantest::Circle c{u(rng), u(rng), rad(rng)};
    if (std::abs(c.x - 20) < 5 + c.r && std::abs(c.y - 20) < 5 + c.r) continue;
    trunks.push_back(c);
  }
  const mapping::GridMap map = plantest::circleMap(40, 40, 0.1, trunks);
  BasePlannerConfig cfg;
  cfg.planner = "hybrid_astar";
  cfg.direct_connection = false;  // the lattice path, not the direct shot
  cfg.simplify_path = false;      // the lattice primitives as searched
  cfg.time_budget_s = 2.0;
  const BasePlanner planner(kModel, cfg);
  const Pose2 start(20, 20, 0.4);
  int planned = 0, backward = 0;
  for (std::size_t i = 0; i < trunks.size() && planned < 6; i += 7) {
    const Eigen::Vector2d tree(trunks[i].x, trunks[i].y);
    if ((tree - Eigen::Vector2d(20, 20)).norm() > 14.0) continue;
    const PlanResult r = planner.plan(map, start, tree);
    if (!r.success()) continue;
    ++planned;
    for (const PathSegment& s : r.path) backward += s.direction < 0 ? 1 : 0;
    expectCleanSegments(r.path, start, r.approach_pose);
    EXPECT_EQ(static_cast<int>(r.path.size()) - 1, realDirectionChanges(r.densePath())) << "tree " << i;
  }
  EXPECT_GE(planned, 3);
  EXPECT_GT(backward, 0);
}
