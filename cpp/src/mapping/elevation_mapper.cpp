// ElevationMapper: point cloud -> elevation map. See elevation_mapper.hpp for the pipeline
// and docs/mapping_elevation.md for the equations and the choice of defaults. This file runs
// the stages (one file each, declared in elevation_detail.hpp) and builds the layers.
#include "sylva/mapping/elevation_mapper.hpp"

#include <tbb/info.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "elevation_detail.hpp"
#include "point_buckets.hpp"
#include "sylva/core/error.hpp"
#include "sylva/io/point_cloud_io.hpp"

namespace sylva::mapping {

namespace {

using namespace detail;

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
  for (std::uint32_t k : b.count) rep.cells_with_points += k > 0;
  sortAndDownsample(cfg, f, b);
  rep.points_after_downsampling = 0;
  for (std::uint32_t k : b.count) rep.points_after_downsampling += k;
  std::vector<std::uint8_t> removed;
  if (cfg.outlier_removal != "none") {
    removed.assign(b.points.size(), 0);
    if (cfg.outlier_removal == "radius") markRadiusOutliers(cfg, f, b, removed);
    else detail::pclStatisticalOutliers(b, cfg.outlier_mean_k, cfg.outlier_stddev_mul, removed);
  }
  rep.filter_s = sw.elapsedSeconds();
  report(progress, "filter", 1.0);

  sw.reset();
  std::vector<CellResult> cells(f.cells());
  clusterCells(cfg, f, b, removed, cells);
  if (cfg.walls) extendRuns(cfg, f, b, removed, cells);
  std::vector<std::uint8_t> leaning;
  if (cfg.walls && cfg.wall_max_lean_deg > 0.0) markLeaningTrunks(cfg, f, b, removed, cells, leaning);
  StemCells stems;
  if (cfg.stem_fit && cfg.ground_estimate == "adaptive") {
    Stopwatch sw_stem;
    fitStems(cfg, f, b, removed, cells, stems, rep);
    rep.stem_s = sw_stem.elapsedSeconds();
  }
  std::vector<float> elevation;
  std::vector<std::uint8_t> state;
  const bool smrf = cfg.ground_filter == "smrf";
  if (smrf) smrfGround(cfg, f, b, removed, cells, elevation, state, rep);
  const std::size_t cell_bytes = cells.size() * sizeof(CellResult);
  peak = std::max(peak, b.points.size() * sizeof(CompactPoint) + removed.size() + cell_bytes +
                            b.start.size() * sizeof(std::uint64_t) + b.count.size() * sizeof(std::uint32_t));
  { CellBuckets().points.swap(b.points); }
  std::vector<std::uint8_t>().swap(removed);
  rep.cluster_s = sw.elapsedSeconds();
  report(progress, "cluster", 1.0);

