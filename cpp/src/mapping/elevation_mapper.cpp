// ElevationMapper: point cloud -> elevation map. See elevation_mapper.hpp for the pipeline
// and docs/mapping_elevation.md for the equations and the choice of defaults.
#include "sylva/mapping/elevation_mapper.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <limits>
#include <memory>
#include <numeric>
#include <sstream>

#include "elevation_detail.hpp"
#include "sylva/core/error.hpp"
#include "sylva/io/point_cloud_io.hpp"

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace sylva::mapping {

namespace detail {

namespace {
constexpr std::size_t kHugeThreshold = std::size_t{8} << 20;
constexpr std::size_t kHugePage = std::size_t{2} << 20;
}  // namespace

void* allocateBuffer(std::size_t bytes) {
  if (bytes < kHugeThreshold) return ::operator new(bytes);
  const std::size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, rounded);
  if (p == nullptr) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  madvise(p, rounded, MADV_HUGEPAGE);  // advisory: failure only costs speed
#endif
  return p;
}

void freeBuffer(void* p, std::size_t bytes) noexcept {
  if (bytes < kHugeThreshold) ::operator delete(p);
  else std::free(p);
}

}  // namespace detail

using detail::CellBuckets;
using detail::CompactPoint;
using detail::PodVector;

// ------------------------------------------------------------------------------------------
// Config
// ------------------------------------------------------------------------------------------

void ElevationMapperConfig::visitFields(FieldVisitor& v) {
  v.field("resolution_m", resolution_m);
  v.field("bounds_m", bounds_m);
  v.field("min_points_per_cell", min_points_per_cell);
  v.field("downsample_voxel_m", downsample_voxel_m);
  v.field("outlier_removal", outlier_removal);
  v.field("outlier_radius_m", outlier_radius_m);
  v.field("outlier_min_neighbors", outlier_min_neighbors);
  v.field("outlier_mean_k", outlier_mean_k);
  v.field("outlier_stddev_mul", outlier_stddev_mul);
  v.field("cluster_tolerance_m", cluster_tolerance_m);
  v.field("min_cluster_size", min_cluster_size);
  v.field("max_cluster_size", max_cluster_size);
  v.field("ground_cluster", ground_cluster);
  v.field("ground_estimate", ground_estimate);
  v.field("low_band_m", low_band_m);
  v.field("column_min_height_m", column_min_height_m);
  v.field("column_max_gap_m", column_max_gap_m);
  v.field("fill_column_holes", fill_column_holes);
  v.field("stem_fit", stem_fit);
  v.field("stem_fit_min_height_m", stem_fit_min_height_m);
  v.field("stem_fit_max_height_m", stem_fit_max_height_m);
  v.field("stem_fit_tolerance_m", stem_fit_tolerance_m);
  v.field("stem_min_radius_m", stem_min_radius_m);
  v.field("stem_max_radius_m", stem_max_radius_m);
  v.field("stem_fit_min_inliers", stem_fit_min_inliers);
  v.field("stem_fit_min_arc_deg", stem_fit_min_arc_deg);
  v.field("stem_fit_max_interior_fraction", stem_fit_max_interior_fraction);
  v.field("repair", repair);
  v.field("repair_max_slope", repair_max_slope);
  v.field("repair_gap_m", repair_gap_m);
  v.field("repair_support_tolerance_m", repair_support_tolerance_m);
  v.field("sparse_ground", sparse_ground);
  v.field("num_threads", num_threads);
  v.field("file_chunk_points", file_chunk_points);
}

namespace {

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void requirePositive(double v, const char* field) {
  require(std::isfinite(v) && v > 0.0,
          std::string("ElevationMapperConfig.") + field + " must be finite and > 0 (got " + num(v) + ")");
}

void requireNonNegative(double v, const char* field) {
  require(std::isfinite(v) && v >= 0.0,
          std::string("ElevationMapperConfig.") + field + " must be finite and >= 0 (got " + num(v) + ")");
}

void requireOneOf(const std::string& v, std::initializer_list<const char*> options, const char* field) {
  std::string list;
  for (const char* o : options) {
    if (v == o) return;
    list += std::string(list.empty() ? "" : ", ") + "\"" + o + "\"";
  }
  throw InvalidArgument(std::string("ElevationMapperConfig.") + field + " must be one of " + list + " (got \"" + v +
                        "\")");
}

}  // namespace

