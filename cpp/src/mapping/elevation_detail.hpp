#pragma once
// Internal pieces of ElevationMapper shared by its translation units (not installed): the
// compact point storage, the per-cell results and the stages of the pipeline, one file each.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

#include "sylva/mapping/elevation_mapper.hpp"

namespace sylva::mapping {
struct MapPipelineConfig;  // map_pipeline.hpp
}  // namespace sylva::mapping

namespace sylva::mapping::detail {

/// Large buffers (>= 8 MB) are 2 MB aligned and, on Linux, advised as transparent huge pages:
/// page faults on fresh memory are a large share of a pass over 100 M points otherwise
/// (512 times fewer faults). Smaller ones come from operator new.
void* allocateBuffer(std::size_t bytes);
void freeBuffer(void* p, std::size_t bytes) noexcept;

/// Allocator that default-initialises (no zero fill): resizing the big point buffers then
/// costs no memset pass over gigabytes that are written right after.
template <class T>
struct DefaultInitAllocator {
  using value_type = T;
  DefaultInitAllocator() noexcept = default;
  template <class U>
  DefaultInitAllocator(const DefaultInitAllocator<U>&) noexcept {}  // NOLINT(google-explicit-constructor)
  T* allocate(std::size_t n) { return static_cast<T*>(allocateBuffer(n * sizeof(T))); }
  void deallocate(T* p, std::size_t n) noexcept { freeBuffer(p, n * sizeof(T)); }
  template <class U>
  bool operator==(const DefaultInitAllocator<U>&) const noexcept { return true; }
  template <class U>
  bool operator!=(const DefaultInitAllocator<U>&) const noexcept { return false; }
  template <class U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible<U>::value) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};
template <class T>
using PodVector = std::vector<T, DefaultInitAllocator<T>>;

/// A point stored compactly: x, y relative to the map's min corner, z relative to a
/// reference height. 12 bytes, so 100 M points take 1.2 GB (doubles would take 2.4 GB).
struct CompactPoint {
  float x;
  float y;
  float z;
};

/// Points grouped by cell: cell c holds points[start[c] .. start[c] + count[c]). Cells are
/// laid out tile by tile (not in id order); downsampling shrinks count[c] in place.
struct CellBuckets {
  PodVector<CompactPoint> points;
  std::vector<std::uint64_t> start;  ///< cells + 1 entries (the last is the total)
  std::vector<std::uint32_t> count;  ///< cells entries
};

/// Marks (removed[i] = 1) the statistical outliers of PCL's StatisticalOutlierRemoval among
/// the first count[c] points of every cell. Implemented in elevation_mapper_pcl.cpp, the one
/// file that includes PCL.
void pclStatisticalOutliers(const CellBuckets& buckets, int mean_k, double stddev_mul,
                            std::vector<std::uint8_t>& removed);

/// A circle fitted to the horizontal positions of bark returns.
struct CircleFit {
  bool ok = false;
  double cx = 0.0, cy = 0.0, r = 0.0;
  std::size_t inliers = 0;
  double rms_m = 0.0;          ///< RMS of the inliers' distance to the circle
  double arc_coverage_rad = 0.0;  ///< angular extent seen (occupied 1/16 sectors)
  std::vector<std::uint32_t> inlier_index;  ///< into the input
};

/// RANSAC circle fit (PCL SampleConsensusModelCircle2D + RandomSampleConsensus, PCL's fixed
/// seed, so the result is reproducible) followed by PCL's Levenberg-Marquardt refinement on
/// the inliers. `xy` holds 2 floats a point. ok = false when no circle with a radius in
/// [r_min, r_max] has at least min_inliers inliers. Implemented in elevation_stems_pcl.cpp.
CircleFit fitCircle2d(const std::vector<float>& xy, double tolerance_m, double r_min, double r_max,
                      std::size_t min_inliers, int max_iterations);

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

