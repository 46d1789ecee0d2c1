// GeoTIFF and PNG export through GDAL. This is the only file of sylva that includes GDAL.
#include "sylva/mapping/map_export.hpp"

#include <cpl_conv.h>
#include <cpl_error.h>
#include <gdal_priv.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <mutex>
#include <sstream>

#include "sylva/core/error.hpp"

namespace sylva::mapping {

namespace {

void registerGdal() {
  static std::once_flag once;
  std::call_once(once, [] { GDALAllRegister(); });
}

// Keeps GDAL quiet (errors come back as IoError, not on stderr) for one scope.
struct QuietGdal {
  QuietGdal() {
    CPLPushErrorHandler(CPLQuietErrorHandler);
    CPLErrorReset();
  }
  ~QuietGdal() { CPLPopErrorHandler(); }
  QuietGdal(const QuietGdal&) = delete;
  QuietGdal& operator=(const QuietGdal&) = delete;
};

std::string gdalMessage() {
  const char* m = CPLGetLastErrorMsg();
  return (m != nullptr && *m != '\0') ? std::string(": ") + m : std::string();
}

struct DatasetCloser {
  void operator()(GDALDataset* d) const {
    if (d != nullptr) GDALClose(GDALDataset::ToHandle(d));
  }
};
using DatasetPtr = std::unique_ptr<GDALDataset, DatasetCloser>;

std::string formatDoubles(std::initializer_list<double> values) {
  std::string s;
  char buf[32];
  for (double v : values) {
    std::snprintf(buf, sizeof buf, "%.17g", v);
    if (!s.empty()) s += ' ';
    s += buf;
  }
  return s;
}

std::vector<double> parseDoubles(const char* text) {
  std::vector<double> out;
  if (text == nullptr) return out;
  std::istringstream in(text);
  double v;
  while (in >> v) out.push_back(v);
  return out;
}

}  // namespace

// ---------------------------------------------------------------- GeoTIFF
void writeGeoTiff(const GridMap& map, const std::string& layer, const std::string& path,
                  const GeoTiffOptions& options) {
  writeGeoTiff(map, std::vector<std::string>{layer}, path, options);
}

void writeGeoTiff(const GridMap& map, const std::vector<std::string>& layers, const std::string& path,
                  const GeoTiffOptions& options) {
  require(!layers.empty(), "writeGeoTiff: no layers given");
  require(map.cellsX() > 0 && map.cellsY() > 0, "writeGeoTiff: the map has no cells");
  for (const auto& name : layers) map.get(name);  // InvalidArgument naming a missing layer
  registerGdal();
  QuietGdal quiet;
  GDALDriver* driver = GetGDALDriverManager()->GetDriverByName("GTiff");
  if (driver == nullptr) throw IoError(path, "GDAL has no GTiff driver");
  const int nx = map.cellsX();
  const int ny = map.cellsY();
  char** create_options = nullptr;
  if (options.compress) {
    create_options = CSLSetNameValue(create_options, "COMPRESS", "DEFLATE");
    create_options = CSLSetNameValue(create_options, "PREDICTOR", "3");  // floating-point predictor
  }
  create_options = CSLSetNameValue(create_options, "INTERLEAVE", layers.size() > 1 ? "BAND" : "PIXEL");
  DatasetPtr ds(driver->Create(path.c_str(), nx, ny, static_cast<int>(layers.size()), GDT_Float32, create_options));
  CSLDestroy(create_options);
  if (!ds) throw IoError(path, "GDAL cannot create the GeoTIFF" + gdalMessage());

  const Eigen::Vector3d& geo = map.geoOrigin();
  const double res = map.resolution();
  double gt[6] = {map.minCorner().x() + geo.x(), res, 0.0, map.maxCorner().y() + geo.y(), 0.0, -res};
  if (ds->SetGeoTransform(gt) != CE_None) throw IoError(path, "cannot set the geotransform" + gdalMessage());
  if (!map.crsWkt().empty() && ds->SetProjection(map.crsWkt().c_str()) != CE_None)
    throw IoError(path, "cannot set the CRS" + gdalMessage());
  ds->SetMetadataItem("SYLVA_GEO_ORIGIN", formatDoubles({geo.x(), geo.y(), geo.z()}).c_str());
  ds->SetMetadataItem("SYLVA_MIN_CORNER", formatDoubles({map.minCorner().x(), map.minCorner().y()}).c_str());
  ds->SetMetadataItem("SYLVA_RESOLUTION", formatDoubles({res}).c_str());

  std::vector<float> rows(static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny));
  for (std::size_t b = 0; b < layers.size(); ++b) {
    const Layer& data = map.get(layers[b]);
    const bool height = std::find(options.height_layers.begin(), options.height_layers.end(), layers[b]) !=
                        options.height_layers.end();
    const double z_offset = height ? geo.z() : 0.0;
    // North-up: raster row r is map row ny - 1 - r.
    for (int r = 0; r < ny; ++r) {
      const float* src = data.data() + static_cast<std::size_t>(ny - 1 - r) * static_cast<std::size_t>(nx);
      float* dst = rows.data() + static_cast<std::size_t>(r) * static_cast<std::size_t>(nx);
      if (z_offset == 0.0) {
        std::memcpy(dst, src, sizeof(float) * static_cast<std::size_t>(nx));
      } else {
        for (int x = 0; x < nx; ++x) dst[x] = static_cast<float>(static_cast<double>(src[x]) + z_offset);
      }
    }
    GDALRasterBand* band = ds->GetRasterBand(static_cast<int>(b) + 1);
    band->SetDescription(layers[b].c_str());
    band->SetNoDataValue(std::numeric_limits<double>::quiet_NaN());
    if (z_offset != 0.0) band->SetMetadataItem("SYLVA_Z_OFFSET", formatDoubles({z_offset}).c_str());
    if (band->RasterIO(GF_Write, 0, 0, nx, ny, rows.data(), nx, ny, GDT_Float32, 0, 0) != CE_None)
      throw IoError(path, "writing band '" + layers[b] + "' failed" + gdalMessage());
  }
  // GDALClose returns nothing in GDAL 3.6: a failed flush shows as an error in CPL's state.
  CPLErrorReset();
  GDALClose(GDALDataset::ToHandle(ds.release()));
  if (CPLGetLastErrorType() >= CE_Failure) throw IoError(path, "closing the GeoTIFF failed" + gdalMessage());
}

