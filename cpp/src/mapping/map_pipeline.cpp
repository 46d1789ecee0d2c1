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
  Stopwatch watch;
  MapPipelineResult result;
  result.map = ElevationMapper(config_.elevation).computeMap(cloud, &result.elevation, progress);
  if (progress) progress("traversability", 0.0);
  recompute(result, corrections);
  if (progress) progress("traversability", 1.0);
  result.total_s = watch.elapsedSeconds();
  return result;
}

MapPipelineResult MapPipeline::runFromFile(const std::string& path, const MapCorrections* corrections,
                                           const ProgressCallback& progress) const {
  Stopwatch watch;
  MapPipelineResult result;
  result.map = ElevationMapper(config_.elevation).computeFromFile(path, &result.elevation, progress);
  if (progress) progress("traversability", 0.0);
  recompute(result, corrections);
  if (progress) progress("traversability", 1.0);
  result.total_s = watch.elapsedSeconds();
  return result;
}

}  // namespace sylva::mapping
