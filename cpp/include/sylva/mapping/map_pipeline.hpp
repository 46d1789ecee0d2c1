#pragma once
// The whole mapping step in one call, as the paper runs it offline (Sec. 5.1, 8.2.1):
// point cloud -> elevation map -> traversability (with the operator's corrections) ->
// occupancy. C++ embedders and the `sylva map` command both use this.
#include <functional>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/mapping/elevation_mapper.hpp"
#include "sylva/mapping/grid_map.hpp"
#include "sylva/mapping/hole_filling.hpp"
#include "sylva/mapping/map_corrections.hpp"
#include "sylva/mapping/occupancy.hpp"
#include "sylva/mapping/traversability.hpp"

namespace sylva::mapping {

/// The configuration of every stage of MapPipeline (YAML: one section per stage).
struct MapPipelineConfig {
  ElevationMapperConfig elevation;      ///< point cloud -> elevation layers
  HoleFillingConfig hole_filling;       ///< small elevation holes filled before traversability
  TraversabilityConfig traversability;  ///< slope, roughness, step -> traversability
  OccupancyConfig occupancy;            ///< traversability and walls -> occupancy

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v) {
    v.nested("elevation", elevation);
    v.nested("hole_filling", hole_filling);
    v.nested("traversability", traversability);
    v.nested("occupancy", occupancy);
  }
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const {
    elevation.validate();
    hole_filling.validate();
    traversability.validate();
    occupancy.validate();
  }
};

/// A map computed by MapPipeline, with the report of each stage.
struct MapPipelineResult {
  GridMap map;  ///< every layer: elevation..., slope, roughness, step_height, traversability, occupancy
  ElevationReport elevation;            ///< what the elevation mapper did
  TraversabilityResult traversability;  ///< cells and time of the traversability stage
  OccupancyResult occupancy;            ///< obstacle and free cells
  std::size_t filled_cells = 0;  ///< elevation holes filled before traversability
  double total_s = 0.0;  ///< wall time of the whole pipeline (s)
  /// Why the map is empty or mostly unknown and what to do (diagnoseMap, map_setup.hpp);
  /// empty for a map whose cells with points mostly have an elevation and a traversability.
  std::vector<std::string> warnings;
};

/// Point cloud -> elevation -> hole filling -> traversability -> occupancy, with the
/// operator's corrections: the path `sylva map`, the Python API and the mission share.
class MapPipeline {
 public:
  /// Validates `config` (InvalidArgument naming the first bad field).
  explicit MapPipeline(MapPipelineConfig config);
  /// The configuration in use.
  const MapPipelineConfig& config() const { return config_; }

  /// Maps an in-memory cloud; `corrections` (may be null) are applied to traversability.
  MapPipelineResult run(const PointCloud& cloud, const MapCorrections* corrections = nullptr,
                        const ProgressCallback& progress = {}) const;
  /// Maps a point cloud file, streamed in chunks.
  MapPipelineResult runFromFile(const std::string& path, const MapCorrections* corrections = nullptr,
                                const ProgressCallback& progress = {}) const;
  /// Maps chunks already read from a file (ElevationMapper::computeFromChunks); the same
  /// result as runFromFile on that file.
  MapPipelineResult runFromChunks(const io::CloudInfo& info, const ElevationMapper::NextChunk& next,
                                  const MapCorrections* corrections = nullptr,
                                  const ProgressCallback& progress = {}) const;
  /// Fills elevation holes, then recomputes traversability and occupancy of an existing
  /// elevation map (after a
  /// change of corrections or parameters) without re-reading the cloud.
  void recompute(MapPipelineResult& result, const MapCorrections* corrections = nullptr) const;

 private:
  /// The elevation map from `elevation`, then recompute (run, runFromFile, runFromChunks).
  MapPipelineResult runStreamed(const std::function<GridMap(MapPipelineResult&)>& elevation,
                                const MapCorrections* corrections, const ProgressCallback& progress) const;

  MapPipelineConfig config_;
};

}  // namespace sylva::mapping
