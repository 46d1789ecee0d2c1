// Floating-cell repair of the elevation mapper: the lower envelope, floating cells, sparse
// ground, support by surface continuity and the ring-by-ring fill (docs/mapping_elevation.md, step 8).
#include <algorithm>
#include <cmath>
#include <vector>

#include "elevation_detail.hpp"

namespace sylva::mapping::detail {

/// Sequential over the cells (fast enough for millions of cells, and trivially independent of
/// the thread count). Every step reads a bounded neighbourhood, so that a tile computed with a
/// halo of requiredHaloM() repairs its core as the whole map does:
///  1. Lower envelope E(c) = min z_low(n) + s * chamfer(n, c) over the cells n within
///     repair_envelope_radius_m (in x and y).
///  2. floating(c): c_min(c) > E(c) + gap (some cell is lower than terrain of slope s allows).
///  3. Floating cells reachable from kept cells, through at most repair_support_max_m of
///     neighbours whose cluster top is within the support tolerance of their lowest point, are
///     kept (stump tops, rims).
///  4. The rest: "interpolate" fills them from kept neighbours' low-band ground, ring by ring,
///     up to repair_fill_max_m; "mark" sets them unknown.
void repairCells(const ElevationMapperConfig& cfg, const Frame& f, const std::vector<CellResult>& cells,
                 std::vector<float>& elevation, std::vector<std::uint8_t>& state, ElevationReport& rep) {
  const int nx = f.nx, ny = f.ny;
  const std::size_t n = f.cells();
  auto id = [nx](int ix, int iy) { return static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix); };
  elevation.resize(n);
  state.assign(n, kEmpty);
  for (std::size_t c = 0; c < n; ++c) {
    elevation[c] = cells[c].elev_raw;
    if (!std::isnan(cells[c].elev_raw)) state[c] = kKept;
  }
  if (cfg.repair == "none") return;