void ElevationMapperConfig::validate() const {
  requirePositive(resolution_m, "resolution_m");
  require(bounds_m.empty() || bounds_m.size() == 4,
          "ElevationMapperConfig.bounds_m must be empty or [min_x, min_y, max_x, max_y] (got " +
              std::to_string(bounds_m.size()) + " values)");
  if (bounds_m.size() == 4) {
    for (double b : bounds_m) require(std::isfinite(b), "ElevationMapperConfig.bounds_m must be finite");
    require(bounds_m[2] > bounds_m[0] && bounds_m[3] > bounds_m[1],
            "ElevationMapperConfig.bounds_m must have max_x > min_x and max_y > min_y");
  }
  require(min_points_per_cell >= 1,
          "ElevationMapperConfig.min_points_per_cell must be >= 1 (got " + std::to_string(min_points_per_cell) + ")");
  requireNonNegative(downsample_voxel_m, "downsample_voxel_m");
  requireOneOf(outlier_removal, {"radius", "statistical", "none"}, "outlier_removal");
  requirePositive(outlier_radius_m, "outlier_radius_m");
  require(outlier_min_neighbors >= 1, "ElevationMapperConfig.outlier_min_neighbors must be >= 1 (got " +
                                          std::to_string(outlier_min_neighbors) + ")");
  require(outlier_mean_k >= 1,
          "ElevationMapperConfig.outlier_mean_k must be >= 1 (got " + std::to_string(outlier_mean_k) + ")");
  requirePositive(outlier_stddev_mul, "outlier_stddev_mul");
  requirePositive(cluster_tolerance_m, "cluster_tolerance_m");
  require(min_cluster_size >= 1,
          "ElevationMapperConfig.min_cluster_size must be >= 1 (got " + std::to_string(min_cluster_size) + ")");
  require(max_cluster_size >= min_cluster_size, "ElevationMapperConfig.max_cluster_size must be >= min_cluster_size (got " +
                                                    std::to_string(max_cluster_size) + " < " +
                                                    std::to_string(min_cluster_size) + ")");
  requireOneOf(ground_cluster, {"lowest", "largest", "highest"}, "ground_cluster");
  requireOneOf(ground_estimate, {"adaptive", "centroid", "low_band"}, "ground_estimate");
  requirePositive(low_band_m, "low_band_m");
  requirePositive(column_min_height_m, "column_min_height_m");
  requirePositive(column_max_gap_m, "column_max_gap_m");
  requireNonNegative(stem_fit_min_height_m, "stem_fit_min_height_m");
  requirePositive(stem_fit_max_height_m, "stem_fit_max_height_m");
  require(stem_fit_max_height_m > stem_fit_min_height_m,
          "ElevationMapperConfig.stem_fit_max_height_m must be > stem_fit_min_height_m (got " +
              num(stem_fit_max_height_m) + " <= " + num(stem_fit_min_height_m) + ")");
  requirePositive(stem_fit_tolerance_m, "stem_fit_tolerance_m");
  requirePositive(stem_min_radius_m, "stem_min_radius_m");
  require(std::isfinite(stem_max_radius_m) && stem_max_radius_m > stem_min_radius_m,
          "ElevationMapperConfig.stem_max_radius_m must be finite and > stem_min_radius_m (got " +
              num(stem_max_radius_m) + ")");
  require(stem_fit_min_inliers >= 3, "ElevationMapperConfig.stem_fit_min_inliers must be >= 3 (got " +
                                         std::to_string(stem_fit_min_inliers) + ")");
  require(std::isfinite(stem_fit_min_arc_deg) && stem_fit_min_arc_deg >= 0.0 && stem_fit_min_arc_deg <= 360.0,
          "ElevationMapperConfig.stem_fit_min_arc_deg must be in [0, 360] (got " + num(stem_fit_min_arc_deg) + ")");
  require(std::isfinite(stem_fit_max_interior_fraction) && stem_fit_max_interior_fraction >= 0.0,
          "ElevationMapperConfig.stem_fit_max_interior_fraction must be finite and >= 0 (got " +
              num(stem_fit_max_interior_fraction) + ")");
  requireOneOf(repair, {"interpolate", "mark", "none"}, "repair");
  requirePositive(repair_max_slope, "repair_max_slope");
  requireNonNegative(repair_gap_m, "repair_gap_m");
  requireNonNegative(repair_support_tolerance_m, "repair_support_tolerance_m");
  require(num_threads >= 0, "ElevationMapperConfig.num_threads must be >= 0 (0 = all; got " +
                                std::to_string(num_threads) + ")");
  require(file_chunk_points > 0, "ElevationMapperConfig.file_chunk_points must be > 0");
  // Voxels larger than the tolerance would merge what clustering keeps apart.
  require(downsample_voxel_m <= cluster_tolerance_m,
          "ElevationMapperConfig.downsample_voxel_m must be <= cluster_tolerance_m (got " + num(downsample_voxel_m) +
              " > " + num(cluster_tolerance_m) + ")");
}

// ------------------------------------------------------------------------------------------
// Implementation
// ------------------------------------------------------------------------------------------

namespace {

constexpr std::uint32_t kOutside = std::numeric_limits<std::uint32_t>::max();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

/// Grid geometry plus the reference height of the compact z.
struct Frame {
  double min_x = 0.0;
  double min_y = 0.0;
  double res = 0.1;
  int nx = 0;
  int ny = 0;
  double z_ref = 0.0;
  std::size_t cells() const { return static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny); }
};

/// Collects points (cell id + compact coordinates) chunk by chunk, then counting-sorts them.
class PointAccumulator {
 public:
  explicit PointAccumulator(const Frame& frame) : f_(frame) {}

  void reserve(std::size_t n) {
    cell_.reserve(n);
    pts_.reserve(n);
  }

