#include "sylva/mapping/map_pipeline.hpp"

#include "sylva/mapping/map_setup.hpp"

namespace sylva::mapping {

MapPipeline::MapPipeline(MapPipelineConfig config) : config_(std::move(config)) { config_.validate(); }

void MapPipeline::recompute(MapPipelineResult& result, const MapCorrections* corrections) const {
  result.filled_cells = fillHoles(result.map, config_.traversability.elevation_layer, config_.hole_filling);
  result.traversability = Traversability(config_.traversability).compute(result.map, corrections);
  result.occupancy = Occupancy(config_.occupancy).compute(result.map, corrections);
  result.warnings = diagnoseMap(result, config_);
}

MapPipelineResult MapPipeline::run(const PointCloud& cloud, const MapCorrections* corrections,
                                   const ProgressCallback& progress) const {
  return runStreamed([&](MapPipelineResult& r) {
    return ElevationMapper(config_.elevation).computeMap(cloud, &r.elevation, progress);
  }, corrections, progress);
}

MapPipelineResult MapPipeline::runFromFile(const std::string& path, const MapCorrections* corrections,
                                           const ProgressCallback& progress) const {
  return runStreamed([&](MapPipelineResult& r) {
    return ElevationMapper(config_.elevation).computeFromFile(path, &r.elevation, progress);
  }, corrections, progress);
}

MapPipelineResult MapPipeline::runFromChunks(const io::CloudInfo& info, const ElevationMapper::NextChunk& next,
                                             const MapCorrections* corrections, const ProgressCallback& progress) const {
  return runStreamed([&](MapPipelineResult& r) {
    return ElevationMapper(config_.elevation).computeFromChunks(info, next, &r.elevation, progress);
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
