#pragma once
// Raster export of GridMap layers (GDAL stays inside map_export.cpp).
//
// GeoTIFF: float32, nodata NaN, one band per layer (band description = layer name),
// north-up: the geotransform is (min_x + geo_x, res, 0, max_y + geo_y, 0, -res) in the
// source coordinates, so GeoTIFF row 0 is the map's largest y (rows are flipped), and the
// CRS WKT when the map has one. QGIS opens each band over the cloud it came from. Height
// layers (GeoTiffOptions::height_layers, default "elevation") get geoOrigin().z added so that
// they are absolute heights; the added offset is stored as band metadata SYLVA_Z_OFFSET and
// the geo origin as dataset metadata SYLVA_GEO_ORIGIN, which readGeoTiff uses to undo both.
//
// PNG: a colour-mapped picture (north-up, NaN transparent) with a colour bar and numeric
// tick labels drawn with a built-in 5x7 digit font, written through GDAL (MEM -> PNG).
#include <limits>
#include <string>
#include <vector>

#include "sylva/mapping/grid_map.hpp"

namespace sylva::mapping {

/// How writeGeoTiff writes a map.
struct GeoTiffOptions {
  std::vector<std::string> height_layers = {"elevation"};  ///< layers written as absolute heights
  bool compress = true;  ///< DEFLATE (lossless)
};

/// One band. Throws InvalidArgument for a missing layer, IoError if GDAL cannot write.
void writeGeoTiff(const GridMap& map, const std::string& layer, const std::string& path,
                  const GeoTiffOptions& options = {});
/// One band per layer, in the given order.
void writeGeoTiff(const GridMap& map, const std::vector<std::string>& layers, const std::string& path,
                  const GeoTiffOptions& options = {});
/// Reads any north-up single- or multi-band raster GDAL opens into a GridMap (bands as float
/// layers named by their descriptions, else "band_1", ...). Rasters written by writeGeoTiff
/// come back with their geometry, geo origin and values. IoError on failure.
GridMap readGeoTiff(const std::string& path);

/// What GDAL reports about a raster file (for checks and tools).
struct RasterInfo {
  int width = 0;   ///< pixels along x
  int height = 0;  ///< pixels along y
  int bands = 0;   ///< number of bands
  std::vector<double> geotransform;  ///< GDAL's 6 coefficients; empty when the file has none
  std::string crs_wkt;                 ///< coordinate reference system as WKT, empty when unknown
  std::vector<std::string> band_names;  ///< band descriptions (empty strings when unset)
  std::vector<double> nodata;  ///< per band, NaN when unset or NaN
  std::string driver;          ///< e.g. "GTiff", "PNG"
};
/// GDAL's information on the raster at `path`; IoError when GDAL cannot open it.
RasterInfo readRasterInfo(const std::string& path);

/// How writePng colours a layer.
struct PngOptions {
  std::string colormap = "viridis";  ///< "viridis", "gray", "red_green" (0 red .. 1 green, for traversability)
  double min = std::numeric_limits<double>::quiet_NaN();  ///< value at the bottom of the bar (NaN: data minimum)
  double max = std::numeric_limits<double>::quiet_NaN();  ///< value at the top (NaN: data maximum)
  bool colour_bar = true;  ///< draw a colour bar with its scale to the right of the map
  int scale = 1;  ///< pixels per cell (1..16)
};

/// Writes an RGBA PNG. Image size: width cells_x*scale (+ the bar panel), height
/// max(cells_y*scale, 160) when the bar is drawn, else cells_y*scale.
void writePng(const GridMap& map, const std::string& layer, const std::string& path, const PngOptions& options = {});

/// Width of the colour-bar panel added to the right of the map picture, in pixels.
int pngColourBarWidth();

}  // namespace sylva::mapping