  /// Appends the points of xyz + shift (shift: from the chunk's frame to the map frame).
  void add(const PointMatrix& xyz, const Eigen::Vector3d& shift) {
    const std::size_t n = static_cast<std::size_t>(xyz.rows());
    const std::size_t off = cell_.size();
    cell_.resize(off + n);
    pts_.resize(off + n);
    const double inv = 1.0 / f_.res;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 65536), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        const Eigen::Index row = static_cast<Eigen::Index>(i);
        const double x = xyz(row, 0) + shift.x() - f_.min_x;
        const double y = xyz(row, 1) + shift.y() - f_.min_y;
        const double z = xyz(row, 2) + shift.z() - f_.z_ref;
        const double fx = std::floor(x * inv);
        const double fy = std::floor(y * inv);
        std::uint32_t id = kOutside;
        if (fx >= 0.0 && fy >= 0.0 && fx < f_.nx && fy < f_.ny && std::isfinite(z)) {
          id = static_cast<std::uint32_t>(fy) * static_cast<std::uint32_t>(f_.nx) + static_cast<std::uint32_t>(fx);
        }
        cell_[off + i] = id;
        pts_[off + i] = CompactPoint{static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)};
      }
    });
  }

  std::size_t size() const { return cell_.size(); }
  std::size_t bytes() const { return cell_.capacity() * sizeof(std::uint32_t) + pts_.capacity() * sizeof(CompactPoint); }

  /// Counting sort by cell, stable (a cell's points keep their input order). Two passes for
  /// cache locality: points are first scattered to tiles of kTile x kTile cells (a few thousand
  /// destinations, in parallel over blocks of points with one histogram per block), then each
  /// tile, small enough for the cache, is scattered to its cells (in parallel over tiles).
  /// Cells of a tile are contiguous in the result. Independent of the number of blocks.
  CellBuckets bucket(int blocks_hint, std::uint64_t& in_bounds, std::size_t& peak_bytes) {
    constexpr int kTile = 32;
    const std::size_t cells = f_.cells();
    const std::size_t n = cell_.size();
    const int tx = (f_.nx + kTile - 1) / kTile, ty = (f_.ny + kTile - 1) / kTile;
    const std::size_t tiles = static_cast<std::size_t>(tx) * static_cast<std::size_t>(ty);
    const auto nx = static_cast<std::uint32_t>(f_.nx);
    auto tileOf = [&](std::uint32_t c) {
      return static_cast<std::size_t>((c / nx) / kTile) * static_cast<std::size_t>(tx) + (c % nx) / kTile;
    };
    const std::size_t blocks = std::max<std::size_t>(
        1, std::min<std::size_t>(4 * static_cast<std::size_t>(std::max(1, blocks_hint)), n / 200000 + 1));
    auto blockBegin = [&](std::size_t k) { return n * k / blocks; };

    // Pass 1: to tiles.
    std::vector<std::vector<std::uint64_t>> hist(blocks);
    tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t k) {
      std::vector<std::uint64_t>& h = hist[k];
      h.assign(tiles, 0);
      for (std::size_t i = blockBegin(k); i < blockBegin(k + 1); ++i)
        if (cell_[i] != kOutside) ++h[tileOf(cell_[i])];
    });
    std::vector<std::uint64_t> tile_start(tiles + 1, 0);
    std::uint64_t pos = 0;
    for (std::size_t t = 0; t < tiles; ++t) {
      tile_start[t] = pos;
      for (std::size_t k = 0; k < blocks; ++k) {
        const std::uint64_t cnt = hist[k][t];
        hist[k][t] = pos;  // block k's write position in tile t
        pos += cnt;
      }
    }
    tile_start[tiles] = pos;
    in_bounds = pos;
    PodVector<std::uint32_t> cell2(pos);
    PodVector<CompactPoint> pts2(pos);
    tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t k) {
      std::vector<std::uint64_t>& h = hist[k];
      for (std::size_t i = blockBegin(k); i < blockBegin(k + 1); ++i) {
        const std::uint32_t c = cell_[i];
        if (c == kOutside) continue;
        const std::uint64_t w = h[tileOf(c)]++;
        cell2[w] = c;
        pts2[w] = pts_[i];
      }
    });
    peak_bytes = bytes() + pos * (sizeof(std::uint32_t) + sizeof(CompactPoint));
    PodVector<std::uint32_t>().swap(cell_);

    // Pass 2: within each tile, to cells, into the input buffer (already paged in; pos <= n).
    CellBuckets out;
    out.start.assign(cells + 1, 0);
    out.count.assign(cells, 0);
    out.points.swap(pts_);
    out.points.resize(pos);
    peak_bytes = std::max(peak_bytes, pos * (sizeof(std::uint32_t) + 2 * sizeof(CompactPoint)) +
                                          cells * (sizeof(std::uint64_t) + sizeof(std::uint32_t)));
    tbb::parallel_for(std::size_t{0}, tiles, [&](std::size_t t) {
      const int x0 = static_cast<int>(t % static_cast<std::size_t>(tx)) * kTile;
      const int y0 = static_cast<int>(t / static_cast<std::size_t>(tx)) * kTile;
      const int x1 = std::min(f_.nx, x0 + kTile), y1 = std::min(f_.ny, y0 + kTile);
      const std::uint64_t b0 = tile_start[t], b1 = tile_start[t + 1];
      for (std::uint64_t i = b0; i < b1; ++i) ++out.count[cell2[i]];
      std::uint64_t p = b0;
      for (int iy = y0; iy < y1; ++iy)
        for (int ix = x0; ix < x1; ++ix) {
          const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(f_.nx) + static_cast<std::size_t>(ix);
          out.start[c] = p;
          p += out.count[c];
          out.count[c] = 0;  // reused as the fill position below
        }
      for (std::uint64_t i = b0; i < b1; ++i) {
        const std::uint32_t c = cell2[i];
        out.points[out.start[c] + out.count[c]++] = pts2[i];
      }
    });
    out.start[cells] = pos;  // unused sentinel (cells are tile-major, not in id order)
    return out;
  }

 private:
  Frame f_;
  PodVector<std::uint32_t> cell_;
  PodVector<CompactPoint> pts_;
};