/// Grid geometry and the frame of the compact coordinates. The compact coordinates are
/// relative to (origin_x, origin_y, z_ref) in the map frame, a corner of the cell lattice;
/// the map's cell (0, 0) is cell (lattice_x, lattice_y) of that lattice. Every position a
/// stage computes from a cell index goes through cellEdge(), so that a map computed in tiles
/// with one frame origin (ElevationMapperConfig::frame_origin_m) does the same arithmetic in
/// every tile. Without an origin: the map's min corner, lattice (0, 0) and the lowest z.
/// A box of cells [x0, x1) x [y0, y1) of a map.
struct CellBox {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
  bool contains(int ix, int iy) const { return ix >= x0 && ix < x1 && iy >= y0 && iy < y1; }
  /// Grown by `cells` on every side, clipped to the nx x ny map.
  CellBox grown(int cells, int nx, int ny) const;
  /// The whole nx x ny map.
  static CellBox whole(int nx, int ny) { return CellBox{0, 0, nx, ny}; }
};

/// The cells of `grid` that hold a point of the box [min_x, min_y, max_x, max_y] (source
/// coordinates: the grid's map frame plus its geo origin), clipped to the grid; a minimum
/// within 1e-6 cells of a cell edge counts as on it, as for the map's bounds
/// (ElevationMapperConfig::needed_box_m). The whole grid for an empty `box_m`.
CellBox cellsOfBox(const GridMap& grid, const std::vector<double>& box_m);

/// How far around the cells whose elevation layers are needed each stage must compute
/// (cells; tile_halo.cpp, from the reaches of the stages after it): `openings`, SMRF's object
/// flags (the openings and the low-outlier closing read only the cells' lowest returns, over
/// the whole halo); `cells`, every other per-cell result of the clustering pass and the
/// stages after it.
struct NeededMargins {
  int openings = 0;
  int cells = 0;
};
NeededMargins neededMargins(const ElevationMapperConfig& cfg);
/// Sets every layer of `map` to NaN (unknown) outside `keep` (elevation_frame.cpp).
void clearOutside(GridMap& map, const CellBox& keep);
/// How far the pipeline's stages after the elevation mapper (hole filling, traversability)
/// read the elevation (cells; tile_halo.cpp).
int afterElevationCells(const MapPipelineConfig& config);

struct Frame {
  /// Cells whose elevation layers are needed (ElevationMapperConfig::needed_box_m; the whole
  /// map by default), and the boxes the stages compute over so that those cells are exact
  /// (NeededMargins): `openings_box` for SMRF's object flags, `full_box` for every other
  /// per-cell result. Outside full_box the clustering pass gives only a cell's count and
  /// lowest and highest return.
  CellBox needed_box, openings_box, full_box;
  double min_x = 0.0;  ///< the map's min corner (map frame)
  double min_y = 0.0;
  double res = 0.1;
  int nx = 0;
  int ny = 0;
  double origin_x = 0.0;  ///< origin of the compact x, y (map frame)
  double origin_y = 0.0;
  double z_ref = 0.0;     ///< origin of the compact z (map frame)
  std::int64_t lattice_x = 0;
  std::int64_t lattice_y = 0;
  std::size_t cells() const { return static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny); }
  /// Compact x of the lower edge of column ix (cellEdgeY: of row iy); ix may lie outside the map.
  double cellEdgeX(double ix) const { return (static_cast<double>(lattice_x) + ix) * res; }
  double cellEdgeY(double iy) const { return (static_cast<double>(lattice_y) + iy) * res; }
  /// Column (row) of the map holding compact x (y); may lie outside [0, nx).
  int columnOf(double x) const { return static_cast<int>(std::floor(x / res) - static_cast<double>(lattice_x)); }
  int rowOf(double y) const { return static_cast<int>(std::floor(y / res) - static_cast<double>(lattice_y)); }
};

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
  /// The lowest vertical run of the cell's points (gaps <= column_max_gap_m) that rises at
  /// least wall_min_own_height_m: its base and top; NaN when there is none. run_reach: how
  /// high the run continues through the points of the cell and its 8 neighbours (a leaning
  /// trunk's bark leaves a 0.1 m cell within a metre or two). See trunk_walls.cpp.
  float run_base = kNaN;
  float run_top = kNaN;
  float run_reach = kNaN;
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