GridMap readGeoTiff(const std::string& path) {
  registerGdal();
  QuietGdal quiet;
  DatasetPtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY));
  if (!ds) throw IoError(path, "GDAL cannot open the raster" + gdalMessage());
  const int nx = ds->GetRasterXSize();
  const int ny = ds->GetRasterYSize();
  const int bands = ds->GetRasterCount();
  if (nx <= 0 || ny <= 0 || bands <= 0) throw IoError(path, "raster has no cells or no bands");
  double gt[6];
  if (ds->GetGeoTransform(gt) != CE_None) throw IoError(path, "raster has no geotransform");
  if (gt[2] != 0.0 || gt[4] != 0.0 || !(gt[1] > 0.0) || !(gt[5] < 0.0) ||
      std::abs(gt[1] + gt[5]) > 1e-9 * gt[1])
    throw IoError(path, "raster is not north-up with square cells (geotransform " +
                            formatDoubles({gt[0], gt[1], gt[2], gt[3], gt[4], gt[5]}) + ")");
  double res = gt[1];
  Eigen::Vector3d geo(gt[0], gt[3] + ny * gt[5], 0.0);
  Eigen::Vector2d min_corner = Eigen::Vector2d::Zero();
  const std::vector<double> g = parseDoubles(ds->GetMetadataItem("SYLVA_GEO_ORIGIN"));
  const std::vector<double> m = parseDoubles(ds->GetMetadataItem("SYLVA_MIN_CORNER"));
  const std::vector<double> rs = parseDoubles(ds->GetMetadataItem("SYLVA_RESOLUTION"));
  if (g.size() == 3 && m.size() == 2 && rs.size() == 1) {  // written by writeGeoTiff: exact geometry
    geo = Eigen::Vector3d(g[0], g[1], g[2]);
    min_corner = Eigen::Vector2d(m[0], m[1]);
    res = rs[0];
  }
  GridMap map(min_corner, res, nx, ny);
  map.setGeoOrigin(geo);
  if (const char* wkt = ds->GetProjectionRef(); wkt != nullptr) map.setCrsWkt(wkt);

  std::vector<float> rows(static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny));
  for (int b = 1; b <= bands; ++b) {
    GDALRasterBand* band = ds->GetRasterBand(b);
    if (band->RasterIO(GF_Read, 0, 0, nx, ny, rows.data(), nx, ny, GDT_Float32, 0, 0) != CE_None)
      throw IoError(path, "reading band " + std::to_string(b) + " failed" + gdalMessage());
    std::string name = band->GetDescription() != nullptr ? band->GetDescription() : "";
    if (name.empty() || map.has(name)) name = "band_" + std::to_string(b);
    int has_nodata = 0;
    const double nodata = band->GetNoDataValue(&has_nodata);
    const std::vector<double> zo = parseDoubles(band->GetMetadataItem("SYLVA_Z_OFFSET"));
    const double z_offset = zo.size() == 1 ? zo[0] : 0.0;
    Layer& layer = map.add(name);
    for (int r = 0; r < ny; ++r) {
      const float* src = rows.data() + static_cast<std::size_t>(r) * static_cast<std::size_t>(nx);
      float* dst = layer.data() + static_cast<std::size_t>(ny - 1 - r) * static_cast<std::size_t>(nx);
      for (int x = 0; x < nx; ++x) {
        const float v = src[x];
        if (has_nodata != 0 && !std::isnan(nodata) && static_cast<double>(v) == nodata) dst[x] = kUnknown;
        else if (z_offset != 0.0) dst[x] = static_cast<float>(static_cast<double>(v) - z_offset);
        else dst[x] = v;
      }
    }
  }
  return map;
}