bool lessZ(const CompactPoint& a, const CompactPoint& b) {
  if (a.z != b.z) return a.z < b.z;
  if (a.x != b.x) return a.x < b.x;
  return a.y < b.y;
}

/// Per-cell result of the clustering pass (z relative to Frame::z_ref).
struct CellResult {
  float elev_raw = kNaN;   ///< ground estimate of the chosen cluster
  float floor = kNaN;      ///< low-band mean of the chosen cluster (ground under a column)
  float c_min = kNaN;      ///< lowest point of the chosen cluster
  float c_top = kNaN;      ///< highest point of the chosen cluster
  float z_low = kNaN;      ///< lowest point of any valid cluster
  float min_z = kNaN;      ///< of the cell's points after filtering
  float max_z = kNaN;
  /// Mean z of the filtered points within low_band_m of min_z, singletons included: the
  /// ground of a cell that holds one or two ground returns below a floating cluster (an
  /// overhanging stem, a branch) and so has no valid ground cluster of its own.
  float low_floor = kNaN;
  float spread = kNaN;
  std::uint32_t count = 0;     ///< points after filtering
  std::uint32_t clusters = 0;  ///< valid clusters
  bool column = false;         ///< an obstacle column (stem) holds the cell centre
  bool stem = false;           ///< a stem's bark chain rises through the cell (centre in or out)
  float stem_z = kNaN;         ///< mean z of that chain
};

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

std::uint32_t findRoot(std::vector<std::uint32_t>& parent, std::uint32_t i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];  // path halving
    i = parent[i];
  }
  return i;
}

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
    const float res = static_cast<float>(f_.res);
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
              const float gx = std::max({0.0f, static_cast<float>(jx) * res - q.x, q.x - static_cast<float>(jx + 1) * res});
              const float gy = std::max({0.0f, static_cast<float>(jy) * res - q.y, q.y - static_cast<float>(jy + 1) * res});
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

  /// Clusters every cell and computes its statistics.
  void cluster(const CellBuckets& b, const std::vector<std::uint8_t>& removed, std::vector<CellResult>& out,
               tbb::enumerable_thread_specific<Scratch>& tls) const {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, b.count.size(), 1024), [&](const tbb::blocked_range<std::size_t>& r) {
      Scratch& s = tls.local();
      for (std::size_t c = r.begin(); c != r.end(); ++c) clusterCell(b, removed, c, s, out[c]);
    });
  }

  std::size_t cellId(int ix, int iy) const {
    return static_cast<std::size_t>(iy) * static_cast<std::size_t>(f_.nx) + static_cast<std::size_t>(ix);
  }

 private:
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
        const double cx = (static_cast<double>(ix) + 0.5) * f_.res, cy = (static_cast<double>(iy) + 0.5) * f_.res;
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

/// kSparse: the cell's ground is its lowest return(s), which lie on the lower envelope, while
/// its chosen cluster floats or it has no valid cluster (see repairCells, step 2b).
enum CellState : std::uint8_t { kEmpty = 0, kKept = 1, kFloating = 2, kSupported = 3, kHoleFilled = 4, kSparse = 5 };

