// Obstacle layers beyond the traversability occupancy: stems for driving, the arm-height band.
#include <gtest/gtest.h>

#include "sylva/core/error.hpp"
#include "sylva/mapping/obstacle_layers.hpp"

using namespace sylva;
using namespace sylva::mapping;

namespace {

// 4 x 4 m at 0.2 m: flat ground at z = 1, a stem cell at (2.1, 2.1), occupancy free.
GridMap flatMap() {
  GridMap m(Eigen::Vector2d(0, 0), 0.2, 20, 20);
  m.add("elevation", 1.0f);
  m.add("occupancy", 0.0f);
  m.add("stem", 0.0f);
  m.at("stem", CellIndex(10, 10)) = 1.0f;
  m.at("occupancy", CellIndex(0, 0)) = kUnknown;
  return m;
}

PointCloud cloudOf(const std::vector<Eigen::Vector3d>& pts) {
  PointMatrix xyz(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) xyz.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  return PointCloud(xyz);
}

}  // namespace

TEST(StemObstacles, GrowStemsIntoANewOccupancyLayer) {
  GridMap m = flatMap();
  StemObstacleConfig c;
  c.dilation_m = 0.2;  // the 4 neighbours (diagonals are 0.28 m away)
  EXPECT_EQ(addStemObstacles(m, c), 5u);
  ASSERT_TRUE(m.has("drive_occupancy"));
  EXPECT_EQ(m.at("drive_occupancy", CellIndex(10, 10)), 1.0f);
  EXPECT_EQ(m.at("drive_occupancy", CellIndex(11, 10)), 1.0f);
  EXPECT_EQ(m.at("drive_occupancy", CellIndex(11, 11)), 0.0f);
  EXPECT_TRUE(std::isnan(m.at("drive_occupancy", CellIndex(0, 0))));  // unknown stays unknown
  EXPECT_EQ(m.at("occupancy", CellIndex(10, 10)), 0.0f);                // the input is untouched
  c.stem_layer = "no_such_layer";
  EXPECT_THROW(addStemObstacles(m, c), InvalidArgument);
  c.stem_layer = "stem";
  c.dilation_m = -1.0;
  EXPECT_THROW(addStemObstacles(m, c), InvalidArgument);
}

TEST(HeightBandObstacles, MarksReturnsAtArmHeightAndStemsButNotLowClutter) {
  GridMap m = flatMap();
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 6; ++i) {
    pts.emplace_back(0.5, 0.5, 1.0 + 0.2 + 0.01 * i);  // a log, 0.2 m high: below the band
    pts.emplace_back(1.3, 0.5, 1.0 + 1.5 + 0.01 * i);  // a bush at arm height
    pts.emplace_back(2.5, 0.5, 1.0 + 9.0 + 0.01 * i);  // a crown, far above
  }
  pts.emplace_back(3.3, 0.5, 2.5);  // one stray return at arm height: below min_points
  const HeightBandObstacles band;
  const HeightBandReport r = band.compute(cloudOf(pts), m);
  ASSERT_TRUE(m.has("arm_occupancy"));
  auto at = [&](double x, double y) { return m.atPosition("arm_occupancy", Eigen::Vector2d(x, y)); };
  EXPECT_EQ(at(0.5, 0.5), 0.0f);
  EXPECT_EQ(at(1.3, 0.5), 1.0f);
  EXPECT_EQ(at(2.5, 0.5), 0.0f);
  EXPECT_EQ(at(3.3, 0.5), 0.0f);
  EXPECT_EQ(at(2.1, 2.1), 1.0f);  // the stem cell
  EXPECT_EQ(r.band_points, 7u);
  EXPECT_EQ(r.band_cells, 1u);
  EXPECT_EQ(r.stem_cells, 1u);
  EXPECT_EQ(r.obstacle_cells, 2u);
  // A cloud with a re-centred origin lands in the same cells.
  PointCloud shifted = cloudOf(pts);
  shifted.xyz().col(0).array() -= 100.0;
  shifted.setOrigin(Eigen::Vector3d(100.0, 0.0, 0.0));
  GridMap m2 = flatMap();
  EXPECT_EQ(band.compute(shifted, m2).band_cells, 1u);
  // Bad input names what is wrong.
  HeightBandObstacleConfig bad;
  bad.max_height_m = 0.1;
  EXPECT_THROW(HeightBandObstacles{bad}, InvalidArgument);
  GridMap no_ground(Eigen::Vector2d(0, 0), 0.2, 5, 5);
  EXPECT_THROW(band.compute(cloudOf(pts), no_ground), InvalidArgument);
}

TEST(StemObstacles, KnownStemsAreMarkedInTheStemLayer) {
  GridMap m = flatMap();
  // A 0.5 m trunk at (1.0, 3.0): the cell centres within 0.25 m, i.e. (0.9|1.1, 2.9|3.1).
  const std::vector<KnownStem> stems = {{Eigen::Vector2d(1.0, 3.0), 0.5}, {Eigen::Vector2d(2.1, 2.1), 0.1}};
  EXPECT_EQ(markStems(m, stems), 4u);  // the second is the stem cell already set
  EXPECT_EQ(m.at("stem", CellIndex(4, 14)), 1.0f);
  EXPECT_EQ(m.at("stem", CellIndex(5, 15)), 1.0f);
  EXPECT_EQ(m.at("stem", CellIndex(3, 14)), 0.0f);  // centre (0.7, 2.9) is 0.30 m away
  EXPECT_EQ(m.at("stem", CellIndex(10, 10)), 1.0f);
  EXPECT_EQ(markStems(m, stems), 0u);  // idempotent
  // The drive layer then sees it.
  addStemObstacles(m);
  EXPECT_EQ(m.at("drive_occupancy", CellIndex(4, 14)), 1.0f);
  // A map without the layer gets one; stems off the map are ignored.
  GridMap bare(Eigen::Vector2d(0, 0), 0.2, 5, 5);
  EXPECT_EQ(markStems(bare, {{Eigen::Vector2d(0.5, 0.5), 0.2}, {Eigen::Vector2d(50.0, 50.0), 0.5}}), 1u);
  EXPECT_EQ(bare.at("stem", CellIndex(2, 2)), 1.0f);
  EXPECT_THROW(markStems(m, {{Eigen::Vector2d(1.0, 1.0), 0.0}}), InvalidArgument);
  EXPECT_THROW(markStems(m, {{Eigen::Vector2d(std::nan(""), 1.0), 0.3}}), InvalidArgument);
}
