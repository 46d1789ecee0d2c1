// Per-cell stages of the elevation mapper, in parallel over cells: voxel downsampling and z
// sort, radius outlier removal through the cell buckets, exact Euclidean clustering, choice of
// the ground cluster and its ground estimate (low band, or the chain of a stem column).
// docs/mapping_elevation.md, steps 3-7.
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <utility>
#include <vector>

#include "elevation_detail.hpp"

namespace sylva::mapping::detail {

namespace {

bool lessZ(const CompactPoint& a, const CompactPoint& b) {
  if (a.z != b.z) return a.z < b.z;
  if (a.x != b.x) return a.x < b.x;
  return a.y < b.y;
}

struct Scratch {
  std::vector<CompactPoint> pts;
  std::vector<std::uint32_t> parent;
  std::vector<std::int32_t> label;
  std::vector<std::uint32_t> point_label;
  struct Cluster {
    std::uint32_t n = 0;
    double sum_z = 0.0;
    float min_z = 0.0f;
    float max_z = 0.0f;
    std::uint32_t first = 0;  ///< index of its lowest point
  };
  std::vector<Cluster> clusters;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keys;
};

class Engine {
 public:
  Engine(const ElevationMapperConfig& cfg, const Frame& frame) : cfg_(cfg), f_(frame) {}

  /// Sorts each cell by z and downsamples it in place.
  void sortAndDownsample(CellBuckets& b, tbb::enumerable_thread_specific<Scratch>& tls) const {
    const double v = cfg_.downsample_voxel_m;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, b.count.size(), 1024), [&](const tbb::blocked_range<std::size_t>& r) {
      Scratch& s = tls.local();
      for (std::size_t c = r.begin(); c != r.end(); ++c) {
        const std::uint32_t n = b.count[c];
        if (n == 0) continue;
        CompactPoint* p = b.points.data() + b.start[c];
        if (v > 0.0 && n > 1) {
          // Voxel key packed in 64 bits: 21 bits per axis, relative to the cell's own voxel
          // origin (a cell spans few voxels in x, y; z spans at most 2^21 voxels).
          const double inv = 1.0 / v;
          float zmin = p[0].z, xmin = p[0].x, ymin = p[0].y;
          for (std::uint32_t i = 1; i < n; ++i) {
            zmin = std::min(zmin, p[i].z);
            xmin = std::min(xmin, p[i].x);
            ymin = std::min(ymin, p[i].y);
          }
          const double kx0 = std::floor(static_cast<double>(xmin) * inv), ky0 = std::floor(static_cast<double>(ymin) * inv),
                       kz0 = std::floor(static_cast<double>(zmin) * inv);
          s.keys.resize(n);
          for (std::uint32_t i = 0; i < n; ++i) {
            const auto kx = static_cast<std::uint64_t>(std::min(std::floor(static_cast<double>(p[i].x) * inv) - kx0, 2097151.0));
            const auto ky = static_cast<std::uint64_t>(std::min(std::floor(static_cast<double>(p[i].y) * inv) - ky0, 2097151.0));
            const auto kz = static_cast<std::uint64_t>(std::min(std::floor(static_cast<double>(p[i].z) * inv) - kz0, 2097151.0));
            s.keys[i] = {(kz << 42) | (ky << 21) | kx, i};
          }
          std::sort(s.keys.begin(), s.keys.end());  // pairs: key, then input index (stable)
          s.pts.assign(p, p + n);
          std::uint32_t out = 0;
          for (std::uint32_t i = 0; i < n;) {
            std::uint32_t j = i;
            double sx = 0.0, sy = 0.0, sz = 0.0;
            while (j < n && s.keys[j].first == s.keys[i].first) {
              const CompactPoint& q = s.pts[s.keys[j].second];
              sx += static_cast<double>(q.x);
              sy += static_cast<double>(q.y);
              sz += static_cast<double>(q.z);
              ++j;
            }
            const double k = static_cast<double>(j - i);
            p[out++] = CompactPoint{static_cast<float>(sx / k), static_cast<float>(sy / k), static_cast<float>(sz / k)};
            i = j;
          }
          b.count[c] = out;
        }
        std::sort(p, p + b.count[c], lessZ);
      }
    });
  }