/// Outcome of the stem fits per cell.
struct StemCells {
  std::vector<std::uint8_t> inside;   ///< the cell centre lies in a fitted cross-section
  std::vector<std::uint8_t> decided;  ///< within reach of a fit: the fit, not fillColumnHoles, decides
  std::vector<float> stem_z;          ///< elevation given to inside cells (z relative to z_ref)
};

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

  // 2. Fits, in parallel over groups.
  const float h_lo = static_cast<float>(cfg.stem_fit_min_height_m), h_hi = static_cast<float>(cfg.stem_fit_max_height_m);
  const auto min_inliers = static_cast<std::size_t>(cfg.stem_fit_min_inliers);
  const double min_arc = cfg.stem_fit_min_arc_deg * M_PI / 180.0;
  const double res = f.res;
  tbb::parallel_for(std::size_t{0}, groups.size(), [&](std::size_t gi) {
    Group& g = groups[gi];
    if (std::isinf(g.base)) return;
    std::vector<float> xy, low;  // band returns; returns below the band (ground level)
    for (int iy = std::max(0, g.y0 - 1); iy <= std::min(ny - 1, g.y1 + 1); ++iy)
      for (int ix = std::max(0, g.x0 - 1); ix <= std::min(nx - 1, g.x1 + 1); ++ix) {
        const std::size_t c = id(ix, iy);
        // Heights above the cell's own ground where it has one (a cell that is not a stem
        // column: its low band is ground), else above the group's lowest ground.
        const float ground = (!cells[c].column && !std::isnan(cells[c].floor)) ? cells[c].floor : g.base;
        const CompactPoint* p = b.points.data() + b.start[c];
        for (std::uint32_t i = 0; i < b.count[c]; ++i) {
          if (!removed.empty() && removed[b.start[c] + i]) continue;
          const float h = p[i].z - ground;
          if (h < h_lo) {
            low.push_back(p[i].x);
            low.push_back(p[i].y);
          }
          if (h < h_lo || h > h_hi) continue;
          xy.push_back(p[i].x);
          xy.push_back(p[i].y);
        }
      }
    const double bx0 = (g.x0 - 1) * res, by0 = (g.y0 - 1) * res, bx1 = (g.x1 + 2) * res, by1 = (g.y1 + 2) * res;
    for (int attempt = 0; attempt < 3 && xy.size() / 2 >= min_inliers; ++attempt) {
      detail::CircleFit fit = detail::fitCircle2d(xy, cfg.stem_fit_tolerance_m, cfg.stem_min_radius_m,
                                                  cfg.stem_max_radius_m, min_inliers, 200);
      if (!fit.ok || fit.arc_coverage_rad + 1e-9 < min_arc || fit.cx < bx0 || fit.cx > bx1 || fit.cy < by0 ||
          fit.cy > by1)
        break;
      // A scanned stem is hollow: no return comes from inside the bark. Foliage (a bush or a
      // low crown against a stem) also holds circles of 15 points within 3 cm, but it has
      // returns inside them too. Allowed: a tenth of the inliers (noise, a branch stub).
      const double hollow = fit.r - 2.0 * cfg.stem_fit_tolerance_m;
      std::size_t interior = 0;
      for (std::size_t i = 0; i < xy.size() / 2; ++i)
        interior += std::hypot(static_cast<double>(xy[2 * i]) - fit.cx, static_cast<double>(xy[2 * i + 1]) - fit.cy) < hollow;
      // Nor does the ground inside a stem return anything: a circle over ground returns is a
      // false fit (an arc of bark and bush points; session 3 found one covering 30 ground cells
      // beside a stem at 2.3 m height).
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
      const int x0 = std::max(0, static_cast<int>(std::floor((fit.cx - reach) / res)));
      const int x1 = std::min(nx - 1, static_cast<int>(std::floor((fit.cx + reach) / res)));
      const int y0 = std::max(0, static_cast<int>(std::floor((fit.cy - reach) / res)));
      const int y1 = std::min(ny - 1, static_cast<int>(std::floor((fit.cy + reach) / res)));
      for (int iy = y0; iy <= y1; ++iy)
        for (int ix = x0; ix <= x1; ++ix) {
          const double d = std::hypot((ix + 0.5) * res - fit.cx, (iy + 0.5) * res - fit.cy);
          if (d > reach) continue;
          const std::size_t c = id(ix, iy);
          if (!out.decided[c]) touched.push_back(c);
          out.decided[c] = 1;
          if (d <= fit.r) out.inside[c] = 1;
        }
      StemFootprint sf;
      sf.center_m = Eigen::Vector2d(f.min_x + fit.cx, f.min_y + fit.cy);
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


/// Floating-cell detection and repair over the grid (sequential: O(cells), ~10 ms per
/// million cells, and trivially independent of the thread count).
///  1. Lower envelope E(c) = min_n z_low(n) + s * d(n, c) by a two-pass chamfer transform.
///  2. floating(c): c_min(c) > E(c) + gap (some cell is lower than terrain of slope s allows).
///  3. Floating cells reachable from kept cells through neighbours whose cluster top is
///     within the support tolerance of their lowest point are kept (stump tops, rims).
///  4. The rest: "interpolate" fills them from kept neighbours' low-band ground, ring by ring;
///     "mark" sets them unknown.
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

  // 1. Chamfer lower envelope.
  const float a = static_cast<float>(cfg.repair_max_slope * f.res);
  const float d = a * static_cast<float>(std::sqrt(2.0));
  // Sparse ground (step 2b) trusts single returns that survived an outlier filter; then they
  // also bound the envelope: under a closed canopy or beside a leaning stem, many cells hold
  // one ground return and no valid ground cluster, and the canopy above them must float.
  const bool sparse_on = cfg.sparse_ground && cfg.ground_cluster == "lowest" && cfg.outlier_removal != "none";
  std::vector<float> env(n, kInf);
  for (std::size_t c = 0; c < n; ++c) {
    if (state[c] == kKept) env[c] = cells[c].z_low;
    if (sparse_on && cells[c].count > 0) env[c] = std::min(env[c], cells[c].min_z);
  }
  for (int iy = 0; iy < ny; ++iy) {
    for (int ix = 0; ix < nx; ++ix) {
      float& e = env[id(ix, iy)];
      if (ix > 0) e = std::min(e, env[id(ix - 1, iy)] + a);
      if (iy > 0) {
        e = std::min(e, env[id(ix, iy - 1)] + a);
        if (ix > 0) e = std::min(e, env[id(ix - 1, iy - 1)] + d);
        if (ix + 1 < nx) e = std::min(e, env[id(ix + 1, iy - 1)] + d);
      }
    }
  }
  for (int iy = ny - 1; iy >= 0; --iy) {
    for (int ix = nx - 1; ix >= 0; --ix) {
      float& e = env[id(ix, iy)];
      if (ix + 1 < nx) e = std::min(e, env[id(ix + 1, iy)] + a);
      if (iy + 1 < ny) {
        e = std::min(e, env[id(ix, iy + 1)] + a);
        if (ix + 1 < nx) e = std::min(e, env[id(ix + 1, iy + 1)] + d);
        if (ix > 0) e = std::min(e, env[id(ix - 1, iy + 1)] + d);
      }
    }
  }
  // 2. Floating cells.
  const float gap = static_cast<float>(cfg.repair_gap_m);
  std::deque<std::size_t> queue;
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
  // 3. Support through surface continuity (BFS; the reached set does not depend on order).
  const float tol = static_cast<float>(cfg.repair_support_tolerance_m);
  for (std::size_t c = 0; c < n; ++c)
    if (state[c] == kKept || state[c] == kSparse) queue.push_back(c);
  while (!queue.empty()) {
    const std::size_t c = queue.front();
    queue.pop_front();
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
          queue.push_back(o);
        }
      }
    }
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
  std::vector<std::size_t> frontier, next;
  std::vector<std::uint8_t> queued(n, 0);
  for (std::size_t c : todo) {
    frontier.push_back(c);
    queued[c] = 1;
  }
  std::vector<float> fresh;
  while (!frontier.empty()) {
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
    if (!progressed) {
      for (std::size_t c : next) elevation[c] = kNaN;  // no kept cell anywhere near
      break;
    }
    frontier.swap(next);
  }
}

