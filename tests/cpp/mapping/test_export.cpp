#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "sylva/core/error.hpp"
#include "sylva/mapping/map_export.hpp"
#include "sylva/mapping/map_file.hpp"

using namespace sylva;
using namespace sylva::mapping;

namespace {

const char* kWkt =
    "PROJCS[\"CH1903+ / LV95\",GEOGCS[\"CH1903+\",DATUM[\"CH1903+\",SPHEROID[\"Bessel 1841\",6377397.155,299.1528128]],"
    "PRIMEM[\"Greenwich\",0],UNIT[\"degree\",0.0174532925199433]],PROJECTION[\"Hotine_Oblique_Mercator_Azimuth_Center\"],"
    "PARAMETER[\"latitude_of_center\",46.9524055555556],PARAMETER[\"longitude_of_center\",7.43958333333333],"
    "PARAMETER[\"azimuth\",90],PARAMETER[\"rectified_grid_angle\",90],PARAMETER[\"scale_factor\",1],"
    "PARAMETER[\"false_easting\",2600000],PARAMETER[\"false_northing\",1200000],UNIT[\"metre\",1],AUTHORITY[\"EPSG\",\"2056\"]]";

GridMap sampleMap() {
  GridMap g({-3.0, 4.5}, 0.1, 23, 17);
  g.setGeoOrigin({2600000.0, 1200000.0, 450.0});
  g.setCrsWkt(kWkt);
  Layer& e = g.add("elevation");
  Layer& t = g.add("traversability");
  for (int y = 0; y < 17; ++y)
    for (int x = 0; x < 23; ++x) {
      e(y, x) = static_cast<float>(0.01 * x - 0.02 * y);
      t(y, x) = static_cast<float>((x * 7 + y * 3) % 11) / 10.0f;
    }
  e(3, 4) = NAN;
  t(16, 0) = NAN;
  return g;
}

std::string tmp(const std::string& name) { return ::testing::TempDir() + "/" + name; }

std::string readFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}
void writeFile(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

}  // namespace

TEST(Export, GeoTiffGeotransformAndValuesReadBackThroughGdal) {
  const GridMap g = sampleMap();
  const std::string path = tmp("layers.tif");
  writeGeoTiff(g, std::vector<std::string>{"elevation", "traversability"}, path);
  const RasterInfo info = readRasterInfo(path);
  EXPECT_EQ(info.driver, "GTiff");
  EXPECT_EQ(info.width, 23);
  EXPECT_EQ(info.height, 17);
  ASSERT_EQ(info.bands, 2);
  ASSERT_EQ(info.geotransform.size(), 6u);
  EXPECT_NEAR(info.geotransform[0], 2600000.0 - 3.0, 1e-6);
  EXPECT_NEAR(info.geotransform[1], 0.1, 1e-12);
  EXPECT_EQ(info.geotransform[2], 0.0);
  EXPECT_NEAR(info.geotransform[3], 1200000.0 + 4.5 + 1.7, 1e-6);  // top edge = max y
  EXPECT_EQ(info.geotransform[4], 0.0);
  EXPECT_NEAR(info.geotransform[5], -0.1, 1e-12);
  EXPECT_NE(info.crs_wkt.find("2056"), std::string::npos);
  EXPECT_EQ(info.band_names, (std::vector<std::string>{"elevation", "traversability"}));
  EXPECT_TRUE(std::isnan(info.nodata[0]));

  const GridMap back = readGeoTiff(path);
  ASSERT_TRUE(back.sameGeometry(g));
  EXPECT_EQ(back.geoOrigin(), g.geoOrigin());
  EXPECT_EQ(back.layerNames(), g.layerNames());
  for (int y = 0; y < 17; ++y)
    for (int x = 0; x < 23; ++x) {
      const float e0 = g.get("elevation")(y, x), e1 = back.get("elevation")(y, x);
      if (std::isnan(e0)) EXPECT_TRUE(std::isnan(e1));
      else EXPECT_NEAR(e1, e0, 1e-4);  // absolute height in float32 (450 m + ...)
      const float t0 = g.get("traversability")(y, x), t1 = back.get("traversability")(y, x);
      if (std::isnan(t0)) EXPECT_TRUE(std::isnan(t1));
      else EXPECT_EQ(t1, t0);  // not a height layer: exact
    }
  std::remove(path.c_str());
}

TEST(Export, GeoTiffSingleLayerIsNorthUp) {
  GridMap g({0, 0}, 1.0, 2, 3);
  Layer& v = g.add("occupancy", 0.0f);
  v(0, 0) = 1.0f;  // smallest y -> last raster row
  const std::string path = tmp("occupancy.tif");
  writeGeoTiff(g, "occupancy", path);
  // Read it as a generic raster, ignoring the sylva metadata: raster row 2 col 0.
  const GridMap back = readGeoTiff(path);
  EXPECT_EQ(back.get("occupancy")(0, 0), 1.0f);
  EXPECT_EQ(back.get("occupancy")(2, 0), 0.0f);
  const RasterInfo info = readRasterInfo(path);
  EXPECT_EQ(info.geotransform[3], 3.0);
  EXPECT_THROW(writeGeoTiff(g, "nope", path), InvalidArgument);
  EXPECT_THROW(writeGeoTiff(g, "occupancy", "/nonexistent/dir/x.tif"), IoError);
  EXPECT_THROW(readGeoTiff("/nonexistent/x.tif"), IoError);
  std::remove(path.c_str());
}

