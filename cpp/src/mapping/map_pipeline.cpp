#include "sylva/mapping/map_pipeline.hpp"

#include <tbb/task_arena.h>

#include "elevation_detail.hpp"
#include "sylva/mapping/map_setup.hpp"

namespace sylva::mapping {

namespace {

/// The elevation mapper's configuration: with a needed box, the box grown by the reach of the
/// stages after the mapper (hole filling, traversability) and a cell against rounding, so that
/// every layer of the needed cells is exact.
ElevationMapperConfig elevationConfig(const MapPipelineConfig& config) {
  ElevationMapperConfig e = config.elevation;
  if (e.needed_box_m.size() == 4) {
    const double grow = (detail::afterElevationCells(config) + 1) * e.resolution_m;
    e.needed_box_m = {e.needed_box_m[0] - grow, e.needed_box_m[1] - grow, e.needed_box_m[2] + grow,
                      e.needed_box_m[3] + grow};
  }
  return e;
}

}  // namespace

MapPipeline::MapPipeline(MapPipelineConfig config) : config_(std::move(config)) { config_.validate(); }

void MapPipeline::recompute(MapPipelineResult& result, const MapCorrections* corrections) const {
  auto stages = [&] {
    result.filled_cells = fillHoles(result.map, config_.traversability.elevation_layer, config_.hole_filling);
    result.traversability = Traversability(config_.traversability).compute(result.map, corrections);
    result.occupancy = Occupancy(config_.occupancy).compute(result.map, corrections);
  };
  // The parallel loops (traversability's) on at most elevation.num_threads threads, as the
  // elevation mapper's: `sylva map` with num_threads 1 and each tile of a regional job (one
  // per core) use one core.
  if (config_.elevation.num_threads > 0) {
    tbb::task_arena arena(config_.elevation.num_threads);
    arena.execute(stages);
  } else {
    stages();
  }
  // With a needed box, its cells alone are the map's (the others were computed only as far
  // as those read them).
  detail::clearOutside(result.map, detail::cellsOfBox(result.map, config_.elevation.needed_box_m));
  result.warnings = diagnoseMap(result, config_);
}

MapPipelineResult MapPipeline::run(const PointCloud& cloud, const MapCorrections* corrections,
                                   const ProgressCallback& progress) const {
  return runStreamed([&](MapPipelineResult& r) {
    return ElevationMapper(elevationConfig(config_)).computeMap(cloud, &r.elevation, progress);
  }, corrections, progress);
}

MapPipelineResult MapPipeline::runFromFile(const std::string& path, const MapCorrections* corrections,
                                           const ProgressCallback& progress) const {
  return runStreamed([&](MapPipelineResult& r) {
    return ElevationMapper(elevationConfig(config_)).computeFromFile(path, &r.elevation, progress);
  }, corrections, progress);
}

MapPipelineResult MapPipeline::runFromChunks(const io::CloudInfo& info, const ElevationMapper::NextChunk& next,
                                             const MapCorrections* corrections, const ProgressCallback& progress) const {
  return runStreamed([&](MapPipelineResult& r) {
    return ElevationMapper(elevationConfig(config_)).computeFromChunks(info, next, &r.elevation, progress);
  }, corrections, progress);
}

MapPipelineResult MapPipeline::runStreamed(const std::function<GridMap(MapPipelineResult&)>& elevation,
                                           const MapCorrections* corrections, const ProgressCallback& progress) const {
  Stopwatch watch;
  MapPipelineResult result;
  result.map = elevation(result);
  if (progress) progress("traversability", 0.0);
  recompute(result, corrections);
  if (progress) progress("traversability", 1.0);
  result.total_s = watch.elapsedSeconds();
  return result;
}

}  // namespace sylva::mapping
