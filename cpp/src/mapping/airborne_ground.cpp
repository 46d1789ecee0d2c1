// Ground of airborne scans: the simple morphological filter (SMRF, Pingel, Clarke and McBride
// 2013, the ground filter of PDAL's filters.smrf) on the map's own cells, then the cells
// without a ground return interpolated from the ground cells around them
// (docs/mapping_elevation.md, "Airborne ground"). From above, most 1 m cells of a forest hold
// no ground return at all, only crown or shrub returns; their lowest return is vegetation, and
// the floating-cell repair of ground-based scans cannot tell a shrub a metre from a ground
// return from a 45 degree slope. The morphological filter looks at the lowest surface over
// growing windows instead: vegetation is a bump narrower than the window and higher than the
// terrain's slope allows over it.
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "elevation_detail.hpp"

namespace sylva::mapping::detail {

namespace {

/// Sliding minimum (or maximum) over windows [i - k, i + k] of the n values in[i * stride],
/// written to out[0 .. n), outside values taken as the identity (van Herk / Gil-Werman: three
/// comparisons a value whatever k). Exact: min and max do no arithmetic.
template <bool kMax>
void slide(const float* in, std::ptrdiff_t stride, int n, int k, float* out, std::vector<float>& g,
           std::vector<float>& h) {
  const float identity = kMax ? -kInf : kInf;
  auto pick = [](float a, float b) { return kMax ? std::max(a, b) : std::min(a, b); };
  const int w = 2 * k + 1;
  const int padded = ((n + 2 * k + w - 1) / w) * w;
  g.assign(static_cast<std::size_t>(padded), identity);
  for (int i = 0; i < n; ++i) g[static_cast<std::size_t>(i + k)] = in[static_cast<std::ptrdiff_t>(i) * stride];
  h = g;
  for (int i = 1; i < padded; ++i)
    if (i % w != 0) g[static_cast<std::size_t>(i)] = pick(g[static_cast<std::size_t>(i)], g[static_cast<std::size_t>(i - 1)]);
  for (int i = padded - 2; i >= 0; --i)
    if ((i + 1) % w != 0) h[static_cast<std::size_t>(i)] = pick(h[static_cast<std::size_t>(i)], h[static_cast<std::size_t>(i + 1)]);
  // Value i's window is padded positions [i, i + 2k]: the suffix of its first block and the
  // prefix of its last.
  for (int i = 0; i < n; ++i) out[i] = pick(h[static_cast<std::size_t>(i)], g[static_cast<std::size_t>(i + 2 * k)]);
}

/// Sliding minimum (or maximum) along y of every column at once, in place: the same
/// van Herk / Gil-Werman recurrences as slide(), run over whole rows, so the memory is read
/// in order (a column read at a stride of nx floats misses the cache on every value).
template <bool kMax>
void slideColumns(std::vector<float>& z, int nx, int ny, int k, SquareScratch& s) {
  const float identity = kMax ? -kInf : kInf;
  auto pick = [](float a, float b) { return kMax ? std::max(a, b) : std::min(a, b); };
  const int w = 2 * k + 1;
  const int padded = ((ny + 2 * k + w - 1) / w) * w;
  const std::size_t row = static_cast<std::size_t>(nx);
  std::vector<float>& g = s.g;
  std::vector<float>& h = s.h;
  g.resize(static_cast<std::size_t>(padded) * row);
  h.resize(g.size());
  // Padded row i holds z's row i - k (identity outside); each recurrence reads the rows
  // straight from z instead of a padded copy, one pass over the memory each.
  auto source = [&](int i) -> const float* {
    const int iy = i - k;
    return iy >= 0 && iy < ny ? z.data() + static_cast<std::size_t>(iy) * row : nullptr;
  };
  for (int i = 0; i < padded; ++i) {
    float* gi = g.data() + static_cast<std::size_t>(i) * row;
    const float* zi = source(i);
    if (i % w == 0) {
      if (zi) std::copy(zi, zi + row, gi);
      else std::fill(gi, gi + row, identity);
    } else {
      const float* gp = gi - row;
      if (zi) for (std::size_t x = 0; x < row; ++x) gi[x] = pick(zi[x], gp[x]);
      else std::copy(gp, gp + row, gi);
    }
  }
  for (int i = padded - 1; i >= 0; --i) {
    float* hi = h.data() + static_cast<std::size_t>(i) * row;
    const float* zi = source(i);
    if ((i + 1) % w == 0) {
      if (zi) std::copy(zi, zi + row, hi);
      else std::fill(hi, hi + row, identity);
    } else {
      const float* hn = hi + row;
      if (zi) for (std::size_t x = 0; x < row; ++x) hi[x] = pick(zi[x], hn[x]);
      else std::copy(hn, hn + row, hi);
    }
  }
  for (int i = 0; i < ny; ++i) {
    const float* hi = h.data() + static_cast<std::size_t>(i) * row;
    const float* gi = g.data() + static_cast<std::size_t>(i + 2 * k) * row;
    float* zi = z.data() + static_cast<std::size_t>(i) * row;
    for (std::size_t x = 0; x < row; ++x) zi[x] = pick(hi[x], gi[x]);
  }
}

/// Min (kMax = false) or max filter over the (2k+1) x (2k+1) square, separably.
template <bool kMax>
void squareFilter(std::vector<float>& z, int nx, int ny, int k, SquareScratch& s) {
  s.line.resize(static_cast<std::size_t>(nx));
  for (int iy = 0; iy < ny; ++iy) {
    float* r = z.data() + static_cast<std::ptrdiff_t>(iy) * nx;
    slide<kMax>(r, 1, nx, k, s.line.data(), s.row_g, s.row_h);
    std::copy(s.line.begin(), s.line.begin() + nx, r);
  }
  slideColumns<kMax>(z, nx, ny, k, s);
}

}  // namespace

/// Morphological opening of the surface z (NaN = no data) by the (2k+1)^2 square, into e:
/// erosion with the missing cells as infinitely high, dilation over the eroded values that
/// exist, and the missing cells missing again. That is the opening of the surface's subgraph
/// with the missing columns full, so openings by growing squares form a granulometry: opening
/// the opened surface by the next square equals opening the original by it, and the opening
/// by the square of radius k at a cell depends on the surface within 2k cells.
void openSquare(const std::vector<float>& z, int nx, int ny, int k, std::vector<float>& e, SquareScratch& s) {
  openSquareIn(z, nx, CellBox::whole(nx, ny), k, e, s);
}

void openSquareIn(const std::vector<float>& z, int nx, const CellBox& box, int k, std::vector<float>& e,
                  SquareScratch& s) {
  const int w = box.width(), h = box.height();
  const auto row = static_cast<std::size_t>(std::max(0, w));
  e.resize(row * static_cast<std::size_t>(std::max(0, h)));
  if (e.empty()) return;
  // The box's cells of z, row by row (the first pass reads them where they lie: no copy).
  auto zRow = [&](int iy) {
    return z.data() + static_cast<std::size_t>(box.y0 + iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(box.x0);
  };
  for (int iy = 0; iy < h; ++iy) {
    const float* zr = zRow(iy);
    float* er = e.data() + static_cast<std::size_t>(iy) * row;
    for (std::size_t x = 0; x < row; ++x) er[x] = std::isnan(zr[x]) ? kInf : zr[x];
  }
  squareFilter<false>(e, w, h, k, s);
  for (float& v : e)
    if (v == kInf) v = -kInf;
  squareFilter<true>(e, w, h, k, s);
  for (int iy = 0; iy < h; ++iy) {
    const float* zr = zRow(iy);
    float* er = e.data() + static_cast<std::size_t>(iy) * row;
    for (std::size_t x = 0; x < row; ++x)
      if (std::isnan(zr[x]) || er[x] == -kInf) er[x] = kNaN;
  }
}

namespace {

/// The cells of `box` of the grid z (nx columns), row by row, into out.
void copyBox(const std::vector<float>& z, int nx, const CellBox& box, std::vector<float>& out) {
  const auto w = static_cast<std::size_t>(std::max(0, box.width()));
  out.resize(w * static_cast<std::size_t>(std::max(0, box.height())));
  for (int iy = box.y0; iy < box.y1; ++iy)
    std::copy_n(z.data() + static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(box.x0), w,
                out.data() + static_cast<std::size_t>(iy - box.y0) * w);
}

/// Closing by the 3 x 3 square (the low outliers' test): -opening(-z).
std::vector<float> close3(const std::vector<float>& z, int nx, int ny) {
  std::vector<float> neg(z.size());
  for (std::size_t c = 0; c < z.size(); ++c) neg[c] = -z[c];
  std::vector<float> o;
  SquareScratch scratch;
  openSquare(neg, nx, ny, 1, o, scratch);
  for (float& v : o) v = -v;
  return o;
}

/// The least-squares plane z = a + b x + c y through n points, given their sums (x, y in
/// cells from the origin), evaluated at the origin; `fallback` where the positions do not
/// determine a plane: fewer than 3, or spread over less than about a cell in some direction
/// (the determinant of their position covariance below 0.05 cell^4; points spread evenly
/// over one cell give 0.007, over 3 x 3 cells 0.4), where a plane would extrapolate noise.
double planeAtOrigin(double n, double sx, double sy, double sxx, double sxy, double syy, double sz, double sxz,
                     double syz, double fallback) {
  const double mx = sx / n, my = sy / n, mz = sz / n;
  const double cxx = sxx / n - mx * mx, cxy = sxy / n - mx * my, cyy = syy / n - my * my;
  const double cxz = sxz / n - mx * mz, cyz = syz / n - my * mz;
  const double det = cxx * cyy - cxy * cxy;
  if (!(n >= 3) || !(det > 0.05)) return fallback;
  const double b = (cyy * cxz - cxy * cyz) / det, c = (cxx * cyz - cxy * cxz) / det;
  return mz - b * mx - c * my;
}

/// Interpolates the cells `wanted` from the cells whose value is known: a least-squares plane
/// through the known cells of the smallest square window (radius 1 .. max_cells) holding at
/// least kMinKnown of them, evaluated at the cell's centre; their mean where the plane is not
/// determined (collinear cells). Cells with no window of enough known cells stay NaN. Reads
/// only `known` values, so the result at a cell depends on the cells within max_cells.
constexpr int kMinKnown = 6;

std::vector<float> interpolatePlanes(const std::vector<float>& value, const std::vector<std::uint8_t>& wanted, int nx,
                                     int ny, int max_cells) {
  std::vector<float> out = value;
  // Summed-area table of the known cells, to find each window radius in O(1).
  std::vector<std::int32_t> sat(static_cast<std::size_t>(nx + 1) * static_cast<std::size_t>(ny + 1), 0);
  auto at = [nx](int x, int y) { return static_cast<std::size_t>(y) * static_cast<std::size_t>(nx + 1) + static_cast<std::size_t>(x); };
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      const bool k = !std::isnan(value[static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix)]);
      sat[at(ix + 1, iy + 1)] = sat[at(ix, iy + 1)] + sat[at(ix + 1, iy)] - sat[at(ix, iy)] + (k ? 1 : 0);
    }
  auto count = [&](int x0, int y0, int x1, int y1) {  // inclusive box, clipped
    x0 = std::max(x0, 0), y0 = std::max(y0, 0), x1 = std::min(x1, nx - 1), y1 = std::min(y1, ny - 1);
    return sat[at(x1 + 1, y1 + 1)] - sat[at(x0, y1 + 1)] - sat[at(x1 + 1, y0)] + sat[at(x0, y0)];
  };
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix);
      if (!wanted[c] || !std::isnan(value[c])) continue;
      int r = 1;
      while (r <= max_cells && count(ix - r, iy - r, ix + r, iy + r) < kMinKnown) ++r;
      if (r > max_cells) continue;
      // Moments about the cell (integer cell offsets) and about the window's first value.
      double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0, sz = 0, sxz = 0, syz = 0;
      double z0 = std::numeric_limits<double>::quiet_NaN();
      for (int jy = std::max(0, iy - r); jy <= std::min(ny - 1, iy + r); ++jy)
        for (int jx = std::max(0, ix - r); jx <= std::min(nx - 1, ix + r); ++jx) {
          const float v = value[static_cast<std::size_t>(jy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(jx)];
          if (std::isnan(v)) continue;
          if (std::isnan(z0)) z0 = static_cast<double>(v);
          const double x = jx - ix, y = jy - iy, z = static_cast<double>(v) - z0;
          n += 1, sx += x, sy += y, sxx += x * x, sxy += x * y, syy += y * y, sz += z, sxz += x * z, syz += y * z;
        }
      out[c] = static_cast<float>(z0 + planeAtOrigin(n, sx, sy, sxx, sxy, syy, sz, sxz, syz, sz / n));
    }
  return out;
}

}  // namespace