RasterInfo readRasterInfo(const std::string& path) {
  registerGdal();
  QuietGdal quiet;
  DatasetPtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY));
  if (!ds) throw IoError(path, "GDAL cannot open the raster" + gdalMessage());
  RasterInfo info;
  info.width = ds->GetRasterXSize();
  info.height = ds->GetRasterYSize();
  info.bands = ds->GetRasterCount();
  info.driver = ds->GetDriver() != nullptr ? ds->GetDriver()->GetDescription() : "";
  double gt[6];
  if (ds->GetGeoTransform(gt) == CE_None) info.geotransform.assign(gt, gt + 6);
  if (const char* wkt = ds->GetProjectionRef(); wkt != nullptr) info.crs_wkt = wkt;
  for (int b = 1; b <= info.bands; ++b) {
    GDALRasterBand* band = ds->GetRasterBand(b);
    info.band_names.emplace_back(band->GetDescription() != nullptr ? band->GetDescription() : "");
    int has = 0;
    const double nd = band->GetNoDataValue(&has);
    info.nodata.push_back(has != 0 ? nd : std::numeric_limits<double>::quiet_NaN());
  }
  return info;
}

// ---------------------------------------------------------------- PNG
namespace {

using Rgb = std::array<std::uint8_t, 3>;

Rgb lerp(const Rgb& a, const Rgb& b, double t) {
  Rgb out;
  for (std::size_t k = 0; k < 3; ++k)
    out[k] = static_cast<std::uint8_t>(std::lround(a[k] + t * (static_cast<double>(b[k]) - a[k])));
  return out;
}

Rgb colourAt(const std::vector<Rgb>& stops, double t) {
  t = std::clamp(t, 0.0, 1.0);
  const double f = t * static_cast<double>(stops.size() - 1);
  const std::size_t i = std::min(static_cast<std::size_t>(f), stops.size() - 2);
  return lerp(stops[i], stops[i + 1], f - static_cast<double>(i));
}

std::vector<Rgb> colormapStops(const std::string& name) {
  if (name == "viridis")  // matplotlib's viridis sampled at 9 points
    return {{{68, 1, 84}},    {{71, 44, 122}},  {{59, 81, 139}},  {{44, 113, 142}}, {{33, 144, 141}},
            {{39, 173, 129}}, {{92, 200, 99}},  {{170, 220, 50}}, {{253, 231, 37}}};
  if (name == "gray") return {{{0, 0, 0}}, {{255, 255, 255}}};
  if (name == "red_green") return {{{200, 30, 30}}, {{240, 200, 40}}, {{40, 170, 60}}};
  throw InvalidArgument("PngOptions.colormap: '" + name + "' is not one of 'viridis', 'gray', 'red_green'");
}

// 5x7 glyphs, one byte per row, bit 4 = leftmost column.
const std::uint8_t* glyph(char c) {
  static const std::uint8_t digits[10][7] = {
      {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}, {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E},
      {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}, {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E},
      {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}, {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E},
      {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}, {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08},
      {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}, {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}};
  static const std::uint8_t dot[7] = {0, 0, 0, 0, 0, 0x0C, 0x0C};
  static const std::uint8_t minus[7] = {0, 0, 0, 0x1F, 0, 0, 0};
  static const std::uint8_t plus[7] = {0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0};
  static const std::uint8_t e[7] = {0, 0, 0x0E, 0x11, 0x1F, 0x10, 0x0E};
  if (c >= '0' && c <= '9') return digits[c - '0'];
  if (c == '.') return dot;
  if (c == '-') return minus;
  if (c == '+') return plus;
  if (c == 'e') return e;
  return nullptr;
}

constexpr int kBarPanelWidth = 140;
constexpr int kMinHeight = 160;
constexpr int kFontScale = 2;

struct Canvas {
  int w, h;
  std::vector<std::uint8_t> rgba;  // pixel-interleaved
  Canvas(int width, int height)
      : w(width), h(height), rgba(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 4, 0) {}
  void set(int x, int y, const Rgb& c, std::uint8_t a = 255) {
    if (x < 0 || y < 0 || x >= w || y >= h) return;
    std::uint8_t* p = &rgba[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)) * 4];
    p[0] = c[0];
    p[1] = c[1];
    p[2] = c[2];
    p[3] = a;
  }
  void fill(int x0, int y0, int x1, int y1, const Rgb& c) {
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) set(x, y, c);
  }
  void text(int x, int y, const std::string& s, const Rgb& c) {
    for (const char ch : s) {
      if (const std::uint8_t* g = glyph(ch)) {
        for (int r = 0; r < 7; ++r)
          for (int col = 0; col < 5; ++col)
            if ((g[r] >> (4 - col)) & 1u) fill(x + col * kFontScale, y + r * kFontScale, x + (col + 1) * kFontScale,
                                               y + (r + 1) * kFontScale, c);
      }
      x += 6 * kFontScale;
    }
  }
};

