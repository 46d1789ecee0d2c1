// Stem footprints of the elevation mapper: circle fits to the bark of each stem just above
// the ground decide which cells are the stem's (docs/mapping_elevation.md, "Stem footprints").
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "elevation_detail.hpp"

namespace sylva::mapping::detail {

namespace {

/// The ground under each cell of a group's box (bw x bh cells from column bx0, row by0), from
/// which the fit's band and the hollow test's ground returns are measured: the lower envelope
/// of the cells' own ground under the slope repair_max_slope, min_k (g_k + s * |c - k|), where
/// g_k is a cell's low-band z if it is not a stem column, else the group's lowest ground.
/// A cell's low band is not always ground: a cell inside a stem that holds no ground return
/// (the inside of a stem standing on the ground returns none) but the bark of the stem higher
/// up, leaning or tapering over it, has its lowest cluster metres up. Measured from there,
/// that bark fell into the band and counted as ground returns inside the circle, and the fit
/// of a partly seen stem, whose unseen side such cells are, was refused. Ground that rises
/// faster than the slope limit between two cells is no forest floor the machine walks.
std::vector<float> fitGround(const ElevationMapperConfig& cfg, const std::vector<CellResult>& cells, float base,
                             int nx, int bx0, int by0, int bw, int bh) {
  std::vector<float> own(static_cast<std::size_t>(bw) * static_cast<std::size_t>(bh));
  for (int iy = 0; iy < bh; ++iy)
    for (int ix = 0; ix < bw; ++ix) {
      const CellResult& r = cells[static_cast<std::size_t>(by0 + iy) * static_cast<std::size_t>(nx) +
                                  static_cast<std::size_t>(bx0 + ix)];
      own[static_cast<std::size_t>(iy) * static_cast<std::size_t>(bw) + static_cast<std::size_t>(ix)] =
          (!r.column && !std::isnan(r.floor)) ? r.floor : base;
    }
  const double slope = cfg.repair_max_slope * cfg.resolution_m;  // per cell of distance
  std::vector<float> out(own.size());
  for (int iy = 0; iy < bh; ++iy)
    for (int ix = 0; ix < bw; ++ix) {
      double g = static_cast<double>(own[static_cast<std::size_t>(iy) * static_cast<std::size_t>(bw) + static_cast<std::size_t>(ix)]);
      for (int ky = 0; ky < bh; ++ky)
        for (int kx = 0; kx < bw; ++kx)
          g = std::min(g, static_cast<double>(own[static_cast<std::size_t>(ky) * static_cast<std::size_t>(bw) +
                                                   static_cast<std::size_t>(kx)]) +
                              slope * std::hypot(static_cast<double>(kx - ix), static_cast<double>(ky - iy)));
      out[static_cast<std::size_t>(iy) * static_cast<std::size_t>(bw) + static_cast<std::size_t>(ix)] = static_cast<float>(g);
    }
  return out;
}

}  // namespace

/// Stem footprints from circle fits (docs/mapping_elevation.md, "Stem footprints").
///  1. Stem cells (a chain from the cluster base reaching column_min_height_m) are grouped:
///     cells within 2 cells of each other (Chebyshev) are one group, so the bark ring of a stem
///     and its unseen inside form one group.
///  2. Per group (in parallel, each writing its own slot): the points of the group's box (+1
///     cell) within [min, max] stem_fit heights above the local ground are fitted with a circle
///     (PCL RANSAC + refinement); inliers are removed and the rest is fitted again (two stems
///     closer than 2 cells), up to 3 circles. A fit is kept with enough inliers, a wide enough
///     arc and its centre in the group's box.
///  3. Cells whose centre lies in a kept circle are stem cells (elevation: the cell's own
///     chain mean, or the group's); the group's other cells within 2 cells of the circle take
///     their low-band ground.
void fitStems(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
              const std::vector<std::uint8_t>& removed, std::vector<CellResult>& cells, StemCells& out,
              ElevationReport& rep) {
  const std::size_t n = f.cells();
  out.inside.assign(n, 0);
  out.decided.assign(n, 0);
  out.stem_z.assign(n, kNaN);
  const int nx = f.nx, ny = f.ny;
  auto id = [nx](int ix, int iy) { return static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix); };