  sw.reset();
  if (!smrf) repairCells(cfg, f, cells, elevation, state, rep);
  if (!stems.inside.empty()) applyStemInside(stems, elevation, state, rep);
  if (cfg.fill_column_holes) fillColumnHoles(f, cells, elevation, state, stems.decided, rep);
  std::vector<std::uint8_t> wall;
  if (cfg.walls) markWalls(cfg, f, cells, stems, leaning, wall, rep);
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
  Layer* l_wall = cfg.walls ? &map.add("wall", 0.0f) : nullptr;
  auto zOut = [&f](float z) { return std::isnan(z) ? kNaN : static_cast<float>(static_cast<double>(z) + f.z_ref); };
  for (int iy = 0; iy < f.ny; ++iy) {
    for (int ix = 0; ix < f.nx; ++ix) {
      const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(f.nx) + static_cast<std::size_t>(ix);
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
      if (l_wall && wall[c]) (*l_wall)(iy, ix) = 1.0f;
      if (!std::isnan(r.elev_raw)) ++rep.cells_with_data;
      rep.cells_below_min_points += r.count < static_cast<std::uint32_t>(cfg.min_points_per_cell) && b.count[c] > 0;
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

/// The map's geometry (map frame = source - origin) and the frame of its compact coordinates.
/// `min_z_map`: the cloud's lowest z (map frame), the compact z origin without a frame origin.
struct Geometry {
  GridMap grid;
  Frame frame;
};

Geometry makeGeometry(const ElevationMapperConfig& cfg, const Eigen::Vector2d& min_src, const Eigen::Vector2d& max_src,
                      double min_z_map, const Eigen::Vector3d& origin) {
  Eigen::Vector2d lo = min_src, hi = max_src;
  if (cfg.bounds_m.size() == 4) {
    lo = {cfg.bounds_m[0], cfg.bounds_m[1]};
    hi = {cfg.bounds_m[2], cfg.bounds_m[3]};
  }
  Geometry out;
  Frame& f = out.frame;
  const double res = cfg.resolution_m;
  if (cfg.frame_origin_m.empty()) {
    // Bounds are in source coordinates; the map frame is source minus the cloud's origin.
    out.grid = GridMap::fromBounds(lo - origin.head<2>(), hi - origin.head<2>(), res);
    f.origin_x = out.grid.minCorner().x();
    f.origin_y = out.grid.minCorner().y();
    f.z_ref = min_z_map;
  } else {
    // The lattice of the frame origin: the map starts at the cell holding `lo` (a corner
    // within 1e-6 cells of a lattice line counts as on it, so bounds computed as origin +
    // k * res in another program give cell k), and covers `hi`.
    const Eigen::Vector3d o(cfg.frame_origin_m[0], cfg.frame_origin_m[1], cfg.frame_origin_m[2]);
    require((hi.array() >= lo.array()).all(), "ElevationMapper: map bounds must have max >= min");
    const double kx = std::floor((lo.x() - o.x()) / res + 1e-6), ky = std::floor((lo.y() - o.y()) / res + 1e-6);
    const double nx = std::floor((hi.x() - o.x()) / res - kx) + 1.0, ny = std::floor((hi.y() - o.y()) / res - ky) + 1.0;
    require(std::fabs(kx) < 1e15 && std::fabs(ky) < 1e15, "ElevationMapper: frame_origin_m is too far from the cloud");
    require(nx * ny < 2.0e9, "ElevationMapper: grid of " + std::to_string(nx) + " x " + std::to_string(ny) +
                                 " cells is too large");
    f.origin_x = o.x() - origin.x();
    f.origin_y = o.y() - origin.y();
    f.z_ref = o.z() - origin.z();
    f.lattice_x = static_cast<std::int64_t>(kx);
    f.lattice_y = static_cast<std::int64_t>(ky);
    out.grid = GridMap(Eigen::Vector2d(f.origin_x + kx * res, f.origin_y + ky * res), res, static_cast<int>(nx),
                       static_cast<int>(ny));
  }
  out.grid.setGeoOrigin(origin);
  f.min_x = out.grid.minCorner().x();
  f.min_y = out.grid.minCorner().y();
  f.res = out.grid.resolution();
  f.nx = out.grid.cellsX();
  f.ny = out.grid.cellsY();
  return out;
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
    const Geometry geo = makeGeometry(config_, (lo + o).head<2>(), (hi + o).head<2>(), lo.z(), o);
    PointAccumulator acc(geo.frame);
    acc.add(cloud.xyz(), Eigen::Vector3d::Zero());
    rep.read_s = sw.elapsedSeconds();
    report(progress, "read", 1.0);
    map = finish(config_, geo.frame, acc, geo.grid, rep, progress);
  });
  rep.total_s = total.elapsedSeconds();
  if (report_out) *report_out = rep;
  return map;
}

GridMap ElevationMapper::computeFromFile(const std::string& path, ElevationReport* report_out,
                                         const ProgressCallback& progress) const {
  io::ReadOptions opts;
  opts.recentre = true;
  opts.read_attributes = false;
  opts.chunk_points = config_.file_chunk_points;
  auto reader = io::PointCloudReader::open(path, opts);
  io::CloudInfo info = reader->info();
  PointCloud chunk;
  if (!info.min.allFinite() || !info.max.allFinite()) {
    // XYZ/CSV: bounds are unknown before reading; one extra pass finds them.
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d hi = -lo;
    while (reader->readChunk(chunk, config_.file_chunk_points) > 0) {
      Eigen::Vector3d a, b;
      chunk.bounds(a, b);
      lo = lo.cwiseMin(a + chunk.origin());
      hi = hi.cwiseMax(b + chunk.origin());
    }
    reader = io::PointCloudReader::open(path, opts);
    info = reader->info();
    info.min = lo;
    info.max = hi;
  }
  const std::size_t chunk_points = config_.file_chunk_points;
  return computeStreamed("ElevationMapper.computeFromFile: " + path, info, [&](PointCloud& out) { return reader->readChunk(out, chunk_points); }, report_out,
                         progress);
}

GridMap ElevationMapper::computeFromChunks(const io::CloudInfo& info, const NextChunk& next, ElevationReport* report_out,
                                           const ProgressCallback& progress) const {
  return computeStreamed("ElevationMapper.computeFromChunks: the cloud", info, next, report_out, progress);
}

GridMap ElevationMapper::computeStreamed(const std::string& source, const io::CloudInfo& info, const NextChunk& next,
                                         ElevationReport* report_out, const ProgressCallback& progress) const {
  ElevationReport rep;
  rep.threads = threadCount(config_);
  Stopwatch total;
  GridMap map;
  if (info.point_count_known && info.point_count == 0)
    throw InvalidArgument(source + " holds no points");
  if (!info.min.allFinite() || !info.max.allFinite())
    throw InvalidArgument(source + " holds no finite points");
  inArena(rep.threads, [&] {
    Stopwatch sw;
    Geometry geo = makeGeometry(config_, info.min.head<2>(), info.max.head<2>(), info.min.z() - info.origin.z(), info.origin);
    geo.grid.setCrsWkt(info.crs_wkt);
    const Frame& f = geo.frame;
    PointAccumulator acc(f);
    if (info.point_count_known) acc.reserve(static_cast<std::size_t>(info.point_count));
    PointCloud chunk;
    std::uint64_t read = 0;
    while (next(chunk) > 0) {
      acc.add(chunk.xyz(), chunk.origin() - info.origin);
      read += chunk.size();
      if (progress && info.point_count_known && info.point_count > 0)
        progress("read", std::min(0.99, static_cast<double>(read) / static_cast<double>(info.point_count)));
    }
    if (acc.size() == 0) throw InvalidArgument(source + " holds no points");
    rep.read_s = sw.elapsedSeconds();
    report(progress, "read", 1.0);
    map = finish(config_, f, acc, geo.grid, rep, progress);
  });
  rep.total_s = total.elapsedSeconds();
  if (report_out) *report_out = rep;
  return map;
}

}  // namespace sylva::mapping