std::string tickLabel(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

}  // namespace

int pngColourBarWidth() { return kBarPanelWidth; }

void writePng(const GridMap& map, const std::string& layer_name, const std::string& path, const PngOptions& options) {
  const Layer& layer = map.get(layer_name);
  const std::vector<Rgb> stops = colormapStops(options.colormap);
  require(options.scale >= 1 && options.scale <= 16, "PngOptions.scale must be in 1..16, got " + std::to_string(options.scale));
  require(!(std::isfinite(options.min) && std::isfinite(options.max)) || options.max > options.min,
          "PngOptions: max must be > min");
  require(!std::isinf(options.min) && !std::isinf(options.max), "PngOptions: min and max must be finite or NaN (auto)");
  double lo = options.min, hi = options.max;
  if (std::isnan(lo) || std::isnan(hi)) {
    double dmin = std::numeric_limits<double>::infinity(), dmax = -dmin;
    for (Eigen::Index i = 0; i < layer.size(); ++i) {
      const float v = layer.data()[i];
      if (!std::isfinite(v)) continue;
      dmin = std::min(dmin, static_cast<double>(v));
      dmax = std::max(dmax, static_cast<double>(v));
    }
    if (dmin > dmax) dmin = 0.0, dmax = 1.0;  // nothing known
    if (std::isnan(lo)) lo = dmin;
    if (std::isnan(hi)) hi = dmax;
    if (!(hi > lo)) hi = lo + 1.0;  // constant layer: any non-empty range shows it
  }
  const int s = options.scale;
  const int nx = map.cellsX(), ny = map.cellsY();
  const long map_w = static_cast<long>(nx) * s, map_h = static_cast<long>(ny) * s;
  require(map_w < 60000 && map_h < 60000, "writePng: picture of " + std::to_string(map_w) + " x " +
                                              std::to_string(map_h) + " pixels is too large (reduce scale)");
  const int w = static_cast<int>(map_w) + (options.colour_bar ? kBarPanelWidth : 0);
  const int h = options.colour_bar ? std::max(static_cast<int>(map_h), kMinHeight) : static_cast<int>(map_h);
  Canvas canvas(w, h);
  for (int py = 0; py < static_cast<int>(map_h); ++py) {
    const int iy = ny - 1 - py / s;  // north-up
    for (int px = 0; px < static_cast<int>(map_w); ++px) {
      const float v = layer(iy, px / s);
      if (std::isnan(v)) continue;  // transparent
      canvas.set(px, py, colourAt(stops, (static_cast<double>(v) - lo) / (hi - lo)));
    }
  }
  if (options.colour_bar) {
    const int x0 = static_cast<int>(map_w);
    const Rgb white{{255, 255, 255}}, black{{0, 0, 0}};
    canvas.fill(x0, 0, w, h, white);
    const int bar_x0 = x0 + 12, bar_x1 = bar_x0 + 20;
    const int bar_y0 = 12, bar_y1 = h - 12;  // top = max
    for (int y = bar_y0; y < bar_y1; ++y) {
      const double t = 1.0 - static_cast<double>(y - bar_y0) / static_cast<double>(bar_y1 - 1 - bar_y0);
      canvas.fill(bar_x0, y, bar_x1, y + 1, colourAt(stops, t));
    }
    canvas.fill(bar_x0 - 1, bar_y0 - 1, bar_x1 + 1, bar_y0, black);
    canvas.fill(bar_x0 - 1, bar_y1, bar_x1 + 1, bar_y1 + 1, black);
    canvas.fill(bar_x0 - 1, bar_y0, bar_x0, bar_y1, black);
    canvas.fill(bar_x1, bar_y0, bar_x1 + 1, bar_y1, black);
    constexpr int kTicks = 5;
    for (int k = 0; k < kTicks; ++k) {
      const double f = static_cast<double>(k) / (kTicks - 1);
      const int y = bar_y1 - 1 - static_cast<int>(std::lround(f * (bar_y1 - 1 - bar_y0)));
      canvas.fill(bar_x1, y, bar_x1 + 5, y + 1, black);
      canvas.text(bar_x1 + 8, y - 7 * kFontScale / 2, tickLabel(lo + f * (hi - lo)), black);
    }
  }

  registerGdal();
  QuietGdal quiet;
  GDALDriver* mem = GetGDALDriverManager()->GetDriverByName("MEM");
  GDALDriver* png = GetGDALDriverManager()->GetDriverByName("PNG");
  if (mem == nullptr || png == nullptr) throw IoError(path, "GDAL has no MEM or PNG driver");
  DatasetPtr ds(mem->Create("", w, h, 4, GDT_Byte, nullptr));
  if (!ds) throw IoError(path, "GDAL cannot create the in-memory image" + gdalMessage());
  const GDALColorInterp interp[4] = {GCI_RedBand, GCI_GreenBand, GCI_BlueBand, GCI_AlphaBand};
  for (int b = 0; b < 4; ++b) {
    GDALRasterBand* band = ds->GetRasterBand(b + 1);
    band->SetColorInterpretation(interp[b]);
    // Pixel-interleaved source: pixel spacing 4 bytes, line spacing 4 * w.
    if (band->RasterIO(GF_Write, 0, 0, w, h, canvas.rgba.data() + b, w, h, GDT_Byte, 4,
                       static_cast<GSpacing>(4) * w) != CE_None)
      throw IoError(path, "filling the image failed" + gdalMessage());
  }
  DatasetPtr out(png->CreateCopy(path.c_str(), ds.get(), FALSE, nullptr, nullptr, nullptr));
  if (!out) throw IoError(path, "GDAL cannot write the PNG" + gdalMessage());
}

}  // namespace sylva::mapping