  // 1. Groups by union-find over the stem cells (in cell order: deterministic).
  std::vector<std::uint32_t> stem_ids;
  std::vector<std::int32_t> slot(n, -1);
  for (std::size_t c = 0; c < n; ++c)
    if (cells[c].stem) {
      slot[c] = static_cast<std::int32_t>(stem_ids.size());
      stem_ids.push_back(static_cast<std::uint32_t>(c));
    }
  if (stem_ids.empty()) return;
  std::vector<std::uint32_t> parent(stem_ids.size());
  std::iota(parent.begin(), parent.end(), 0u);
  for (std::size_t k = 0; k < stem_ids.size(); ++k) {
    const int ix = static_cast<int>(stem_ids[k] % static_cast<std::uint32_t>(nx));
    const int iy = static_cast<int>(stem_ids[k] / static_cast<std::uint32_t>(nx));
    for (int dy = -2; dy <= 2; ++dy)
      for (int dx = -2; dx <= 2; ++dx) {
        const int jx = ix + dx, jy = iy + dy;
        if (jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
        const std::int32_t o = slot[id(jx, jy)];
        if (o < 0) continue;
        const std::uint32_t ra = findRoot(parent, static_cast<std::uint32_t>(k));
        const std::uint32_t rb = findRoot(parent, static_cast<std::uint32_t>(o));
        if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb);
      }
  }
  struct Group {
    std::vector<std::uint32_t> cells;
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    float base = kInf;
    bool too_wide = false;
    std::vector<detail::CircleFit> fits;
  };
  std::vector<Group> groups;
  std::vector<std::int32_t> group_of(stem_ids.size(), -1);
  for (std::size_t k = 0; k < stem_ids.size(); ++k) {
    const std::uint32_t r = findRoot(parent, static_cast<std::uint32_t>(k));
    if (group_of[r] < 0) {
      group_of[r] = static_cast<std::int32_t>(groups.size());
      groups.emplace_back();
      groups.back().x0 = nx;
      groups.back().y0 = ny;
      groups.back().x1 = -1;
      groups.back().y1 = -1;
    }
    Group& g = groups[static_cast<std::size_t>(group_of[r])];
    const std::uint32_t c = stem_ids[k];
    const int ix = static_cast<int>(c % static_cast<std::uint32_t>(nx)), iy = static_cast<int>(c / static_cast<std::uint32_t>(nx));
    g.cells.push_back(c);
    g.x0 = std::min(g.x0, ix), g.y0 = std::min(g.y0, iy), g.x1 = std::max(g.x1, ix), g.y1 = std::max(g.y1, iy);
    if (!std::isnan(cells[c].floor)) g.base = std::min(g.base, cells[c].floor);
  }
  rep.stem_groups = groups.size();
  // A group wider than a stem can be is no stem cross-section (a row of stems, a thicket, a
  // rock face): its cells keep the per-cell test. This also bounds what a fit reads and
  // decides, so that a tile decides a group as the whole map does (stemGroupMaxCells).
  const int max_cells = stemGroupMaxCells(cfg);
  for (Group& g : groups)
    if (g.x1 - g.x0 + 1 > max_cells || g.y1 - g.y0 + 1 > max_cells) {
      g.too_wide = true;
      ++rep.stem_groups_too_wide;
    }