  /// Radius outlier removal through the buckets: count other points within r (exact 3D
  /// distance) in the cells within ceil(r / res), using each cell's z order to visit only
  /// points with |dz| <= r; stop at min_neighbors. Reads neighbours, writes only own flags.
  void radiusOutliers(const CellBuckets& b, std::vector<std::uint8_t>& removed) const {
    const float r = static_cast<float>(cfg_.outlier_radius_m);
    const float r2 = r * r;
    const int k = static_cast<int>(std::ceil(cfg_.outlier_radius_m / f_.res - 1e-9));
    const std::uint32_t need = static_cast<std::uint32_t>(cfg_.outlier_min_neighbors);
    // Neighbour cells nearest first: most points find their neighbours in their own cell and
    // stop there.
    std::vector<std::pair<int, int>> offsets;
    for (int dy = -k; dy <= k; ++dy)
      for (int dx = -k; dx <= k; ++dx) offsets.emplace_back(dx, dy);
    std::stable_sort(offsets.begin(), offsets.end(), [](const std::pair<int, int>& a, const std::pair<int, int>& c) {
      return a.first * a.first + a.second * a.second < c.first * c.first + c.second * c.second;
    });
    // Cell edges in the compact frame (anchored lattice): edge[i] is the lower edge of column
    // i, edge[i + 1] its upper edge.
    std::vector<float> edge_x(static_cast<std::size_t>(f_.nx) + 1), edge_y(static_cast<std::size_t>(f_.ny) + 1);
    for (int i = 0; i <= f_.nx; ++i) edge_x[static_cast<std::size_t>(i)] = static_cast<float>(f_.cellEdgeX(i));
    for (int i = 0; i <= f_.ny; ++i) edge_y[static_cast<std::size_t>(i)] = static_cast<float>(f_.cellEdgeY(i));
    tbb::parallel_for(tbb::blocked_range<int>(0, f_.ny, 4), [&](const tbb::blocked_range<int>& rows) {
      for (int iy = rows.begin(); iy != rows.end(); ++iy) {
        for (int ix = 0; ix < f_.nx; ++ix) {
          const std::size_t c = cellId(ix, iy);
          const CompactPoint* p = b.points.data() + b.start[c];
          for (std::uint32_t i = 0; i < b.count[c]; ++i) {
            const CompactPoint& q = p[i];
            std::uint32_t found = 0;
            for (const auto& [dx, dy] : offsets) {
              const int jx = ix + dx, jy = iy + dy;
              if (jx < 0 || jy < 0 || jx >= f_.nx || jy >= f_.ny) continue;
              // Horizontal distance from q to the neighbour cell's rectangle.
              const float gx = std::max({0.0f, edge_x[static_cast<std::size_t>(jx)] - q.x, q.x - edge_x[static_cast<std::size_t>(jx) + 1]});
              const float gy = std::max({0.0f, edge_y[static_cast<std::size_t>(jy)] - q.y, q.y - edge_y[static_cast<std::size_t>(jy) + 1]});
              if (gx * gx + gy * gy > r2) continue;
              const std::size_t cn = cellId(jx, jy);
              const CompactPoint* o = b.points.data() + b.start[cn];
              const CompactPoint* end = o + b.count[cn];
              if (o == end) continue;
              const CompactPoint* it =
                  std::lower_bound(o, end, q.z - r, [](const CompactPoint& a, float z) { return a.z < z; });
              for (; it != end && it->z <= q.z + r; ++it) {
                if (it == p + i) continue;
                const float ex = it->x - q.x, ey = it->y - q.y, ez = it->z - q.z;
                if (ex * ex + ey * ey + ez * ez <= r2 && ++found >= need) break;
              }
              if (found >= need) break;
            }
            if (found < need) removed[b.start[c] + i] = 1;
          }
        }
      }
    });
  }

