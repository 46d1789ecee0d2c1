#pragma once
// The machine's own footprint is free space (private to the mission). When the machine
// stands where the prior map says "obstacle" (it was pushed off its path by an obstacle the
// map does not hold, or the map's inflated trunk margin reaches under it), every plan from
// there is refused as an invalid start; but the machine is physically there, so the cells
// under its path footprint are known free. This clears them in a copy of the drive layer.
#include <cstdint>
#include <string>

#include "sylva/core/polygon.hpp"
#include "sylva/mapping/grid_map.hpp"

namespace sylva::mission {

/// Sets every cell of `layer` whose centre lies inside `footprint_in_map` and whose value is
/// not already 0 (obstacle or unknown) to 0 (free). Returns the number of cells changed.
/// InvalidArgument if the layer is missing or the polygon is invalid.
std::int64_t clearOwnFootprint(mapping::GridMap& map, const std::string& layer, const Polygon2& footprint_in_map);

}  // namespace sylva::mission