/// Fills the unseen inside of stems: a cell without data, or one left floating (a few bark
/// returns only), with >= 3 of its 8 neighbours on a stem's bark chain (>= 5 for a cell with
/// data) takes their mean chain height. Three rounds (each double-buffered, so order-independent) close stems up to ~0.6 m
/// thick. Stems then are solid obstacles although a scanner sees only their bark.
void fillColumnHoles(const Frame& f, const std::vector<CellResult>& cells, std::vector<float>& elevation,
                     std::vector<std::uint8_t>& state, const std::vector<std::uint8_t>& decided, ElevationReport& rep) {
  const int nx = f.nx, ny = f.ny;
  std::vector<std::uint8_t> stem(cells.size(), 0);
  std::vector<float> stem_z(cells.size(), kNaN);
  for (std::size_t c = 0; c < cells.size(); ++c) {
    // Only chains that stand on the ground are a stem's bark: a floating chain is the
    // overhang of a leaning stem, and a sparse-ground cell saw the terrain under its chain.
    // Counting them filled the ground beside a leaning stem with the stem's height.
    stem[c] = cells[c].stem && (state[c] == kKept || state[c] == kSupported || state[c] == kHoleFilled);
    stem_z[c] = cells[c].stem_z;
  }
  for (int round = 0; round < 3; ++round) {
    std::vector<std::pair<std::size_t, float>> fills;
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix);
        // Cells with data are candidates only when nearly enclosed (>= 5 stem neighbours): the
        // corner of a stem's inside holds a few bark returns, a ground cell beside it <= 3.
        const bool weak = state[c] == kEmpty || state[c] == kFloating;
        // A sparse-ground cell saw the ground under it: no stem stands there.
        if (state[c] == kSparse) continue;
        if (!decided.empty() && decided[c]) continue;  // a stem fit decided this cell
        if (!weak && (state[c] != kKept || cells[c].stem)) continue;
        int k = 0;
        double sum = 0.0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int jx = ix + dx, jy = iy + dy;
            if ((dx == 0 && dy == 0) || jx < 0 || jy < 0 || jx >= nx || jy >= ny) continue;
            const std::size_t o = static_cast<std::size_t>(jy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(jx);
            if (stem[o]) {
              ++k;
              sum += static_cast<double>(stem_z[o]);
            }
          }
        if (k >= (weak ? 3 : 5)) fills.emplace_back(c, static_cast<float>(sum / k));
      }
    if (fills.empty()) break;
    for (const auto& [c, v] : fills) {
      if (state[c] == kFloating) --rep.repaired_cells;
      elevation[c] = v;
      state[c] = kHoleFilled;
      stem[c] = 1;
      stem_z[c] = v;
    }
  }
}

/// Runs `fn` in an arena of the configured thread count.
template <class Fn>
void inArena(int threads, Fn&& fn) {
  tbb::task_arena arena(threads);
  arena.execute(fn);
}

int threadCount(const ElevationMapperConfig& cfg) {
  return cfg.num_threads > 0 ? cfg.num_threads : tbb::info::default_concurrency();
}