  // 2. Fits, in parallel over groups.
  const float h_lo = static_cast<float>(cfg.stem_fit_min_height_m), h_hi = static_cast<float>(cfg.stem_fit_max_height_m);
  const auto min_inliers = static_cast<std::size_t>(cfg.stem_fit_min_inliers);
  const double min_arc = cfg.stem_fit_min_arc_deg * M_PI / 180.0;
  const double res = f.res;
  tbb::parallel_for(std::size_t{0}, groups.size(), [&](std::size_t gi) {
    Group& g = groups[gi];
    if (std::isinf(g.base) || g.too_wide) return;
    std::vector<float> xy, low;  // band returns; returns below the band (ground level)
    const int bx0 = std::max(0, g.x0 - 1), by0 = std::max(0, g.y0 - 1);
    const int bw = std::min(nx - 1, g.x1 + 1) - bx0 + 1, bh = std::min(ny - 1, g.y1 + 1) - by0 + 1;
    const std::vector<float> ground = fitGround(cfg, cells, g.base, nx, bx0, by0, bw, bh);
    for (int iy = by0; iy < by0 + bh; ++iy)
      for (int ix = bx0; ix < bx0 + bw; ++ix) {
        const std::size_t c = id(ix, iy);
        const CompactPoint* p = b.points.data() + b.start[c];
        for (std::uint32_t i = 0; i < b.count[c]; ++i) {
          if (!removed.empty() && removed[b.start[c] + i]) continue;
          const float h = p[i].z - ground[static_cast<std::size_t>(iy - by0) * static_cast<std::size_t>(bw) +
                                          static_cast<std::size_t>(ix - bx0)];
          if (h < h_lo) {
            low.push_back(p[i].x);
            low.push_back(p[i].y);
          }
          if (h < h_lo || h > h_hi) continue;
          xy.push_back(p[i].x);
          xy.push_back(p[i].y);
        }
      }
    const double ex0 = f.cellEdgeX(g.x0 - 1), ey0 = f.cellEdgeY(g.y0 - 1), ex1 = f.cellEdgeX(g.x1 + 2),
                 ey1 = f.cellEdgeY(g.y1 + 2);
    for (int attempt = 0; attempt < 3 && xy.size() / 2 >= min_inliers; ++attempt) {
      detail::CircleFit fit = detail::fitCircle2d(xy, cfg.stem_fit_tolerance_m, cfg.stem_min_radius_m,
                                                  cfg.stem_max_radius_m, min_inliers, 200);
      if (!fit.ok || fit.arc_coverage_rad + 1e-9 < min_arc || fit.cx < ex0 || fit.cx > ex1 || fit.cy < ey0 ||
          fit.cy > ey1)
        break;
      // A scanned stem is hollow: no return comes from inside the bark. Foliage (a bush or a
      // low crown against a stem) also holds circles of 15 points within 3 cm, but it has
      // returns inside them too. Allowed: a tenth of the inliers (noise, a branch stub).
      const double hollow = fit.r - 2.0 * cfg.stem_fit_tolerance_m;
      std::size_t interior = 0;
      for (std::size_t i = 0; i < xy.size() / 2; ++i)
        interior += std::hypot(static_cast<double>(xy[2 * i]) - fit.cx, static_cast<double>(xy[2 * i + 1]) - fit.cy) < hollow;
      // Nor does the ground inside a stem return anything: a circle over ground returns is a
      // false fit (an arc of bark and bush points fitted this way can cover tens of ground cells
      // beside a stem at its height).
      for (std::size_t i = 0; i < low.size() / 2; ++i)
        interior += std::hypot(static_cast<double>(low[2 * i]) - fit.cx, static_cast<double>(low[2 * i + 1]) - fit.cy) < hollow;
      if (static_cast<double>(interior) > cfg.stem_fit_max_interior_fraction * static_cast<double>(fit.inliers)) break;
      // Remove the inliers and look for a second stem in the rest.
      std::vector<std::uint8_t> drop(xy.size() / 2, 0);
      for (std::uint32_t i : fit.inlier_index) drop[i] = 1;
      std::vector<float> rest;
      for (std::size_t i = 0; i < drop.size(); ++i)
        if (!drop[i]) {
          rest.push_back(xy[2 * i]);
          rest.push_back(xy[2 * i + 1]);
        }
      xy.swap(rest);
      fit.inlier_index.clear();
      g.fits.push_back(std::move(fit));
    }
  });