/// Widest stem group (cells, in x or y) whose stem is fitted: a stem of radius
/// stem_max_radius_m puts bark into at most ceil(2 r / res) + 1 columns, and the group takes
/// in stem cells up to 2 cells beside them (a second stem's bark, a branch's broken base).
inline int stemGroupMaxCells(const ElevationMapperConfig& cfg) {
  return static_cast<int>(std::ceil(2.0 * cfg.stem_max_radius_m / cfg.resolution_m - 1e-9)) + 3;
}

/// Widest hole (cells, in x or y) that walls fill as a trunk's inside: the cells whose centre
/// lies in a cross-section of radius stem_max_radius_m.
inline int wallHoleMaxCells(const ElevationMapperConfig& cfg) {
  return static_cast<int>(std::floor(2.0 * cfg.stem_max_radius_m / cfg.resolution_m + 1e-9)) + 1;
}

/// Longest chain of runs that marks a leaning trunk's cells (trunk_walls.cpp, step 1b).
int leanChainCells(const ElevationMapperConfig& cfg);

/// Cells a distance covers (floor(d / res)): the steps of the bounded repair stages.
inline int cellsWithin(double distance_m, double res) { return static_cast<int>(std::floor(distance_m / res + 1e-9)); }

/// Union-find root with path halving.
inline std::uint32_t findRoot(std::vector<std::uint32_t>& parent, std::uint32_t i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];  // path halving
    i = parent[i];
  }
  return i;
}

class PointAccumulator;  // point_buckets.hpp

/// The map's geometry (map frame = source - origin) and the frame of its compact coordinates.
struct MapGeometry {
  GridMap grid;
  Frame frame;
};
/// From the cloud's bounds min_src, max_src (source coordinates), config.bounds_m and
/// config.frame_origin_m; `min_z_map`: the cloud's lowest z (map frame), the compact z origin
/// without a frame origin; `origin`: the cloud's origin (elevation_frame.cpp).
MapGeometry makeGeometry(const ElevationMapperConfig& cfg, const Eigen::Vector2d& min_src, const Eigen::Vector2d& max_src,
                         double min_z_map, const Eigen::Vector3d& origin);

/// What the stages leave for the layers (z relative to Frame::z_ref).
struct StageResults {
  std::vector<CellResult> cells;
  std::vector<float> elevation;            ///< ground after the repair
  std::vector<std::uint8_t> state;         ///< CellState per cell
  StemCells stems;
  std::vector<std::uint8_t> wall;          ///< 0, 1 wall, 2 inside (empty without config.walls)
  std::vector<std::uint32_t> bucket_count;  ///< points per cell after downsampling, before filtering
  std::size_t peak_bytes = 0;              ///< largest size of the stages' buffers
};
/// Runs the stages below, in their order, on the accumulated points, with `threads` blocks
/// for the bucketing; fills the report's timings and counts (elevation_stages.cpp).
StageResults runStages(const ElevationMapperConfig& cfg, const Frame& f, int threads, PointAccumulator& acc,
                       ElevationReport& rep, const ProgressCallback& progress);
/// The map's layers from the stages' results on `geometry`, and the report's per-cell counts
/// (elevation_layers.cpp).
GridMap elevationLayers(const ElevationMapperConfig& cfg, const Frame& f, const StageResults& s,
                        const GridMap& geometry, ElevationReport& rep);

// ---- The stages of ElevationMapper, in the order runStages() (elevation_stages.cpp) runs them ----

