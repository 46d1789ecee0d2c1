#pragma once
// Trunk cylinders from a map's stem layer (1 where a cell centre lies in a stem
// cross-section: mapping::ElevationMapper's "stem", plus the stems mapping::markStems
// wrote there): the connected groups of stem cells, each a Trunk at the group's centroid
// with the radius of a disc of the group's area, standing on the map's elevation beside it
// (the median over the cells bordering the group; the stem cells' own elevation when none).
// The grab-manoeuvre check (GrabManoeuvreChecker) of the harvesting mission tests the
// cabin turn and the arm against them.
#include <string>
#include <vector>

#include "sylva/mapping/grid_map.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"

namespace sylva::planning {

/// InvalidArgument if `stem_layer` is missing. Cells >= 0.5 are stem cells (8-connected).
std::vector<Trunk> trunksFromStemLayer(const mapping::GridMap& map, const std::string& stem_layer = "stem");

}  // namespace sylva::planning