  // 3. Cells, sequentially in group order.
  for (const Group& g : groups) {
    if (g.fits.empty()) continue;
    std::vector<std::size_t> touched;
    for (const detail::CircleFit& fit : g.fits) {
      const double reach = fit.r + 2.0 * res;
      const auto lx = static_cast<double>(f.lattice_x), ly = static_cast<double>(f.lattice_y);
      const int x0 = static_cast<int>(std::max(0.0, std::floor((fit.cx - reach) / res) - lx));
      const int x1 = static_cast<int>(std::min(nx - 1.0, std::floor((fit.cx + reach) / res) - lx));
      const int y0 = static_cast<int>(std::max(0.0, std::floor((fit.cy - reach) / res) - ly));
      const int y1 = static_cast<int>(std::min(ny - 1.0, std::floor((fit.cy + reach) / res) - ly));
      for (int iy = y0; iy <= y1; ++iy)
        for (int ix = x0; ix <= x1; ++ix) {
          const double d = std::hypot(f.cellEdgeX(ix + 0.5) - fit.cx, f.cellEdgeY(iy + 0.5) - fit.cy);
          if (d > reach) continue;
          const std::size_t c = id(ix, iy);
          if (!out.decided[c]) touched.push_back(c);
          out.decided[c] = 1;
          if (d <= fit.r) out.inside[c] = 1;
        }
      StemFootprint sf;
      sf.center_m = Eigen::Vector2d(f.origin_x + fit.cx, f.origin_y + fit.cy);
      sf.radius_m = fit.r;
      sf.base_z_m = static_cast<double>(g.base) + f.z_ref;
      sf.inliers = fit.inliers;
      sf.rms_m = fit.rms_m;
      sf.arc_deg = fit.arc_coverage_rad * 180.0 / M_PI;
      rep.stems.push_back(sf);
    }
    rep.stems_fitted += g.fits.size();
    // The group's stem height: mean chain height of its stem cells inside the fits.
    double sum = 0.0, sum_all = 0.0;
    std::size_t cnt = 0, cnt_all = 0;
    for (std::uint32_t c : g.cells) {
      sum_all += static_cast<double>(cells[c].stem_z);
      ++cnt_all;
      if (out.inside[c]) {
        sum += static_cast<double>(cells[c].stem_z);
        ++cnt;
      }
    }
    const float group_z = static_cast<float>(cnt > 0 ? sum / static_cast<double>(cnt) : sum_all / static_cast<double>(cnt_all));
    for (std::size_t c : touched) {
      CellResult& r = cells[c];
      if (out.inside[c]) {
        const float z = r.stem ? r.stem_z : group_z;
        out.stem_z[c] = z;
        if (!std::isnan(r.elev_raw)) {
          r.column = true;
          r.elev_raw = z;
        }
        r.stem = true;
        r.stem_z = z;
        ++rep.stem_cells;
      } else if (r.stem || r.column) {
        if (r.column) r.elev_raw = r.floor;
        rep.stem_side_cells += r.column;
        r.column = false;
        r.stem = false;
      }
    }
  }
}

/// After the repair: inside cells without data or left floating take the stem height.
void applyStemInside(const StemCells& s, std::vector<float>& elevation, std::vector<std::uint8_t>& state,
                     ElevationReport& rep) {
  for (std::size_t c = 0; c < s.inside.size(); ++c) {
    if (!s.inside[c]) continue;
    if (state[c] == kEmpty || state[c] == kFloating) {
      if (state[c] == kFloating) --rep.repaired_cells;
      elevation[c] = s.stem_z[c];
      state[c] = kHoleFilled;
    } else if (state[c] == kKept || state[c] == kSupported || state[c] == kSparse) {
      elevation[c] = s.stem_z[c];
    }
  }
}

}  // namespace sylva::mapping::detail