  // 1. Lower envelope within the window: the chamfer cone (axial step s * res, diagonal
  // s * res * sqrt(2)) spread k times by one cell. After k Jacobi rounds, E(c) is the minimum
  // over the cells within k cells in x and y of z_low(n) + s * chamfer(n, c), because the
  // chamfer-shortest path from n to c takes max(|dx|, |dy|) steps. Each round reads the
  // previous one only, so E(c) depends on that window alone (a tile with a halo of k cells
  // gets the same envelope), and only cells next to a change are visited again.
  const float a = static_cast<float>(cfg.repair_max_slope * f.res);
  const float d = a * static_cast<float>(std::sqrt(2.0));
  // Sparse ground (step 2b) trusts single returns that survived an outlier filter; then they
  // also bound the envelope: under a closed canopy or beside a leaning stem, many cells hold
  // one ground return and no valid ground cluster, and the canopy above them must float.
  const bool sparse_on = cfg.sparse_ground && cfg.ground_cluster == "lowest" && cfg.outlier_removal != "none";
  std::vector<float> env(n, kInf);
  std::vector<std::size_t> changed, candidates;
  for (std::size_t c = 0; c < n; ++c) {
    if (state[c] == kKept) env[c] = cells[c].z_low;
    if (sparse_on && cells[c].count > 0) env[c] = std::min(env[c], cells[c].min_z);
    if (env[c] < kInf) changed.push_back(c);
  }
  {
    const int rounds = cellsWithin(cfg.repair_envelope_radius_m, f.res);
    std::vector<float> next;
    std::vector<int> visited(n, -1);
    for (int round = 0; round < rounds && !changed.empty(); ++round) {
      candidates.clear();
      for (std::size_t c : changed) {
        const int ix = static_cast<int>(c % static_cast<std::size_t>(nx)), iy = static_cast<int>(c / static_cast<std::size_t>(nx));
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int jx = ix + dx, jy = iy + dy;
            if ((dx == 0 && dy == 0) || jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
            const std::size_t o = id(jx, jy);
            if (visited[o] == round) continue;
            visited[o] = round;
            candidates.push_back(o);
          }
      }
      next.resize(candidates.size());
      for (std::size_t k = 0; k < candidates.size(); ++k) {
        const std::size_t c = candidates[k];
        const int ix = static_cast<int>(c % static_cast<std::size_t>(nx)), iy = static_cast<int>(c / static_cast<std::size_t>(nx));
        float e = env[c];
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int jx = ix + dx, jy = iy + dy;
            if ((dx == 0 && dy == 0) || jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
            e = std::min(e, env[id(jx, jy)] + (dx != 0 && dy != 0 ? d : a));
          }
        next[k] = e;
      }
      changed.clear();
      for (std::size_t k = 0; k < candidates.size(); ++k)
        if (next[k] < env[candidates[k]]) changed.push_back(candidates[k]);
      for (std::size_t k = 0; k < candidates.size(); ++k) env[candidates[k]] = std::min(env[candidates[k]], next[k]);
    }
  }
  // 2. Floating cells.
  const float gap = static_cast<float>(cfg.repair_gap_m);
  for (std::size_t c = 0; c < n; ++c) {
    if (state[c] != kKept) continue;
    if (cells[c].c_min > env[c] + gap) {
      state[c] = kFloating;
      ++rep.floating_cells;
    }
  }
  // 2b. Sparse ground. Below the chosen cluster (an overhanging leaning stem, a low branch, a
  // bush, a closed canopy), or in a cell with no valid cluster, a cell may hold one or two
  // ground returns: too few for a cluster of min_cluster_size, or merged into one by the voxel
  // filter. Such a return is not in the chosen cluster, so it lies >= ~0.14 m below it (0.1 m
  // cells, 0.2 m tolerance); it survived the outlier filter (it has neighbours within
  // outlier_radius_m, in the next cells), and it lies within the gap of the envelope: it is
  // terrain. It is a better ground than the cluster above it, and than an interpolation from
  // neighbours, which near a leaning stem are often overhang cells themselves. A stem column
  // keeps its cell unless it starts more than column_max_gap_m above that return (a chain would
  // have bridged a smaller gap: the return is then the ground at a stem cell's corner, under
  // an occluded base). Only for the paper's lowest-cluster rule: "largest"/"highest" ask for
  // another cluster on purpose.
  std::vector<float> top(n, kNaN);  // top of the surface a cell offers to support its neighbours
  const float chain_gap = static_cast<float>(cfg.column_max_gap_m);
  for (std::size_t c = 0; c < n; ++c) {
    const CellResult& r = cells[c];
    if (state[c] == kKept) top[c] = r.c_top;
    if (!sparse_on || r.count == 0 || !(r.min_z <= env[c] + gap)) continue;
    const bool below_kept =
        state[c] == kKept && r.min_z < r.c_min && (!r.column || r.c_min - r.min_z > chain_gap);
    if (state[c] != kFloating && state[c] != kEmpty && !below_kept) continue;
    state[c] = kSparse;
    elevation[c] = r.low_floor;
    top[c] = r.low_floor;
    ++rep.sparse_ground_cells;
  }
  // 3. Support through surface continuity, breadth first from the kept and sparse cells, up
  // to repair_support_max_m of chain. The set reached within each number of steps does not
  // depend on the visit order (a cell's top is its own cluster's, whoever reached it).
  const float tol = static_cast<float>(cfg.repair_support_tolerance_m);
  std::vector<std::size_t> frontier, next;
  for (std::size_t c = 0; c < n; ++c)
    if (state[c] == kKept || state[c] == kSparse) frontier.push_back(c);
  const int chain = cellsWithin(cfg.repair_support_max_m, f.res);
  for (int step = 0; step < chain && !frontier.empty(); ++step) {
    next.clear();
    for (std::size_t c : frontier) {
      const int ix = static_cast<int>(c % static_cast<std::size_t>(nx)), iy = static_cast<int>(c / static_cast<std::size_t>(nx));
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int jx = ix + dx, jy = iy + dy;
          if ((dx == 0 && dy == 0) || jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
          const std::size_t o = id(jx, jy);
          if (state[o] != kFloating) continue;
          if (std::fabs(cells[o].c_min - top[c]) <= tol) {
            state[o] = kSupported;
            top[o] = cells[o].c_top;
            ++rep.supported_cells;
            next.push_back(o);
          }
        }
      }
    }
    frontier.swap(next);
  }
  std::vector<std::size_t> todo;
  for (std::size_t c = 0; c < n; ++c)
    if (state[c] == kFloating) todo.push_back(c);
  rep.repaired_cells = todo.size();
  if (cfg.repair == "mark") {
    for (std::size_t c : todo) elevation[c] = kNaN;
    return;
  }
  // 4. Ring-by-ring fill: each round, cells with known neighbours take the mean of their
  // values (kept cells contribute their low-band ground, not a trunk's centroid).
  std::vector<float> value(n, kNaN);
  for (std::size_t c = 0; c < n; ++c)
    if (state[c] == kKept || state[c] == kSupported) value[c] = cells[c].floor;
    else if (state[c] == kSparse) value[c] = cells[c].low_floor;
  frontier.assign(todo.begin(), todo.end());
  std::vector<float> fresh;
  const int rings = cellsWithin(cfg.repair_fill_max_m, f.res);
  for (int ring = 0; ring < rings && !frontier.empty(); ++ring) {
    fresh.assign(frontier.size(), kNaN);
    for (std::size_t k = 0; k < frontier.size(); ++k) {
      const std::size_t c = frontier[k];
      const int ix = static_cast<int>(c % static_cast<std::size_t>(nx)), iy = static_cast<int>(c / static_cast<std::size_t>(nx));
      double sum = 0.0;
      int cnt = 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int jx = ix + dx, jy = iy + dy;
          if ((dx == 0 && dy == 0) || jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
          const float v = value[id(jx, jy)];
          if (!std::isnan(v)) {
            sum += static_cast<double>(v);
            ++cnt;
          }
        }
      if (cnt > 0) fresh[k] = static_cast<float>(sum / cnt);
    }
    next.clear();
    bool progressed = false;
    for (std::size_t k = 0; k < frontier.size(); ++k) {
      if (std::isnan(fresh[k])) {
        next.push_back(frontier[k]);  // not reached yet
      } else {
        value[frontier[k]] = fresh[k];
        elevation[frontier[k]] = fresh[k];
        progressed = true;
      }
    }
    frontier.swap(next);
    if (!progressed) break;
  }
  for (std::size_t c : frontier) elevation[c] = kNaN;  // no known cell within repair_fill_max_m
}

}  // namespace sylva::mapping::detail