  /// Clusters every cell of the frame's full_box and computes its statistics; the cells
  /// outside it get only their count and lowest and highest return, all that the stages
  /// reaching that far (SMRF's openings) read of them.
  void cluster(const CellBuckets& b, const std::vector<std::uint8_t>& removed, std::vector<CellResult>& out,
               tbb::enumerable_thread_specific<Scratch>& tls) const {
    const CellBox& full = f_.full_box;
    const auto nx = static_cast<std::size_t>(f_.nx);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, b.count.size(), 1024), [&](const tbb::blocked_range<std::size_t>& r) {
      Scratch& s = tls.local();
      for (std::size_t c = r.begin(); c != r.end(); ++c) {
        if (full.contains(static_cast<int>(c % nx), static_cast<int>(c / nx))) clusterCell(b, removed, c, s, out[c]);
        else lowestAndHighest(b, removed, c, out[c]);
      }
    });
  }

  std::size_t cellId(int ix, int iy) const {
    return static_cast<std::size_t>(iy) * static_cast<std::size_t>(f_.nx) + static_cast<std::size_t>(ix);
  }

 private:
  /// A cell's count and lowest and highest filtered return, as clusterCell gives them.
  static void lowestAndHighest(const CellBuckets& b, const std::vector<std::uint8_t>& removed, std::size_t c,
                               CellResult& res) {
    const CompactPoint* p = b.points.data() + b.start[c];
    res = CellResult{};
    std::uint32_t m = 0;
    for (std::uint32_t i = 0; i < b.count[c]; ++i) {
      if (!removed.empty() && removed[b.start[c] + i]) continue;
      if (m++ == 0) res.min_z = p[i].z;  // sorted by z
      res.max_z = p[i].z;
    }
    res.count = m;
  }

  void clusterCell(const CellBuckets& b, const std::vector<std::uint8_t>& removed, std::size_t c, Scratch& s,
                   CellResult& res) const {
    const CompactPoint* p = b.points.data() + b.start[c];
    s.pts.clear();
    for (std::uint32_t i = 0; i < b.count[c]; ++i)
      if (removed.empty() || !removed[b.start[c] + i]) s.pts.push_back(p[i]);
    const auto m = static_cast<std::uint32_t>(s.pts.size());
    res = CellResult{};
    res.count = m;
    if (m == 0) return;
    res.min_z = s.pts.front().z;  // sorted by z
    res.max_z = s.pts.back().z;
    {
      const float top = res.min_z + static_cast<float>(cfg_.low_band_m);
      double sum = 0.0;
      std::uint32_t k = 0;
      for (; k < m && s.pts[k].z <= top; ++k) sum += static_cast<double>(s.pts[k].z);
      res.low_floor = static_cast<float>(sum / k);
    }
    {
      // The lowest run of the cell's points rising with vertical gaps <= g by at least the
      // wall's own height (the bark crossing this cell): runs break at gaps > g.
      const float gap = static_cast<float>(cfg_.column_max_gap_m), need = static_cast<float>(cfg_.wall_min_own_height_m);
      float base = s.pts[0].z, top = base;
      bool found = false;
      for (std::uint32_t i = 1; i < m && !found; ++i) {
        if (s.pts[i].z - top > gap) {
          if (top - base >= need) found = true;
          else base = s.pts[i].z;
        }
        if (!found) top = s.pts[i].z;
      }
      if (found || top - base >= need) {
        res.run_base = base;
        res.run_top = top;
      }
    }
    if (m < static_cast<std::uint32_t>(cfg_.min_points_per_cell)) return;

    // Exact Euclidean clustering: union every pair closer than the tolerance. Points are
    // sorted by z, so the partners of i are the following points up to z_i + tol.
    const float tol = static_cast<float>(cfg_.cluster_tolerance_m);
    const float tol2 = tol * tol;
    s.parent.resize(m);
    std::iota(s.parent.begin(), s.parent.end(), 0u);
    for (std::uint32_t i = 0; i < m; ++i) {
      const CompactPoint& a = s.pts[i];
      for (std::uint32_t j = i + 1; j < m && s.pts[j].z - a.z <= tol; ++j) {
        const CompactPoint& q = s.pts[j];
        const float ex = q.x - a.x, ey = q.y - a.y, ez = q.z - a.z;
        if (ex * ex + ey * ey + ez * ez > tol2) continue;
        const std::uint32_t ri = findRoot(s.parent, i), rj = findRoot(s.parent, j);
        if (ri != rj) s.parent[std::max(ri, rj)] = std::min(ri, rj);
      }
    }
    // Labels in order of each cluster's lowest point.
    s.label.assign(m, -1);
    s.point_label.resize(m);
    s.clusters.clear();
    for (std::uint32_t i = 0; i < m; ++i) {
      const std::uint32_t root = findRoot(s.parent, i);
      if (s.label[root] < 0) {
        s.label[root] = static_cast<std::int32_t>(s.clusters.size());
        Scratch::Cluster cl;
        cl.min_z = s.pts[i].z;
        cl.first = i;
        s.clusters.push_back(cl);
      }
      const auto l = static_cast<std::uint32_t>(s.label[root]);
      s.point_label[i] = l;
      Scratch::Cluster& cl = s.clusters[l];
      ++cl.n;
      cl.sum_z += static_cast<double>(s.pts[i].z);
      cl.max_z = s.pts[i].z;
    }
    // Choose among the valid clusters.
    const auto min_size = static_cast<std::uint32_t>(cfg_.min_cluster_size);
    const auto max_size = static_cast<std::uint32_t>(cfg_.max_cluster_size);
    const int mode = cfg_.ground_cluster == "lowest" ? 0 : (cfg_.ground_cluster == "largest" ? 1 : 2);
    std::int64_t chosen = -1;
    double chosen_mean = 0.0;
    float z_low = kInf;
    std::uint32_t valid = 0;
    for (std::size_t l = 0; l < s.clusters.size(); ++l) {
      const Scratch::Cluster& cl = s.clusters[l];
      if (cl.n < min_size || cl.n > max_size) continue;
      ++valid;
      z_low = std::min(z_low, cl.min_z);
      const double mean = cl.sum_z / cl.n;
      bool better = chosen < 0;
      if (!better) {
        const Scratch::Cluster& best = s.clusters[static_cast<std::size_t>(chosen)];
        if (mode == 0) better = mean < chosen_mean;
        else if (mode == 1) better = cl.n > best.n || (cl.n == best.n && mean < chosen_mean);
        else better = mean > chosen_mean;
      }
      if (better) {
        chosen = static_cast<std::int64_t>(l);
        chosen_mean = mean;
      }
    }
    res.clusters = valid;
    if (chosen < 0) return;
    const auto cl_id = static_cast<std::uint32_t>(chosen);
    const Scratch::Cluster& cl = s.clusters[cl_id];
    // Low band: the chosen cluster's points within low_band_m above its lowest point.
    const float band_top = cl.min_z + static_cast<float>(cfg_.low_band_m);
    double band_sum = 0.0, gx = 0.0, gy = 0.0;
    std::uint32_t band_n = 0;
    double sq = 0.0;
    for (std::uint32_t i = cl.first; i < m; ++i) {
      if (s.point_label[i] != cl_id) continue;
      const double z = static_cast<double>(s.pts[i].z);
      if (s.pts[i].z <= band_top) {
        band_sum += z;
        gx += static_cast<double>(s.pts[i].x);
        gy += static_cast<double>(s.pts[i].y);
        ++band_n;
      }
      sq += (z - chosen_mean) * (z - chosen_mean);
    }
    const double floor_z = band_sum / band_n;
    double est = chosen_mean;
    bool column = false;
    if (cfg_.ground_estimate == "low_band") {
      est = floor_z;
    } else if (cfg_.ground_estimate == "adaptive") {
      // Column test on the vertical chain of the cell's points from the cluster's base up with
      // gaps <= column_max_gap_m: a sparsely scanned stem breaks into several Euclidean
      // clusters but stays one chain; a branch or crown above a gap does not extend it.
      const float gap = static_cast<float>(cfg_.column_max_gap_m);
      const float bark_above = band_top + static_cast<float>(cfg_.low_band_m);
      float top = cl.min_z;
      double chain_sum = 0.0, bx = 0.0, by = 0.0;
      std::uint32_t chain_n = 0, bark_n = 0;
      for (std::uint32_t i = cl.first; i < m && s.pts[i].z - top <= gap; ++i) {
        top = s.pts[i].z;
        chain_sum += static_cast<double>(top);
        ++chain_n;
        if (top > bark_above) {
          bx += static_cast<double>(s.pts[i].x);
          by += static_cast<double>(s.pts[i].y);
          ++bark_n;
        }
      }
      column = static_cast<double>(top - cl.min_z) >= cfg_.column_min_height_m;
      res.stem = column;
      res.stem_z = static_cast<float>(chain_sum / chain_n);
      if (column && bark_n > 0) {
        // A stem crossing the cell: the ground returns lie outside the bark, the stem inside.
        // The cell is the stem's only if its centre is on the far side of the bark from the
        // ground (ground truth and traversability treat a cell by its centre).
        const std::size_t ix = c % static_cast<std::size_t>(f_.nx), iy = c / static_cast<std::size_t>(f_.nx);
        const double cx = f_.cellEdgeX(static_cast<double>(ix) + 0.5), cy = f_.cellEdgeY(static_cast<double>(iy) + 0.5);
        bx /= bark_n;
        by /= bark_n;
        const double nx = gx / band_n - bx, ny = gy / band_n - by;
        if (nx * nx + ny * ny > 1e-6 && (cx - bx) * nx + (cy - by) * ny > 0.0) column = false;
      }
      est = column ? chain_sum / chain_n : floor_z;
    }
    res.column = column;
    res.elev_raw = static_cast<float>(est);
    res.floor = static_cast<float>(floor_z);
    res.c_min = cl.min_z;
    res.c_top = cl.max_z;
    res.z_low = z_low;
    res.spread = static_cast<float>(std::sqrt(sq / cl.n));
  }

  const ElevationMapperConfig& cfg_;
  Frame f_;
};

}  // namespace

