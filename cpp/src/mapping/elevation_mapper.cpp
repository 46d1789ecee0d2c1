// ElevationMapper: point cloud -> elevation map. See elevation_mapper.hpp for the pipeline
// and docs/mapping_elevation.md for the equations and the choice of defaults. This file feeds
// the points in (a cloud in memory, a file streamed in chunks, chunks already read) in an
// arena of the configured threads; the stages run in elevation_stages.cpp, the layers are
// made in elevation_layers.cpp and the map's geometry in elevation_frame.cpp.
#include "sylva/mapping/elevation_mapper.hpp"

#include <tbb/info.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <limits>
#include <utility>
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

/// Everything after the points are accumulated: the stages, then the layers.
GridMap finish(const ElevationMapperConfig& cfg, const Frame& f, PointAccumulator& acc, const GridMap& geometry,
               ElevationReport& rep, const ProgressCallback& progress) {
  const StageResults results = runStages(cfg, f, threadCount(cfg), acc, rep, progress);
  GridMap map = elevationLayers(cfg, f, results, geometry, rep);
  clearOutside(map, f.needed_box);
  return map;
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
    const MapGeometry geo = makeGeometry(config_, (lo + o).head<2>(), (hi + o).head<2>(), lo.z(), o);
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
  // The reader decodes on the mapper's threads: it is opened outside the mapper's arena, where
  // 0 would take every core.
  opts.threads = static_cast<std::size_t>(std::max(0, config_.num_threads));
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
    MapGeometry geo = makeGeometry(config_, info.min.head<2>(), info.max.head<2>(), info.min.z() - info.origin.z(), info.origin);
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