TEST(Export, PngHasTheRightSize) {
  const GridMap g = sampleMap();
  const std::string path = tmp("trav.png");
  PngOptions o;
  o.colormap = "red_green";
  o.min = 0.0;
  o.max = 1.0;
  o.scale = 4;
  writePng(g, "traversability", path, o);
  const std::string bytes = readFile(path);
  ASSERT_GT(bytes.size(), 24u);
  EXPECT_EQ(bytes.substr(1, 3), "PNG");
  auto be32 = [&](std::size_t at) {
    return (static_cast<unsigned>(static_cast<unsigned char>(bytes[at])) << 24) |
           (static_cast<unsigned>(static_cast<unsigned char>(bytes[at + 1])) << 16) |
           (static_cast<unsigned>(static_cast<unsigned char>(bytes[at + 2])) << 8) |
           static_cast<unsigned>(static_cast<unsigned char>(bytes[at + 3]));
  };
  EXPECT_EQ(be32(16), static_cast<unsigned>(23 * 4 + pngColourBarWidth()));
  EXPECT_EQ(be32(20), 160u);  // 17 * 4 = 68 < minimum height with the bar
  const RasterInfo info = readRasterInfo(path);
  EXPECT_EQ(info.driver, "PNG");
  EXPECT_EQ(info.bands, 4);
  o.colour_bar = false;
  o.scale = 1;
  writePng(g, "elevation", path, o);
  const RasterInfo plain = readRasterInfo(path);
  EXPECT_EQ(plain.width, 23);
  EXPECT_EQ(plain.height, 17);
  o.colormap = "rainbow";
  EXPECT_THROW(writePng(g, "elevation", path, o), InvalidArgument);
  std::remove(path.c_str());
}

TEST(MapFile, RoundTripIsBitExact) {
  GridMap g = sampleMap();
  Layer& odd = g.add("odd", 0.0f);
  const std::uint32_t patterns[] = {0x7fc12345u, 0xffc00001u, 0x7f800000u, 0x80000000u, 0x00000001u, 0x7fa00000u};
  for (std::size_t i = 0; i < 6; ++i) std::memcpy(odd.data() + i, &patterns[i], 4);
  const std::string path = tmp("map.sylvamap");
  saveMap(g, path);
  const GridMap back = loadMap(path);
  ASSERT_TRUE(back.sameGeometry(g));
  EXPECT_EQ(back.geoOrigin(), g.geoOrigin());
  EXPECT_EQ(back.crsWkt(), g.crsWkt());
  ASSERT_EQ(back.layerNames(), g.layerNames());
  for (const auto& name : g.layerNames()) {
    EXPECT_EQ(std::memcmp(back.get(name).data(), g.get(name).data(), 4 * g.cellCount()), 0) << name;
  }
  std::remove(path.c_str());
}

TEST(MapFile, TruncatedAndCorruptFilesGiveIoErrorWithOffset) {
  const GridMap g = sampleMap();
  const std::string bytes = serializeMap(g);
  const std::string path = tmp("bad.sylvamap");
  const std::size_t header = 72 + 4 + std::strlen(kWkt) + 4;
  for (std::size_t cut : {std::size_t{0}, std::size_t{5}, std::size_t{11}, std::size_t{30}, std::size_t{74}, header,
                          header + 20, bytes.size() / 2, bytes.size() - 4, bytes.size() - 1}) {
    writeFile(path, bytes.substr(0, cut));
    try {
      loadMap(path);
      ADD_FAILURE() << "no error for truncation at " << cut;
    } catch (const IoError& e) {
      EXPECT_GE(e.byteOffset(), 0) << cut;
      EXPECT_LE(e.byteOffset(), static_cast<std::int64_t>(cut)) << cut;
      EXPECT_EQ(e.file(), path);
    }
  }
  auto corruptAt = [&](std::size_t at, char value) -> std::int64_t {
    std::string b = bytes;
    b[at] = value;
    try {
      deserializeMap(b, "corrupt");
    } catch (const IoError& e) {
      return e.byteOffset();
    }
    return -2;
  };
  EXPECT_EQ(corruptAt(0, 'X'), 0);                    // magic
  EXPECT_EQ(corruptAt(8, 2), 8);                      // version
  EXPECT_EQ(corruptAt(23, static_cast<char>(0xFF)), 16);  // resolution -> NaN
  EXPECT_EQ(corruptAt(43, static_cast<char>(0x80)), 40);  // negative cells_x
  EXPECT_EQ(corruptAt(header + 40, 0x11), static_cast<std::int64_t>(bytes.size() - 4));  // data -> checksum
  EXPECT_EQ(corruptAt(header - 1, static_cast<char>(0xF0)), static_cast<std::int64_t>(header - 4));  // layer count
  // Trailing garbage.
  try {
    deserializeMap(bytes + "xx", "trailing");
    ADD_FAILURE();
  } catch (const IoError& e) {
    EXPECT_EQ(e.byteOffset(), static_cast<std::int64_t>(bytes.size()));
  }
  EXPECT_THROW(loadMap("/nonexistent/map.sylvamap"), IoError);
  std::remove(path.c_str());
}
