#pragma once
// Small occupancy maps of circular trunks and planner-independent plan checks.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "sylva/core/polygon.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/mapping/grid_map.hpp"
#include "sylva/machine/machine_model.hpp"
#include "sylva/planning/base_planner.hpp"
#include "sylva/planning/harvest_planner.hpp"

namespace sylva::planning::plantest {

struct Circle {
  double x, y, r;
};

/// The mission's planner with hybrid A* and a 2 s budget: the tests' HarvestPlanner.
inline HarvestPlannerConfig quickHarvestConfig() {
  HarvestPlannerConfig c;
  c.planner.planner = "hybrid_astar";
  c.planner.time_budget_s = 2.0;
  return c;
}

inline mapping::GridMap circleMap(double size_x, double size_y, double res, const std::vector<Circle>& circles) {
  mapping::GridMap map(Eigen::Vector2d(0, 0), res, static_cast<int>(std::lround(size_x / res)),
                       static_cast<int>(std::lround(size_y / res)));
  mapping::Layer& occ = map.add("occupancy", 0.0f);
  for (int iy = 0; iy < map.cellsY(); ++iy) {
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d p = map.position(mapping::CellIndex(ix, iy));
      for (const Circle& c : circles) {
        if (std::hypot(p.x() - c.x, p.y() - c.y) <= c.r) occ(iy, ix) = 1.0f;
      }
    }
  }
  return map;
}

/// Brute force: does any obstacle (or unknown) cell centre lie inside the polygon, or does
/// the polygon leave the map?
inline bool bruteForceCollides(const mapping::GridMap& map, const Polygon2& poly, bool unknown_is_obstacle = true) {
  Eigen::Vector2d lo, hi;
  poly.boundingBox(lo, hi);
  if (lo.x() < map.minCorner().x() || lo.y() < map.minCorner().y() || hi.x() > map.maxCorner().x() ||
      hi.y() > map.maxCorner().y())
    return true;
  const mapping::Layer& occ = map.get("occupancy");
  for (int iy = 0; iy < map.cellsY(); ++iy) {
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const float v = occ(iy, ix);
      const bool obstacle = std::isnan(v) ? unknown_is_obstacle : v >= 0.5f;
      if (obstacle && poly.contains(map.position(mapping::CellIndex(ix, iy)))) return true;
    }
  }
  return false;
}

/// Checks a successful plan independently of the planner: starts at start, every dense
/// pose's path footprint is free (brute force), curvature within the turning radius, the
/// approach pose within reach of the tree with its arm slab free.
inline void expectValidPlan(const mapping::GridMap& map, const machine::MachineModel& model, const PlanResult& r,
                            const Pose2& start, const Eigen::Vector2d& tree, double target_clearance_m) {
  ASSERT_TRUE(r.success()) << r.message;
  const std::vector<Pose2> poses = r.densePath();
  ASSERT_GE(poses.size(), 2u);
  EXPECT_NEAR(poses.front().x, start.x, 1e-6);
  EXPECT_NEAR(poses.front().y, start.y, 1e-6);
  EXPECT_NEAR(std::abs(wrapAngle(poses.front().yaw_rad - start.yaw_rad)), 0.0, 1e-6);
  EXPECT_NEAR(poses.back().x, r.approach_pose.x, 1e-6);
  EXPECT_NEAR(poses.back().y, r.approach_pose.y, 1e-6);
  const Polygon2 fp = model.pathFootprint();
  // Spacing: interpolation must be dense (<= 0.1 m default) for the check to mean anything.
  for (std::size_t i = 1; i < poses.size(); ++i) {
    EXPECT_LE(std::hypot(poses[i].x - poses[i - 1].x, poses[i].y - poses[i - 1].y), 0.1 + 1e-6);
  }
  for (std::size_t i = 0; i < poses.size(); i += 1) {
    ASSERT_FALSE(bruteForceCollides(map, fp.transformed(poses[i]))) << "pose " << i << " of " << poses.size();
  }
  for (const PathSegment& seg : r.path) {
    EXPECT_TRUE(seg.direction == 1 || seg.direction == -1);
    for (std::size_t i = 1; i < seg.poses.size(); ++i) {
      const Pose2& a = seg.poses[i - 1];
      const Pose2& b = seg.poses[i];
      const double ds = std::hypot(b.x - a.x, b.y - a.y);
      if (ds < 1e-6) continue;
      const double kappa = std::abs(wrapAngle(b.yaw_rad - a.yaw_rad)) / ds;
      EXPECT_LE(kappa, 1.0 / model.turning_radius_m * 1.02 + 1e-6);
      // Motion direction agrees with the segment's label.
      const double along = std::cos(a.yaw_rad) * (b.x - a.x) + std::sin(a.yaw_rad) * (b.y - a.y);
      EXPECT_GT(along * seg.direction, 0.0);
    }
  }
  const double reach = std::hypot(tree.x() - r.approach_pose.x, tree.y() - r.approach_pose.y);
  EXPECT_LE(reach, model.arm_reach_m + 1e-9);
  EXPECT_GE(reach, model.arm_min_reach_m - 1e-9);
  // Slab free: a rectangle from the base to target_clearance before the tree.
  const Eigen::Vector2d b = r.approach_pose.translation();
  const Eigen::Vector2d u = (tree - b).normalized();
  const Eigen::Vector2d nrm(-u.y(), u.x());
  const double half = 0.5 * model.arm_slab_width_m;
  const double end = reach - target_clearance_m;
  const Polygon2 slab({b + half * nrm, b - half * nrm, b + end * u - half * nrm, b + end * u + half * nrm});
  EXPECT_FALSE(bruteForceCollides(map, slab));
  EXPECT_FALSE(bruteForceCollides(map, model.approachFootprint().transformed(r.approach_pose)));
  EXPECT_GE(r.d_final_m + 1e-6, r.d_lb_m);
  EXPECT_NEAR(pathLength(poses), r.d_final_m, 0.05 * r.d_final_m + 0.2);
}

}  // namespace sylva::planning::plantest