void report(const ProgressCallback& progress, const char* stage, double fraction) {
  if (progress) progress(stage, fraction);
}

/// Everything after the points are accumulated: bucket, filter, cluster, repair, layers.
GridMap finish(const ElevationMapperConfig& cfg, const Frame& f, PointAccumulator& acc, const GridMap& geometry,
               ElevationReport& rep, const ProgressCallback& progress) {
  Stopwatch sw;
  std::size_t peak = 0;
  rep.points_in = acc.size();
  CellBuckets b = acc.bucket(threadCount(cfg), rep.points_in_bounds, peak);
  rep.bucket_s = sw.elapsedSeconds();
  report(progress, "bucket", 1.0);
  if (rep.points_in_bounds == 0)
    throw InvalidArgument("ElevationMapper: no point of the cloud lies inside the map bounds");

  sw.reset();
  tbb::enumerable_thread_specific<Scratch> tls;
  Engine engine(cfg, f);
  engine.sortAndDownsample(b, tls);
  rep.points_after_downsampling = 0;
  for (std::uint32_t k : b.count) rep.points_after_downsampling += k;
  std::vector<std::uint8_t> removed;
  if (cfg.outlier_removal != "none") {
    removed.assign(b.points.size(), 0);
    if (cfg.outlier_removal == "radius") engine.radiusOutliers(b, removed);
    else detail::pclStatisticalOutliers(b, cfg.outlier_mean_k, cfg.outlier_stddev_mul, removed);
  }
  rep.filter_s = sw.elapsedSeconds();
  report(progress, "filter", 1.0);

  sw.reset();
  std::vector<CellResult> cells(f.cells());
  engine.cluster(b, removed, cells, tls);
  StemCells stems;
  if (cfg.stem_fit && cfg.ground_estimate == "adaptive") {
    Stopwatch sw_stem;
    fitStems(cfg, f, b, removed, cells, stems, rep);
    rep.stem_s = sw_stem.elapsedSeconds();
  }
  const std::size_t cell_bytes = cells.size() * sizeof(CellResult);
  peak = std::max(peak, b.points.size() * sizeof(CompactPoint) + removed.size() + cell_bytes +
                            b.start.size() * sizeof(std::uint64_t) + b.count.size() * sizeof(std::uint32_t));
  { CellBuckets().points.swap(b.points); }
  std::vector<std::uint8_t>().swap(removed);
  rep.cluster_s = sw.elapsedSeconds();
  report(progress, "cluster", 1.0);

  sw.reset();
  std::vector<float> elevation;
  std::vector<std::uint8_t> state;
  repairCells(cfg, f, cells, elevation, state, rep);
  if (!stems.inside.empty()) applyStemInside(stems, elevation, state, rep);
  if (cfg.fill_column_holes) fillColumnHoles(f, cells, elevation, state, stems.decided, rep);
  rep.repair_s = sw.elapsedSeconds();
  report(progress, "repair", 1.0);

  GridMap map = geometry.emptyLike();
  map.setGeoOrigin(geometry.geoOrigin());
  map.setCrsWkt(geometry.crsWkt());
  Layer& l_elev = map.add("elevation");
  Layer& l_raw = map.add("elevation_raw");
  Layer& l_count = map.add("point_count", 0.0f);
  Layer& l_min = map.add("min_z");
  Layer& l_max = map.add("max_z");
  Layer& l_clusters = map.add("cluster_count", 0.0f);
  Layer& l_spread = map.add("ground_spread");
  Layer& l_rep = map.add("ground_repaired");
  Layer& l_stem = map.add("stem", 0.0f);
  auto zOut = [&f](float z) { return std::isnan(z) ? kNaN : static_cast<float>(static_cast<double>(z) + f.z_ref); };
  for (int iy = 0; iy < f.ny; ++iy) {
    for (int ix = 0; ix < f.nx; ++ix) {
      const std::size_t c = engine.cellId(ix, iy);
      const CellResult& r = cells[c];
      l_elev(iy, ix) = zOut(elevation[c]);
      l_raw(iy, ix) = zOut(r.elev_raw);
      l_count(iy, ix) = static_cast<float>(r.count);
      l_min(iy, ix) = zOut(r.min_z);
      l_max(iy, ix) = zOut(r.max_z);
      l_clusters(iy, ix) = static_cast<float>(r.clusters);
      l_spread(iy, ix) = r.spread;
      l_rep(iy, ix) = state[c] == kEmpty ? kNaN : (state[c] == kFloating ? 1.0f : 0.0f);
      if (!stems.inside.empty() && stems.inside[c]) l_stem(iy, ix) = 1.0f;
      if (!std::isnan(r.elev_raw)) ++rep.cells_with_data;
      rep.column_cells += r.column;
      rep.hole_filled_cells += state[c] == kHoleFilled;
      rep.points_after_filtering += r.count;
    }
  }
  rep.cells = f.cells();
  rep.peak_memory_bytes = std::max(peak, cell_bytes + map.layerNames().size() * f.cells() * sizeof(float) +
                                             f.cells() * (2 * sizeof(float) + 2));
  return map;
}