void smrfGround(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
                const std::vector<std::uint8_t>& removed, const std::vector<CellResult>& cells,
                std::vector<float>& elevation, std::vector<std::uint8_t>& state, ElevationReport& rep) {
  const int nx = f.nx, ny = f.ny;
  const std::size_t n = f.cells();
  const double res = f.res;
  // 1. The lowest surface: each cell's lowest filtered return.
  std::vector<float> z0(n);
  for (std::size_t c = 0; c < n; ++c) z0[c] = cells[c].min_z;
  // 2. Low outliers (a multipath return below the ground): more than smrf_low_outlier_m below
  // the 3 x 3 closing, as PDAL runs the filter on the inverted surface (slope 5, window 1).
  std::vector<std::uint8_t> object(n, 0);
  {
    const std::vector<float> closed = close3(z0, nx, ny);
    const float low = static_cast<float>(5.0 * res);
    for (std::size_t c = 0; c < n; ++c)
      if (!std::isnan(z0[c]) && closed[c] - z0[c] > low) object[c] = 2;
  }
  // 3. Openings by squares of radius k = 1 .. K cells: a cell whose lowest surface drops by
  // more than slope * k * res from radius k - 1 to k is an object: a bump narrower than the
  // window and steeper than the terrain may be. The openings by squares form a granulometry
  // (openSquare), so the opening by k of the surface is the opening by k of its opening by
  // k - 1: each is computed straight from the surface, and only over the cells within 2k of
  // the object flags' box (Frame::openings_box; the whole map by default), which is all that
  // its value there reads (test: SmrfOpenings.AreAGranulometryAndReadTwiceTheirRadius). The
  // flags outside that box are not computed (only the low outliers').
  const int windows = static_cast<int>(std::ceil(cfg.smrf_window_m / res - 1e-9));
  const float slope = static_cast<float>(cfg.smrf_slope);
  {
    const CellBox& ob = f.openings_box;
    // The lowest surface without the low outliers, which take no part (and are objects, so
    // the provisional terrain below does not read them either).
    std::vector<float>& surface = z0;
    std::vector<float> open;
    SquareScratch scratch;
    for (std::size_t c = 0; c < n; ++c)
      if (object[c]) surface[c] = kNaN;
    // The opening by k - 1 over the flags' box (the surface itself for k = 1).
    const auto bw = static_cast<std::size_t>(ob.width());
    std::vector<float> prev;
    copyBox(surface, nx, ob, prev);
    for (int k = 1; k <= windows && !prev.empty(); ++k) {
      const CellBox d = ob.grown(2 * k, nx, ny);
      const auto dw = static_cast<std::size_t>(d.width());
      openSquareIn(surface, nx, d, k, open, scratch);
      const float threshold = slope * static_cast<float>(k * res);
      for (int iy = ob.y0; iy < ob.y1; ++iy) {
        float* pr = prev.data() + static_cast<std::size_t>(iy - ob.y0) * bw;
        const float* op = open.data() + static_cast<std::size_t>(iy - d.y0) * dw + static_cast<std::size_t>(ob.x0 - d.x0);
        std::uint8_t* ob_row = object.data() + static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ob.x0);
        for (std::size_t x = 0; x < bw; ++x) {
          if (!std::isnan(pr[x]) && pr[x] - op[x] > threshold && !ob_row[x]) ob_row[x] = 1;
          pr[x] = op[x];
        }
      }
    }
  }
  // 4. Provisional terrain: the lowest surface of the ground cells, the other cells
  // interpolated from them; over the box of every other result (Frame::full_box) only.
  const CellBox& full = f.full_box;
  const int reach = cellsWithin(cfg.repair_fill_max_m, res);
  std::vector<float> ground_surface(n, kNaN);
  std::vector<std::uint8_t> in_full(n, 0);
  for (int iy = full.y0; iy < full.y1; ++iy)
    std::fill_n(in_full.data() + static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(full.x0),
                static_cast<std::size_t>(full.width()), std::uint8_t{1});
  for (std::size_t c = 0; c < n; ++c)
    if (!object[c]) ground_surface[c] = z0[c];
  const std::vector<float> provisional = interpolatePlanes(ground_surface, in_full, nx, ny, reach);
  // 5. Its slope (central differences where both neighbours exist, else one-sided).
  auto pz = [&](int ix, int iy) {
    return provisional[static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix)];
  };
  auto gradient = [&](int ix, int iy, int dx, int dy) -> float {
    const int ax = ix - dx, ay = iy - dy, bx = ix + dx, by = iy + dy;
    const bool a_ok = ax >= 0 && ay >= 0 && !std::isnan(pz(ax, ay));
    const bool b_ok = bx < nx && by < ny && !std::isnan(pz(bx, by));
    if (a_ok && b_ok) return (pz(bx, by) - pz(ax, ay)) / static_cast<float>(2.0 * res);
    if (b_ok) return (pz(bx, by) - pz(ix, iy)) / static_cast<float>(res);
    if (a_ok) return (pz(ix, iy) - pz(ax, ay)) / static_cast<float>(res);
    return 0.0f;
  };
  // 6. Ground returns: within smrf_threshold_m + smrf_scalar * slope * res of the provisional
  // terrain, bilinearly interpolated at the return (the threshold grows on steep ground, where
  // a small horizontal error is a large vertical one). Of those, a cell keeps the ground layer:
  // the returns within low_band_m of its lowest residual. The threshold admits low vegetation
  // (it must allow for the noise and the slope); the band about the terrain's own trend keeps
  // the ground layer alone, however steep the cell.
  const float t0 = static_cast<float>(cfg.smrf_threshold_m), scalar = static_cast<float>(cfg.smrf_scalar);
  std::vector<std::uint64_t> first(n + 1, 0);  // ground-layer returns of cell c: kept[first[c] .. first[c + 1])
  std::vector<CompactPoint> kept;
  std::vector<std::pair<double, CompactPoint>> residual;  // (residual, return) of a cell's ground returns
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix);
      first[c] = kept.size();
      if (!in_full[c] || cells[c].count == 0 || std::isnan(provisional[c])) continue;
      const float gx = gradient(ix, iy, 1, 0), gy = gradient(ix, iy, 0, 1);
      // In a cell the openings took as an object, the lowest return is the object's, so a
      // return is ground only where the provisional terrain comes within the smallest object
      // height the openings detect (slope * res, radius 1) of it: the flag was wrong there.
      const float limit = object[c] ? slope * static_cast<float>(res)
                                    : t0 + scalar * static_cast<float>(res) * std::sqrt(gx * gx + gy * gy);
      const double x_centre = f.cellEdgeX(ix + 0.5), y_centre = f.cellEdgeY(iy + 0.5);
      residual.clear();
      const CompactPoint* p = b.points.data() + b.start[c];
      for (std::uint32_t i = 0; i < b.count[c]; ++i) {
        if (!removed.empty() && removed[b.start[c] + i]) continue;
        // Bilinear between the provisional heights of the cell and of its neighbours towards
        // the return (the cell's own where a neighbour has none).
        const double u = (static_cast<double>(p[i].x) - x_centre) / res, v = (static_cast<double>(p[i].y) - y_centre) / res;
        const int sx = u < 0.0 ? -1 : 1, sy = v < 0.0 ? -1 : 1;
        const double au = std::fabs(u), av = std::fabs(v);
        const bool in_x = ix + sx >= 0 && ix + sx < nx, in_y = iy + sy >= 0 && iy + sy < ny;
        const float p00 = provisional[c];
        const double z00 = p00;
        const double z10 = in_x && !std::isnan(pz(ix + sx, iy)) ? pz(ix + sx, iy) : p00;
        const double z01 = in_y && !std::isnan(pz(ix, iy + sy)) ? pz(ix, iy + sy) : p00;
        const double z11 = in_x && in_y && !std::isnan(pz(ix + sx, iy + sy)) ? pz(ix + sx, iy + sy) : p00;
        const double terrain = (1 - au) * (1 - av) * z00 + au * (1 - av) * z10 + (1 - au) * av * z01 + au * av * z11;
        const double r = static_cast<double>(p[i].z) - terrain;
        // Below the provisional terrain is ground unless it is a low outlier's depth below.
        if (r <= static_cast<double>(limit) && r >= -5.0 * res) residual.emplace_back(r, p[i]);
      }
      if (residual.empty()) continue;
      double r_min = residual.front().first;
      for (const auto& rp : residual) r_min = std::min(r_min, rp.first);
      for (const auto& rp : residual)
        if (rp.first <= r_min + cfg.low_band_m) kept.push_back(rp.second);
      rep.ground_returns += residual.size();
    }
  first[n] = kept.size();
  for (std::size_t c = 0; c < n; ++c) rep.object_cells += object[c] != 0;
  // 7. The terrain at each cell's centre: the least-squares plane through the ground layer of
  // the cell and its 8 neighbours, so that neither the few returns' positions in the cell nor
  // their noise make steps between cells (their mean where the plane is not determined).
  elevation.assign(n, kNaN);
  state.assign(n, kEmpty);
  std::vector<std::uint8_t> wanted(n, 0);
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix);
      if (!in_full[c] || cells[c].count == 0) continue;
      if (first[c] == first[c + 1]) {
        wanted[c] = 1;
        continue;
      }
      const double x_centre = f.cellEdgeX(ix + 0.5), y_centre = f.cellEdgeY(iy + 0.5);
      const double z_ref = static_cast<double>(kept[first[c]].z);
      double m = 0, sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0, sz = 0, sxz = 0, syz = 0, own = 0;
      std::uint64_t own_n = 0;
      for (int jy = std::max(0, iy - 1); jy <= std::min(ny - 1, iy + 1); ++jy)
        for (int jx = std::max(0, ix - 1); jx <= std::min(nx - 1, ix + 1); ++jx) {
          const std::size_t o = static_cast<std::size_t>(jy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(jx);
          for (std::uint64_t i = first[o]; i < first[o + 1]; ++i) {
            const double x = (static_cast<double>(kept[i].x) - x_centre) / res, y = (static_cast<double>(kept[i].y) - y_centre) / res;
            const double z = static_cast<double>(kept[i].z) - z_ref;
            m += 1, sx += x, sy += y, sxx += x * x, sxy += x * y, syy += y * y, sz += z, sxz += x * z, syz += y * z;
            if (o == c) own += z, ++own_n;
          }
        }
      elevation[c] = static_cast<float>(z_ref + planeAtOrigin(m, sx, sy, sxx, sxy, syy, sz, sxz, syz, own / static_cast<double>(own_n)));
      state[c] = kKept;
    }
  // 8. Cells that hold returns but none of the ground: the ground interpolated from the
  // ground cells within repair_fill_max_m (their vegetation is not terrain). Cells without
  // returns stay unknown here (water, occlusion); the hole filling closes the small ones.
  const std::vector<float> filled = interpolatePlanes(elevation, wanted, nx, ny, reach);
  for (std::size_t c = 0; c < n; ++c) {
    if (!wanted[c]) continue;
    state[c] = kFloating;
    elevation[c] = filled[c];
    ++rep.repaired_cells;
  }
}

}  // namespace sylva::mapping::detail
