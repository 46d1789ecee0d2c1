#include <gtest/gtest.h>

#include <random>

#include "planning_test_helpers.hpp"
#include "sylva/core/error.hpp"
#include "sylva/planning/footprint_checker.hpp"

using namespace sylva;
using namespace sylva::planning;
using sylva::planning::plantest::bruteForceCollides;
using sylva::planning::plantest::circleMap;

TEST(FootprintChecker, MatchesBruteForceOnRandomPoses) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(0.0, 30.0), uy(0.0, 20.0), ur(0.1, 0.4), uyaw(-M_PI, M_PI);
  std::vector<plantest::Circle> circles;
  for (int i = 0; i < 25; ++i) circles.push_back({ux(rng), uy(rng), ur(rng)});
  mapping::GridMap map = circleMap(30.0, 20.0, 0.2, circles);
  // A few unknown cells: obstacles by default, free with the other policy.
  map.get("occupancy")(50, 75) = mapping::kUnknown;
  map.get("occupancy")(51, 75) = mapping::kUnknown;
  const FootprintChecker checker(map);
  OccupancyConfig lenient;
  lenient.unknown_is_obstacle = false;
  const FootprintChecker lenient_checker(map, lenient);
  const machine::MachineModel model = machine::MachineModel::heapDefault();
  const FootprintShape path(model.pathFootprint()), approach(model.approachFootprint());
  int free_count = 0, collide_count = 0;
  for (int i = 0; i < 400; ++i) {
    const Pose2 pose(ux(rng), uy(rng), uyaw(rng));
    for (const FootprintShape* shape : {&path, &approach}) {
      const Polygon2 placed = shape->polygon.transformed(pose);
      const bool brute = bruteForceCollides(map, placed, true);
      EXPECT_EQ(checker.isFree(*shape, pose), !brute) << pose.x << " " << pose.y << " " << pose.yaw_rad;
      EXPECT_EQ(checker.isFree(placed), !brute);
      EXPECT_EQ(lenient_checker.isFree(*shape, pose), !bruteForceCollides(map, placed, false));
      (brute ? collide_count : free_count)++;
    }
  }
  // The sample exercises both outcomes.
  EXPECT_GT(free_count, 50);
  EXPECT_GT(collide_count, 50);
}

TEST(FootprintChecker, UnknownCellBlocksByDefault) {
  mapping::GridMap map = circleMap(20.0, 20.0, 0.1, {});
  const machine::MachineModel model = machine::MachineModel::heapDefault();
  const FootprintShape path(model.pathFootprint());
  const Pose2 pose(10.0, 10.0, 0.3);
  EXPECT_TRUE(FootprintChecker(map).isFree(path, pose));
  map.get("occupancy")(100, 100) = mapping::kUnknown;  // the cell at (10.05, 10.05)
  EXPECT_FALSE(FootprintChecker(map).isFree(path, pose));
  OccupancyConfig lenient;
  lenient.unknown_is_obstacle = false;
  EXPECT_TRUE(FootprintChecker(map, lenient).isFree(path, pose));
  // Leaving the map is a collision.
  EXPECT_FALSE(FootprintChecker(map, lenient).isFree(path, Pose2(1.0, 10.0, 0.0)));
}

TEST(FootprintChecker, DistanceTransformIsExact) {
  const mapping::GridMap map = circleMap(8.0, 6.0, 0.25, {{2.0, 2.0, 0.3}, {6.5, 4.0, 0.5}});
  const FootprintChecker checker(map);
  const mapping::Layer& occ = map.get("occupancy");
  for (int iy = 0; iy < map.cellsY(); ++iy) {
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const Eigen::Vector2d p = map.position(mapping::CellIndex(ix, iy));
      double best = std::numeric_limits<double>::infinity();
      for (int jy = 0; jy < map.cellsY(); ++jy)
        for (int jx = 0; jx < map.cellsX(); ++jx)
          if (occ(jy, jx) >= 0.5f) best = std::min(best, (map.position(mapping::CellIndex(jx, jy)) - p).norm());
      EXPECT_NEAR(checker.clearance(p), best, 1e-5);
    }
  }
}

TEST(FootprintChecker, BadInput) {
  mapping::GridMap map(Eigen::Vector2d(0, 0), 0.1, 10, 10);
  map.add("elevation", 0.0f);
  try {
    FootprintChecker checker(map);
    FAIL() << "missing layer accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("occupancy"), std::string::npos);
  }
  OccupancyConfig cfg;
  cfg.layer = "";
  EXPECT_THROW(cfg.validate(), InvalidArgument);
}

TEST(FootprintChecker, CoverCirclesContainTheFootprintAndAreTight) {
  const machine::MachineModel model = machine::MachineModel::heapDefault();
  for (const Polygon2& poly : {model.pathFootprint(), model.approachFootprint()}) {
    const FootprintShape shape(poly);
    ASSERT_FALSE(shape.cover_centres.empty());
    // Every point of the polygon (a grid over its box, kept if inside) lies in some circle.
    Eigen::Vector2d lo, hi;
    poly.boundingBox(lo, hi);
    for (double x = lo.x(); x <= hi.x() + 1e-9; x += 0.05) {
      for (double y = lo.y(); y <= hi.y() + 1e-9; y += 0.05) {
        const Eigen::Vector2d p(x, y);
        if (!poly.contains(p)) continue;
        bool in_some = false;
        for (const Eigen::Vector2d& c : shape.cover_centres) in_some = in_some || (p - c).norm() <= shape.cover_radius_m + 1e-9;
        EXPECT_TRUE(in_some) << x << " " << y;
      }
    }
  }
  // HEAP's 6.2 m x 2.4 m path footprint: three circles of 1.58 m instead of one of 3.3 m.
  const FootprintShape path(model.pathFootprint());
  EXPECT_EQ(path.cover_centres.size(), 3u);
  EXPECT_LT(path.cover_radius_m, 0.5 * path.circum_radius_m);
}

TEST(FootprintChecker, MatchesBruteForceInADenseStand) {
  // Trunks every ~2 m: most free poses fail the circumcircle test and are decided by the
  // covering circles or the scan; the verdict must stay exact.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ux(0.0, 30.0), uy(0.0, 20.0), ur(0.1, 0.3), uyaw(-M_PI, M_PI);
  std::vector<plantest::Circle> circles;
  for (int i = 0; i < 70; ++i) circles.push_back({ux(rng), uy(rng), ur(rng)});
  const mapping::GridMap map = circleMap(30.0, 20.0, 0.1, circles);
  const FootprintChecker checker(map);
  const FootprintShape path(machine::MachineModel::heapDefault().pathFootprint());
  int free_count = 0, collide_count = 0;
  for (int i = 0; i < 300; ++i) {
    const Pose2 pose(ux(rng), uy(rng), uyaw(rng));
    const bool brute = bruteForceCollides(map, path.polygon.transformed(pose), true);
    EXPECT_EQ(checker.isFree(path, pose), !brute) << pose.x << " " << pose.y << " " << pose.yaw_rad;
    (brute ? collide_count : free_count)++;
  }
  EXPECT_GT(free_count, 20);
  EXPECT_GT(collide_count, 20);
}
