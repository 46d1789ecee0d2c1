// Source coordinates (the cloud's, as tree lists and every verb's output are written) and the
// map frame (source - geoOrigin) of a GridMap, and targets outside the map.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "sylva/core/error.hpp"
#include "sylva/planning/harvest_planner.hpp"
#include "sylva/planning/source_frame.hpp"

using namespace sylva;
using namespace sylva::planning;

namespace {
mapping::GridMap georeferencedMap() {
  mapping::GridMap map(Eigen::Vector2d(-5.0, -2.0), 0.5, 40, 20);  // map frame x -5 .. 15, y -2 .. 8
  map.setGeoOrigin(Eigen::Vector3d(2600000.0, 1200000.0, 450.0));
  return map;
}
}  // namespace

TEST(SourceFrame, PosesAndPointsConvertByTheGeoOriginAndBack) {
  const mapping::GridMap map = georeferencedMap();
  const Pose2 m = sourceToMap(map, Pose2(2600003.0, 1200004.0, 0.7));
  EXPECT_DOUBLE_EQ(m.x, 3.0);
  EXPECT_DOUBLE_EQ(m.y, 4.0);
  EXPECT_DOUBLE_EQ(m.yaw_rad, 0.7);
  const Pose2 back = mapToSource(map, m);
  EXPECT_DOUBLE_EQ(back.x, 2600003.0);
  EXPECT_DOUBLE_EQ(back.y, 1200004.0);
  EXPECT_TRUE(sourceToMap(map, Eigen::Vector2d(2600001.5, 1199999.0)).isApprox(Eigen::Vector2d(1.5, -1.0)));
  EXPECT_TRUE(mapToSource(map, Eigen::Vector2d(1.5, -1.0)).isApprox(Eigen::Vector2d(2600001.5, 1199999.0)));
}

TEST(SourceFrame, TargetsOutsideTheMapNameTheInputAndTheTree) {
  const mapping::GridMap map = georeferencedMap();
  const auto in = targetsInMap(map, {Eigen::Vector2d(2600010.0, 1200005.0)}, "trees.csv");
  ASSERT_EQ(in.size(), 1u);
  EXPECT_TRUE(in[0].isApprox(Eigen::Vector2d(10.0, 5.0)));
  // Map-frame coordinates given as source ones: off the map by the geo origin.
  try {
    targetsInMap(map, {Eigen::Vector2d(2600010.0, 1200005.0), Eigen::Vector2d(10.0, 5.0)}, "trees.csv");
    FAIL() << "a target off the map was accepted";
  } catch (const InvalidArgument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("trees.csv: tree 1 at (10.000, 5.000)"), std::string::npos) << what;
    EXPECT_NE(what.find("outside the map"), std::string::npos) << what;
    EXPECT_NE(what.find("2599995.000 .. 2600015.000"), std::string::npos) << what;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(targetsInMap(map, {Eigen::Vector2d(nan, 1200005.0)}, "--tree"), InvalidArgument);
}

TEST(HarvestPlannerDefaults, TheMissionPlannerIsHybridAStarAtTheCliApproachDistances) {
  // The planner a C++ embedder gets by default is the one `sylva plan`, the console and the
  // demo run (sylva.demo_mission.mission_config takes these defaults).
  const HarvestPlannerConfig harvest;
  const BasePlannerConfig& c = harvest.planner;
  EXPECT_EQ(c.planner, "hybrid_astar");
  EXPECT_DOUBLE_EQ(c.time_budget_s, 5.0);
  EXPECT_EQ(c.approach.distances_m, (std::vector<double>{4.5, 5.0, 5.6}));
  EXPECT_EQ(c.approach.num_headings, 8);
}
