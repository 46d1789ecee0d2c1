#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "sylva/core/error.hpp"
#include "sylva/mapping/map_corrections.hpp"

using namespace sylva;
using namespace sylva::mapping;

TEST(Corrections, ApplyInSourceCoordinatesLaterWins) {
  GridMap g({0, 0}, 1.0, 10, 10);
  g.setGeoOrigin({500.0, -200.0, 0.0});
  g.add("traversability", 0.5f);
  MapCorrections c;
  c.add(Polygon2::rectangle(4.0, 4.0, {503.0, -197.0}), CorrectionMode::NotTraversable);  // map 1..5
  c.add(Polygon2::rectangle(2.0, 2.0, {503.0, -197.0}), CorrectionMode::Unknown);         // map 2..4
  c.add(Polygon2::rectangle(2.0, 2.0, {509.0, -191.0}), CorrectionMode::Traversable);     // map 8..10
  EXPECT_EQ(c.apply(g), 16u + 4u + 4u);
  const Layer& t = g.get("traversability");
  EXPECT_EQ(t(1, 1), 0.0f);
  EXPECT_TRUE(std::isnan(t(3, 3)));
  EXPECT_EQ(t(9, 9), 1.0f);
  EXPECT_EQ(t(0, 0), 0.5f);
  EXPECT_EQ(t(6, 6), 0.5f);
  EXPECT_THROW(c.apply(g, "nope"), InvalidArgument);
  EXPECT_THROW(c.add(Polygon2({{0, 0}, {1, 0}}), CorrectionMode::Traversable), InvalidArgument);
}

TEST(Corrections, GeoJsonRoundTripIsExact) {
  MapCorrections c;
  c.add(Polygon2({{2600123.123456789, 1200456.987654321}, {2600130.5, 1200456.1}, {2600127.0, 1200470.25}}),
        CorrectionMode::Traversable, "thick \"bush\"\nnear road");
  c.add(Polygon2::rectangle(3.0, 2.0, {1.0, 2.0}), CorrectionMode::NotTraversable);
  c.add(Polygon2::circle({5.0, 5.0}, 1.0, 12), CorrectionMode::Unknown);
  const std::string path = ::testing::TempDir() + "/corrections.geojson";
  c.save(path);
  const MapCorrections back = MapCorrections::load(path);
  ASSERT_EQ(back.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(back.corrections()[i].mode, c.corrections()[i].mode);
    EXPECT_EQ(back.corrections()[i].note, c.corrections()[i].note);
    ASSERT_EQ(back.corrections()[i].polygon.vertices(), c.corrections()[i].polygon.vertices());
  }
  std::remove(path.c_str());
}

TEST(Corrections, ReadsQgisStyleGeoJson) {
  // As QGIS writes it: a crs member, MultiPolygon, extra properties, closed rings.
  const std::string text = R"({
 "type": "FeatureCollection", "name": "edits",
 "crs": { "type": "name", "properties": { "name": "urn:ogc:def:crs:EPSG::2056" } },
 "features": [
  { "type": "Feature", "properties": { "fid": 1, "mode": "not_traversable", "note": null },
    "geometry": { "type": "MultiPolygon", "coordinates": [ [ [ [0, 0], [1, 0], [1, 1], [0, 0] ] ],
                                                         [ [ [5, 5], [6, 5], [6, 6.5], [5, 5] ] ] ] } },
  { "type": "Feature", "properties": { "mode": "traversable" },
    "geometry": { "type": "Polygon", "coordinates": [ [ [0, 0, 12.5], [2e1, 0, 1], [20, -1.5E1, 3], [0, 0, 1] ] ] } }
 ]
})";
  const MapCorrections c = MapCorrections::fromGeoJson(text);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c.corrections()[0].mode, CorrectionMode::NotTraversable);
  EXPECT_EQ(c.corrections()[0].polygon.size(), 3u);  // closing vertex dropped
  EXPECT_EQ(c.corrections()[2].mode, CorrectionMode::Traversable);
  EXPECT_EQ(c.corrections()[2].polygon.vertices()[2], Eigen::Vector2d(20.0, -15.0));
}

TEST(Corrections, MalformedGeoJsonNamesTheProblem) {
  auto offsetOf = [](const std::string& text) -> std::int64_t {
    try {
      MapCorrections::fromGeoJson(text, "edits.geojson");
    } catch (const IoError& e) {
      EXPECT_NE(std::string(e.what()).find("edits.geojson"), std::string::npos);
      return e.byteOffset();
    }
    return -2;
  };
  EXPECT_EQ(offsetOf("{\"type\": \"FeatureCollection\", \"features\": [}"), 43);
  EXPECT_GE(offsetOf("{\"type\": \"FeatureCollection\""), 0);  // truncated
  EXPECT_GE(offsetOf("[1, 2]"), 0);
  const std::string no_mode =
      R"({"type":"Feature","properties":{},"geometry":{"type":"Polygon","coordinates":[[[0,0],[1,0],[1,1]]]}})";
  EXPECT_GE(offsetOf(no_mode), 0);
  const std::string bad_mode =
      R"({"type":"Feature","properties":{"mode":"driveable"},"geometry":{"type":"Polygon","coordinates":[[[0,0],[1,0],[1,1]]]}})";
  EXPECT_GE(offsetOf(bad_mode), 0);
  const std::string hole =
      R"({"type":"Feature","properties":{"mode":"unknown"},"geometry":{"type":"Polygon","coordinates":[[[0,0],[4,0],[4,4]],[[1,1],[2,1],[2,2]]]}})";
  EXPECT_GE(offsetOf(hole), 0);
  const std::string degenerate =
      R"({"type":"Feature","properties":{"mode":"unknown"},"geometry":{"type":"Polygon","coordinates":[[[0,0],[1,1],[2,2]]]}})";
  EXPECT_GE(offsetOf(degenerate), 0);
  const std::string point =
      R"({"type":"Feature","properties":{"mode":"unknown"},"geometry":{"type":"Point","coordinates":[0,0]}})";
  EXPECT_GE(offsetOf(point), 0);
  EXPECT_THROW(MapCorrections::load("/nonexistent/dir/x.geojson"), IoError);
}