/// Buffers of SMRF's square filters (airborne_ground.cpp), kept across the openings of one
/// map: each opening of a large grid would otherwise allocate grids of its own, which above
/// glibc's largest mmap threshold (32 MB: about 8 M cells) are fresh pages to fault in and zero
/// every time, so the openings' cost grew faster than the cells.
struct SquareScratch {
  std::vector<float> g, h;                // the column pass's padded grids
  std::vector<float> row_g, row_h, line;  // the row pass's
};

/// Morphological opening of the nx x ny surface z (NaN = no data) by the (2k+1)^2 square,
/// into e (airborne_ground.cpp; the SMRF openings).
void openSquare(const std::vector<float>& z, int nx, int ny, int k, std::vector<float>& e, SquareScratch& s);
/// The same over the cells of `box` of the grid z (nx columns), into e (box.width() x
/// box.height()): the opening of z restricted to the box.
void openSquareIn(const std::vector<float>& z, int nx, const CellBox& box, int k, std::vector<float>& e,
                  SquareScratch& s);

/// Sorts each cell by z and voxel-downsamples it in place (cell_clusters.cpp).
void sortAndDownsample(const ElevationMapperConfig& cfg, const Frame& f, CellBuckets& b);
/// Radius outlier removal through the buckets (cell_clusters.cpp).
void markRadiusOutliers(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
                        std::vector<std::uint8_t>& removed);
/// Euclidean clusters, ground cluster and ground estimate of every cell (cell_clusters.cpp).
void clusterCells(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
                  const std::vector<std::uint8_t>& removed, std::vector<CellResult>& out);
/// Continues each cell's run (CellResult::run_base) through its 3 x 3 neighbourhood (cell_clusters.cpp).
void extendRuns(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
                const std::vector<std::uint8_t>& removed, std::vector<CellResult>& cells);
/// Circle fits to the bark of each stem; decides stem vs ground cells near them (stem_footprints.cpp).
void fitStems(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
              const std::vector<std::uint8_t>& removed, std::vector<CellResult>& cells, StemCells& out,
              ElevationReport& rep);
/// After the repair: fitted stems' inside cells take the stem height (stem_footprints.cpp).
void applyStemInside(const StemCells& s, std::vector<float>& elevation, std::vector<std::uint8_t>& state,
                     ElevationReport& rep);
/// Floating-cell detection, sparse ground and repair (floating_repair.cpp).
void repairCells(const ElevationMapperConfig& cfg, const Frame& f, const std::vector<CellResult>& cells,
                 std::vector<float>& elevation, std::vector<std::uint8_t>& state, ElevationReport& rep);
/// Ground of airborne scans (ground_filter "smrf"): elevation and state of every cell, in
/// place of repairCells (airborne_ground.cpp).
void smrfGround(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
                const std::vector<std::uint8_t>& removed, const std::vector<CellResult>& cells,
                std::vector<float>& elevation, std::vector<std::uint8_t>& state, ElevationReport& rep);
/// Walls of returns rising from the ground (a trunk's bark) and the cells they enclose, as
/// layer "wall", whatever the ground estimate did (trunk_walls.cpp).
void markWalls(const ElevationMapperConfig& cfg, const Frame& f, const std::vector<CellResult>& cells,
               const StemCells& stems, const std::vector<std::uint8_t>& leaning, std::vector<std::uint8_t>& wall,
               ElevationReport& rep);
/// Cells on the staircase of runs of a leaning trunk (trunk_walls.cpp, step 1b), for markWalls;
/// reads the points, so it runs before they are released.
void markLeaningTrunks(const ElevationMapperConfig& cfg, const Frame& f, const CellBuckets& b,
                       const std::vector<std::uint8_t>& removed, const std::vector<CellResult>& cells,
                       std::vector<std::uint8_t>& leaning);
/// Fills the unseen inside of stems not decided by a fit (stem_fill.cpp).
void fillColumnHoles(const Frame& f, const std::vector<CellResult>& cells, std::vector<float>& elevation,
                     std::vector<std::uint8_t>& state, const std::vector<std::uint8_t>& decided, ElevationReport& rep);

}  // namespace sylva::mapping::detail
