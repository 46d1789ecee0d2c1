// detail::repairPath: a found path mended in place where a test its search left out (the
// drive's body check) refuses it.
#include <gtest/gtest.h>

#include <ompl/base/ScopedState.h>
#include <ompl/base/SpaceInformation.h>

#include <cmath>
#include <memory>
#include <vector>

#include "../../../cpp/src/planning/path_repair.hpp"
#include "../../../cpp/src/planning/rs_motion.hpp"
#include "planning_test_helpers.hpp"
#include "sylva/planning/base_planner.hpp"

using namespace sylva;
using namespace sylva::planning;

namespace {
const machine::MachineModel kModel = machine::MachineModel::heapDefault();

// The planner's space on an open 40 x 30 m map, its poses refused within `keep_out_m` of each
// of `points` (the test the search left out), motions checked at half a cell as BasePlanner does.
struct Space {
  mapping::GridMap map = plantest::circleMap(40, 30, 0.1, {});
  FootprintChecker checker{map};
  FootprintShape shape{kModel.pathFootprint()};
  std::vector<Eigen::Vector2d> points;
  double keep_out_m = 0.0;
  ompl::base::SpaceInformationPtr si;

  Space(std::vector<Eigen::Vector2d> refused, double keep_out) : points(std::move(refused)), keep_out_m(keep_out) {
    auto space = std::make_shared<detail::RsSpace>(kModel.turning_radius_m);
    ompl::base::RealVectorBounds bounds(2);
    bounds.setLow(0, 0.0);
    bounds.setLow(1, 0.0);
    bounds.setHigh(0, 40.0);
    bounds.setHigh(1, 30.0);
    space->setBounds(bounds);
    si = std::make_shared<ompl::base::SpaceInformation>(space);
    si->setStateValidityChecker([this](const ompl::base::State* s) {
      const Pose2 p = detail::se2Pose(s);
      for (const Eigen::Vector2d& q : points)
        if ((p.translation() - q).norm() < keep_out_m) return false;
      return checker.isFree(shape, p);
    });
    const double step = 0.05;
    si->setStateValidityCheckingResolution(std::min(1.0, step / space->getMaximumExtent()));
    si->setMotionValidator(std::make_shared<detail::RsMotionValidator>(si, space, 0.1, detail::checkSubdivision(0.1, step)));
    si->setup();
  }
  bool motionsFree(const std::vector<Pose2>& w) const {
    ompl::base::ScopedState<> a(si->getStateSpace()), b(si->getStateSpace());
    for (std::size_t i = 0; i + 1 < w.size(); ++i) {
      detail::setSe2State(w[i], a.get());
      detail::setSe2State(w[i + 1], b.get());
      if (!si->checkMotion(a.get(), b.get())) return false;
    }
    return true;
  }
};

// A straight drive along y = 15 from x = 4 to x = 36, a waypoint every 2 m.
std::vector<Pose2> straightDrive() {
  std::vector<Pose2> w;
  for (double x = 4.0; x <= 36.0 + 1e-9; x += 2.0) w.emplace_back(x, 15.0, 0.0);
  return w;
}

detail::PathRepairParams params() {
  detail::PathRepairParams p;
  p.search.step_m = 0.75;
  p.search.improve_expansions = 4000;
  p.anchor_length_m = kModel.turning_radius_m;
  return p;
}
}  // namespace

TEST(PathRepair, EachRefusedStretchIsMendedAndTheRestKept) {
  // Two points on the drive, 12 m apart, each refused within 0.6 m.
  const Space s({{18.0, 15.0}, {30.0, 15.0}}, 0.6);
  std::vector<Pose2> w = straightDrive();
  const std::vector<Pose2> before = w;
  ASSERT_FALSE(s.motionsFree(w));
  const detail::PathRepairOutcome out =
      detail::repairPath(s.si, s.checker, s.shape, kModel.turning_radius_m, w, params(), [] { return false; });
  ASSERT_TRUE(out.valid);
  EXPECT_EQ(out.repairs, 2);
  EXPECT_GT(out.expansions, 0u);
  EXPECT_TRUE(s.motionsFree(w));
  // The ends are the path's own; the first waypoints (more than a turning radius before the
  // first refused point) are kept as they were.
  EXPECT_EQ(w.front().x, before.front().x);
  EXPECT_EQ(w.back().x, before.back().x);
  EXPECT_EQ(w.back().y, before.back().y);
  EXPECT_EQ(w[1].x, before[1].x);
  EXPECT_EQ(w[1].y, before[1].y);
}

TEST(PathRepair, APathThatPassesIsLeftAsItIs) {
  const Space s({{20.0, 5.0}}, 0.6);
  std::vector<Pose2> w = straightDrive();
  const detail::PathRepairOutcome out =
      detail::repairPath(s.si, s.checker, s.shape, kModel.turning_radius_m, w, params(), [] { return false; });
  EXPECT_TRUE(out.valid);
  EXPECT_EQ(out.repairs, 0);
  EXPECT_EQ(out.expansions, 0u);
  EXPECT_EQ(w.size(), straightDrive().size());
}

TEST(PathRepair, WhatCannotBeMendedLocallyIsReportedNotHidden) {
  // A refused band across the whole map at x = 20: no local way round (nor any).
  std::vector<Eigen::Vector2d> band;
  for (double y = 0.0; y <= 30.0; y += 0.5) band.emplace_back(20.0, y);
  const Space s(band, 0.6);
  std::vector<Pose2> w = straightDrive();
  const detail::PathRepairOutcome out =
      detail::repairPath(s.si, s.checker, s.shape, kModel.turning_radius_m, w, params(), [] { return false; });
  EXPECT_FALSE(out.valid);
  EXPECT_EQ(out.repairs, 0);
  // No repair allowed, or the budget gone: not valid either.
  const Space one({{12.0, 15.0}}, 0.6);
  detail::PathRepairParams none = params();
  none.max_repairs = 0;
  std::vector<Pose2> w2 = straightDrive();
  EXPECT_FALSE(detail::repairPath(one.si, one.checker, one.shape, kModel.turning_radius_m, w2, none, [] { return false; }).valid);
  std::vector<Pose2> w3 = straightDrive();
  EXPECT_FALSE(detail::repairPath(one.si, one.checker, one.shape, kModel.turning_radius_m, w3, params(), [] { return true; }).valid);
}
