#pragma once
// Trunk cylinders from a prior map (private to the mission): the connected groups of cells
// of a stem layer (1 where a cell centre lies in a fitted stem cross-section,
// mapping::ElevationMapper's "stem"), each a planning::Trunk at the group's centroid with
// the radius of a disc of the group's area, standing on the map's elevation there.
#include <string>
#include <vector>

#include "sylva/mapping/grid_map.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"

namespace sylva::mission {

/// InvalidArgument if `stem_layer` is missing. Cells >= 0.5 are stem cells (8-connected).
std::vector<planning::Trunk> trunksFromStemLayer(const mapping::GridMap& map, const std::string& stem_layer);

}  // namespace sylva::mission