void extendRuns(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
                const std::vector<std::uint8_t>& removed, std::vector<CellResult>& cells) {
  const float gap = static_cast<float>(cfg.column_max_gap_m);
  tbb::enumerable_thread_specific<std::vector<float>> tls;
  tbb::parallel_for(tbb::blocked_range<int>(0, f.ny, 8), [&](const tbb::blocked_range<int>& rows) {
    std::vector<float>& z = tls.local();
    for (int iy = rows.begin(); iy != rows.end(); ++iy)
      for (int ix = 0; ix < f.nx; ++ix) {
        CellResult& r = cells[static_cast<std::size_t>(iy) * static_cast<std::size_t>(f.nx) + static_cast<std::size_t>(ix)];
        if (std::isnan(r.run_base)) continue;
        z.clear();
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int jx = ix + dx, jy = iy + dy;
            if (jx < 0 || jy < 0 || jx >= f.nx || jy >= f.ny) continue;
            const std::size_t c = static_cast<std::size_t>(jy) * static_cast<std::size_t>(f.nx) + static_cast<std::size_t>(jx);
            const CompactPoint* p = b.points.data() + b.start[c];
            for (std::uint32_t i = 0; i < b.count[c]; ++i)
              if ((removed.empty() || !removed[b.start[c] + i]) && p[i].z >= r.run_base) z.push_back(p[i].z);
          }
        std::sort(z.begin(), z.end());
        float top = r.run_base;
        for (float v : z) {
          if (v - top > gap) break;
          top = std::max(top, v);
        }
        r.run_reach = top;
      }
  });
}

void sortAndDownsample(const ElevationMapperConfig& cfg, const Frame& f, CellBuckets& b) {
  tbb::enumerable_thread_specific<Scratch> tls;
  Engine(cfg, f).sortAndDownsample(b, tls);
}

void markRadiusOutliers(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
                        std::vector<std::uint8_t>& removed) {
  Engine(cfg, f).radiusOutliers(b, removed);
}

void clusterCells(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
                  const std::vector<std::uint8_t>& removed, std::vector<CellResult>& out) {
  tbb::enumerable_thread_specific<Scratch> tls;
  Engine(cfg, f).cluster(b, removed, out, tls);
}

}  // namespace sylva::mapping::detail