GridMap makeGeometry(const ElevationMapperConfig& cfg, const Eigen::Vector2d& min_src, const Eigen::Vector2d& max_src,
                     const Eigen::Vector3d& origin) {
  Eigen::Vector2d lo = min_src, hi = max_src;
  if (cfg.bounds_m.size() == 4) {
    lo = {cfg.bounds_m[0], cfg.bounds_m[1]};
    hi = {cfg.bounds_m[2], cfg.bounds_m[3]};
  }
  // Bounds are in source coordinates; the map frame is source minus the cloud's origin.
  GridMap g = GridMap::fromBounds(lo - origin.head<2>(), hi - origin.head<2>(), cfg.resolution_m);
  g.setGeoOrigin(origin);
  return g;
}

Frame frameOf(const GridMap& g, double z_ref) {
  Frame f;
  f.min_x = g.minCorner().x();
  f.min_y = g.minCorner().y();
  f.res = g.resolution();
  f.nx = g.cellsX();
  f.ny = g.cellsY();
  f.z_ref = z_ref;
  return f;
}

}  // namespace

ElevationMapper::ElevationMapper(ElevationMapperConfig config) : config_(std::move(config)) { config_.validate(); }

GridMap ElevationMapper::computeMap(const PointCloud& cloud, ElevationReport* report_out,
                                    const ProgressCallback& progress) const {
  require(!cloud.empty(), "ElevationMapper.computeMap: the point cloud is empty");
  cloud.validate("ElevationMapper.computeMap input cloud");
  ElevationReport rep;
  rep.threads = threadCount(config_);
  Stopwatch total;
  GridMap map;
  inArena(rep.threads, [&] {
    Stopwatch sw;
    Eigen::Vector3d lo, hi;
    cloud.bounds(lo, hi);
    const Eigen::Vector3d& o = cloud.origin();
    const GridMap geometry = makeGeometry(config_, (lo + o).head<2>(), (hi + o).head<2>(), o);
    const Frame f = frameOf(geometry, lo.z());
    PointAccumulator acc(f);
    acc.add(cloud.xyz(), Eigen::Vector3d::Zero());
    rep.read_s = sw.elapsedSeconds();
    report(progress, "read", 1.0);
    map = finish(config_, f, acc, geometry, rep, progress);
  });
  rep.total_s = total.elapsedSeconds();
  if (report_out) *report_out = rep;
  return map;
}

GridMap ElevationMapper::computeFromFile(const std::string& path, ElevationReport* report_out,
                                         const ProgressCallback& progress) const {
  ElevationReport rep;
  rep.threads = threadCount(config_);
  Stopwatch total;
  GridMap map;
  io::ReadOptions opts;
  opts.recentre = true;
  opts.read_attributes = false;
  opts.chunk_points = config_.file_chunk_points;
  inArena(rep.threads, [&] {
    Stopwatch sw;
    auto reader = io::PointCloudReader::open(path, opts);
    io::CloudInfo info = reader->info();
    PointCloud chunk;
    if (!info.min.allFinite() || !info.max.allFinite()) {
      // XYZ/CSV: bounds are unknown before reading; one extra pass finds them.
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
      Eigen::Vector3d hi = -lo;
      Eigen::Vector3d origin = Eigen::Vector3d::Zero();
      while (reader->readChunk(chunk, config_.file_chunk_points) > 0) {
        Eigen::Vector3d a, b;
        chunk.bounds(a, b);
        origin = chunk.origin();
        lo = lo.cwiseMin(a + origin);
        hi = hi.cwiseMax(b + origin);
      }
      reader = io::PointCloudReader::open(path, opts);
      info = reader->info();
      info.min = lo;
      info.max = hi;
    }
    if (info.point_count_known && info.point_count == 0)
      throw InvalidArgument("ElevationMapper.computeFromFile: " + path + " holds no points");
    if (!info.min.allFinite() || !info.max.allFinite())
      throw InvalidArgument("ElevationMapper.computeFromFile: " + path + " holds no finite points");
    const GridMap geometry = makeGeometry(config_, info.min.head<2>(), info.max.head<2>(), info.origin);
    GridMap geo_with_crs = geometry;
    geo_with_crs.setCrsWkt(info.crs_wkt);
    const Frame f = frameOf(geometry, info.min.z() - info.origin.z());
    PointAccumulator acc(f);
    if (info.point_count_known) acc.reserve(static_cast<std::size_t>(info.point_count));
    std::uint64_t read = 0;
    while (reader->readChunk(chunk, config_.file_chunk_points) > 0) {
      acc.add(chunk.xyz(), chunk.origin() - info.origin);
      read += chunk.size();
      if (progress && info.point_count_known && info.point_count > 0)
        progress("read", std::min(0.99, static_cast<double>(read) / static_cast<double>(info.point_count)));
    }
    if (acc.size() == 0) throw InvalidArgument("ElevationMapper.computeFromFile: " + path + " holds no points");
    rep.read_s = sw.elapsedSeconds();
    report(progress, "read", 1.0);
    map = finish(config_, f, acc, geo_with_crs, rep, progress);
  });
  rep.total_s = total.elapsedSeconds();
  if (report_out) *report_out = rep;
  return map;
}

}  // namespace sylva::mapping
