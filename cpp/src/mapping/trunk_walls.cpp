// Walls of the elevation mapper: a vertical run of returns that rises from the ground through
// the cell by at least wall_min_own_height_m and, through the cell and its 8 neighbours, by at
// least column_min_height_m (a trunk's bark, seen side-on) makes its cell an obstacle, and so
// does every cell such walls enclose (a trunk's inside), whatever ground the cell was given.
// The ground estimate, the sparse-ground rule and the repairs decide a cell's *height*; they
// may rightly put the ground there (a scanner that samples surfaces uniformly returns ground
// under and beside the bark), and a trunk must not vanish from the occupancy because of it.
// docs/mapping_elevation.md, step 11.
#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "elevation_detail.hpp"

namespace sylva::mapping::detail {

namespace {

/// A vertical run of a cell's returns (gaps <= column_max_gap_m), z relative to Frame::z_ref.
struct Segment {
  std::uint32_t cell;
  float base, top;
};

}  // namespace

int leanChainCells(const ElevationMapperConfig& cfg) {
  return static_cast<int>(std::ceil(cfg.column_min_height_m * std::tan(cfg.wall_max_lean_deg * M_PI / 180.0) /
                                    cfg.resolution_m - 1e-9)) + 1;
}

/// Leaning trunks (step 1b). The bark of a stem leaning by theta crosses a column of width w over
/// only w / tan(theta) of height (0.27 m for 0.1 m cells at 20 deg), so no single column holds the
/// run of wall_min_own_height_m that step 1 asks for, and the stem's breast-height section stands
/// beside its base. Its runs form a staircase instead: the run of each column starts where the
/// run of the column next to it (towards the base) ends. A chain of such runs through
/// 8-neighbours, each starting above the previous one's base, within column_max_gap_m of its top
/// and ending higher, from a run that starts at the ground to one that ends column_min_height_m
/// above it, is a trunk: its cells are walls. A vertical trunk's run ends metres up, so nothing
/// continues from it at the ground; a shrub's runs start near the ground side by side and
/// never climb 2 m. Chains are at most leanChainCells() long (column_min_height_m * tan of
/// wall_max_lean_deg), so the stage reads a bounded neighbourhood.
void markLeaningTrunks(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
                       const std::vector<std::uint8_t>& removed, const std::vector<CellResult>& cells,
                       std::vector<std::uint8_t>& leaning) {
  const int nx = f.nx, ny = f.ny;
  const std::size_t n = f.cells();
  leaning.assign(n, 0);
  const float gap = static_cast<float>(cfg.column_max_gap_m), height = static_cast<float>(cfg.column_min_height_m);
  // A column crossed by the bark of a stem leaning by up to wall_max_lean_deg holds at least
  // res / tan(lean) of it; half of that allows for a chord of the column only partly crossed.
  const float own = static_cast<float>(0.5 * f.res / std::tan(cfg.wall_max_lean_deg * M_PI / 180.0));
  // 3 x 3 lowest return: the ground of the chain's first run (as in step 1).
  std::vector<float> ground(n, kNaN);
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      float g = kInf;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int jx = ix + dx, jy = iy + dy;
          if (jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
          const float z = cells[static_cast<std::size_t>(jy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(jx)].min_z;
          if (!std::isnan(z)) g = std::min(g, z);
        }
      if (g < kInf) ground[static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix)] = g;
    }
  // Segments of every cell below ground + column_min_height_m + gap (the part of a stem a
  // machine meets), in cell order.
  std::vector<Segment> seg;
  std::vector<std::uint32_t> first(n + 1, 0);
  for (std::size_t c = 0; c < n; ++c) {
    first[c] = static_cast<std::uint32_t>(seg.size());
    if (std::isnan(ground[c])) continue;
    const float ceiling = ground[c] + height + gap;
    const CompactPoint* p = b.points.data() + b.start[c];
    bool open = false;
    float base = 0.0f, top = 0.0f;
    for (std::uint32_t i = 0; i < b.count[c]; ++i) {  // sorted by z
      if (!removed.empty() && removed[b.start[c] + i]) continue;
      const float z = p[i].z;
      if (z > ceiling) break;
      if (open && z - top > gap) {
        if (top - base >= own) seg.push_back({static_cast<std::uint32_t>(c), base, top});
        open = false;
      }
      if (!open) base = z, open = true;
      top = z;
    }
    if (open && top - base >= own) seg.push_back({static_cast<std::uint32_t>(c), base, top});
  }
  first[n] = static_cast<std::uint32_t>(seg.size());
  if (seg.empty()) return;
  auto cellOf = [&](std::uint32_t s) { return seg[s].cell; };
  auto forEachNext = [&](std::uint32_t s, auto&& fn) {  // segments continuing segment s
    const std::uint32_t c = cellOf(s);
    const int ix = static_cast<int>(c % static_cast<std::uint32_t>(nx)), iy = static_cast<int>(c / static_cast<std::uint32_t>(nx));
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int jx = ix + dx, jy = iy + dy;
        if ((dx == 0 && dy == 0) || jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
        const std::size_t o = static_cast<std::size_t>(jy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(jx);
        for (std::uint32_t t = first[o]; t < first[o + 1]; ++t)
          if (seg[t].base > seg[s].base && seg[t].base <= seg[s].top + gap && seg[t].top > seg[s].top) fn(t);
      }
  };
  // Forward: segments reachable from a ground run within the chain length, with the lowest
  // ground of the runs that reach them.
  const int steps = leanChainCells(cfg);
  std::vector<float> root(seg.size(), kInf);
  std::vector<std::uint32_t> frontier, next;
  for (std::uint32_t s = 0; s < seg.size(); ++s) {
    const float g = ground[cellOf(s)];
    if (seg[s].base <= g + gap) {
      root[s] = g;
      frontier.push_back(s);
    }
  }
  std::vector<std::uint32_t> reached = frontier;
  for (int step = 0; step < steps && !frontier.empty(); ++step) {
    next.clear();
    for (std::uint32_t s : frontier)
      forEachNext(s, [&](std::uint32_t t) {
        if (root[t] == kInf) {
          reached.push_back(t);
          next.push_back(t);
        }
        if (root[s] < root[t]) root[t] = root[s];
      });
    frontier.swap(next);
  }
  // Backward: reached segments from which a reached segment ending column_min_height_m above
  // its ground is reachable: the chain's cells.
  std::vector<std::uint8_t> good(seg.size(), 0);
  std::vector<std::vector<std::uint32_t>> before(seg.size());
  for (std::uint32_t s : reached)
    forEachNext(s, [&](std::uint32_t t) {
      if (root[t] < kInf) before[t].push_back(s);
    });
  frontier.clear();
  for (std::uint32_t s : reached)
    if (seg[s].top >= root[s] + height) {
      good[s] = 1;
      frontier.push_back(s);
    }
  while (!frontier.empty()) {
    const std::uint32_t t = frontier.back();
    frontier.pop_back();
    for (std::uint32_t s : before[t])
      if (!good[s]) {
        good[s] = 1;
        frontier.push_back(s);
      }
  }
  for (std::uint32_t s : reached)
    if (good[s]) leaning[cellOf(s)] = 1;
}

void markWalls(const ElevationMapperConfig& cfg, const Frame& f, const std::vector<CellResult>& cells,
               const StemCells& stems, const std::vector<std::uint8_t>& leaning, std::vector<std::uint8_t>& wall,
               ElevationReport& rep) {
  const int nx = f.nx, ny = f.ny;
  const std::size_t n = f.cells();
  auto id = [nx](int ix, int iy) { return static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix); };
  wall.assign(n, 0);
  // 1. Wall cells: the run starts at the ground, within column_max_gap_m of the lowest return
  // of the cell and its 8 neighbours (the overhang of a leaning stem starts metres up and is
  // no wall; an occluded base is bridged by a neighbour's ground return).
  const float gap = static_cast<float>(cfg.column_max_gap_m), height = static_cast<float>(cfg.column_min_height_m);
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      const CellResult& r = cells[id(ix, iy)];
      if (std::isnan(r.run_base) || !(r.run_reach - r.run_base >= height)) continue;
      float ground = r.min_z;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int jx = ix + dx, jy = iy + dy;
          if (jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
          const float z = cells[id(jx, jy)].min_z;
          if (!std::isnan(z)) ground = std::min(ground, z);
        }
      if (r.run_base <= ground + gap) {
        wall[id(ix, iy)] = 1;
        ++rep.wall_cells;
      }
    }
  for (std::size_t c = 0; c < leaning.size(); ++c)
    if (leaning[c] && !wall[c]) {
      wall[c] = 1;
      ++rep.wall_cells;
      ++rep.wall_leaning_cells;
    }
  for (std::size_t c = 0; c < n; ++c)
    if (!stems.inside.empty() && stems.inside[c] && !wall[c]) {
      wall[c] = 2;  // a fitted cross-section's inside (the unseen inside of a ray-cast stem)
      ++rep.wall_interior_cells;
    }
  // 2. Closing (3 x 3 dilation, then erosion): a ring of bark cells with a cell missing (the
  // run broke there) is closed, and the cells between bark cells less than two cells apart
  // join the wall. Outside the map counts as wall for the erosion (the map's edge does not eat
  // into a trunk cut by it).
  {
    std::vector<std::uint8_t> grown(n, 0);
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        bool any = false;
        for (int dy = -1; dy <= 1 && !any; ++dy)
          for (int dx = -1; dx <= 1 && !any; ++dx) {
            const int jx = ix + dx, jy = iy + dy;
            any = jx >= 0 && jy >= 0 && jx < nx && jy < ny && wall[id(jx, jy)];
          }
        grown[id(ix, iy)] = any;
      }
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        const std::size_t c = id(ix, iy);
        if (wall[c] || !grown[c]) continue;
        bool all = true;
        for (int dy = -1; dy <= 1 && all; ++dy)
          for (int dx = -1; dx <= 1 && all; ++dx) {
            const int jx = ix + dx, jy = iy + dy;
            all = jx < 0 || jy < 0 || jx >= nx || jy >= ny || grown[id(jx, jy)];
          }
        if (all) {
          wall[c] = 2;
          ++rep.wall_interior_cells;
        }
      }
  }
  // 3. Enclosed cells: the holes of each 8-connected group of wall cells, i.e. the cells of
  // its box that a 4-connected walk through non-wall cells cannot reach from outside the box.
  // A trunk's inside is at most pi r_max^2 (stem_max_radius_m) and fits in the square of its
  // diameter (wallHoleMaxCells); larger holes are open ground ringed by something else and
  // stay as they are. The square also bounds what decides a hole: the hole and the wall
  // cells around it, so a tile fills the holes of its core as the whole map does.
  const double max_hole = M_PI * cfg.stem_max_radius_m * cfg.stem_max_radius_m / (f.res * f.res);
  const int max_span = wallHoleMaxCells(cfg);
  std::vector<std::int32_t> group(n, -1);
  std::vector<std::size_t> stack, members;
  std::vector<std::uint8_t> reached;
  std::int32_t next_group = 0;
  for (std::size_t seed = 0; seed < n; ++seed) {
    if (!wall[seed] || group[seed] >= 0) continue;
    // Group of 8-connected wall cells and its box.
    members.clear();
    stack.assign(1, seed);
    group[seed] = next_group;
    int x0 = nx, y0 = ny, x1 = -1, y1 = -1;
    while (!stack.empty()) {
      const std::size_t c = stack.back();
      stack.pop_back();
      members.push_back(c);
      const int ix = static_cast<int>(c % static_cast<std::size_t>(nx)), iy = static_cast<int>(c / static_cast<std::size_t>(nx));
      x0 = std::min(x0, ix), y0 = std::min(y0, iy), x1 = std::max(x1, ix), y1 = std::max(y1, iy);
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int jx = ix + dx, jy = iy + dy;
          if (jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
          const std::size_t o = id(jx, jy);
          if (wall[o] && group[o] < 0) {
            group[o] = next_group;
            stack.push_back(o);
          }
        }
    }
    ++next_group;
    if (x1 - x0 < 2 || y1 - y0 < 2) continue;  // no room for a hole
    // Flood from the box's rim (one cell outside the group's box) through cells that are not
    // this group's walls.
    const int bx0 = x0 - 1, by0 = y0 - 1, bw = x1 - x0 + 3, bh = y1 - y0 + 3;
    auto local = [&](int ix, int iy) { return static_cast<std::size_t>(iy - by0) * static_cast<std::size_t>(bw) + static_cast<std::size_t>(ix - bx0); };
    auto isWall = [&](int ix, int iy) {
      return ix >= 0 && iy >= 0 && ix < nx && iy < ny && group[id(ix, iy)] == next_group - 1;
    };
    reached.assign(static_cast<std::size_t>(bw) * static_cast<std::size_t>(bh), 0);
    std::vector<std::pair<int, int>> flood;
    for (int ix = bx0; ix < bx0 + bw; ++ix) {
      flood.emplace_back(ix, by0);
      flood.emplace_back(ix, by0 + bh - 1);
    }
    for (int iy = by0; iy < by0 + bh; ++iy) {
      flood.emplace_back(bx0, iy);
      flood.emplace_back(bx0 + bw - 1, iy);
    }
    for (const auto& [ix, iy] : flood) reached[local(ix, iy)] = 1;
    while (!flood.empty()) {
      const auto [ix, iy] = flood.back();
      flood.pop_back();
      const int nb[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
      for (const auto& d : nb) {
        const int jx = ix + d[0], jy = iy + d[1];
        if (jx < bx0 || jy < by0 || jx >= bx0 + bw || jy >= by0 + bh) continue;
        if (reached[local(jx, jy)] || isWall(jx, jy)) continue;
        reached[local(jx, jy)] = 1;
        flood.emplace_back(jx, jy);
      }
    }
    // Holes: unreached non-wall cells, each 4-connected hole filled if small enough.
    for (int iy = y0; iy <= y1; ++iy)
      for (int ix = x0; ix <= x1; ++ix) {
        if (reached[local(ix, iy)] || isWall(ix, iy)) continue;
        std::vector<std::pair<int, int>> hole{{ix, iy}};
        reached[local(ix, iy)] = 1;
        int hx0 = ix, hx1 = ix, hy0 = iy, hy1 = iy;
        for (std::size_t k = 0; k < hole.size(); ++k) {
          hx0 = std::min(hx0, hole[k].first), hx1 = std::max(hx1, hole[k].first);
          hy0 = std::min(hy0, hole[k].second), hy1 = std::max(hy1, hole[k].second);
          const int nb[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
          for (const auto& d : nb) {
            const int jx = hole[k].first + d[0], jy = hole[k].second + d[1];
            if (reached[local(jx, jy)] || isWall(jx, jy)) continue;
            reached[local(jx, jy)] = 1;
            hole.emplace_back(jx, jy);
          }
        }
        if (static_cast<double>(hole.size()) > max_hole || hx1 - hx0 + 1 > max_span || hy1 - hy0 + 1 > max_span)
          continue;
        for (const auto& [hx, hy] : hole) {
          std::uint8_t& w = wall[id(hx, hy)];
          if (w == 0) {
            w = 2;
            ++rep.wall_interior_cells;
          }
        }
      }
  }
}

}  // namespace sylva::mapping::detail
