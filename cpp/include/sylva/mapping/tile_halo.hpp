#pragma once
// How far around a cell each stage of the mapping pipeline reads, and so the halo a tile must
// be mapped with for its core to equal the map of the whole region. A regional job maps each
// tile from the points of its core plus a halo and keeps the core; with a halo of at least
// requiredHaloM(config), and every tile computing in one frame
// (ElevationMapperConfig::frame_origin_m), every cell of the core is the cell of the
// single-process map. The reach of each stage, with its reason: docs/mapping_elevation.md
// ("Bounded supports").
//
//   double halo = requiredHaloM(config);             // metres, a whole number of cells
//   for (const StageReach& s : stageReaches(config)) // the sum, stage by stage
//     std::cout << s.stage << " " << s.reach_m << " " << s.total_m << "\n";
#include <string>
#include <vector>

#include "sylva/mapping/map_pipeline.hpp"

namespace sylva::mapping {

/// One stage of the pipeline: how far (metres) its result at a cell reads the results of the
/// stages before it, and the reach of everything up to it (total_m, what its output at a
/// cell depends on in the input points).
struct StageReach {
  std::string stage;     ///< the stage's name (as in docs/mapping_elevation.md)
  double reach_m = 0.0;  ///< how far the stage reads the stages before it (m)
  double total_m = 0.0;  ///< how far its output depends on the input points (m)
  std::string why;  ///< what sets the reach
};

/// The stages in pipeline order (stages turned off by the config are left out). Throws
/// InvalidArgument for a configuration with a stage of unbounded support (the statistical
/// outlier filter: its threshold is a mean over the whole cloud).
std::vector<StageReach> stageReaches(const MapPipelineConfig& config);

/// The smallest halo (metres, a whole number of cells) with which a tile's core equals the
/// map of the whole, for every layer sylva map writes: the largest total reach over the
/// stages. InvalidArgument as stageReaches.
double requiredHaloM(const MapPipelineConfig& config);

}  // namespace sylva::mapping
