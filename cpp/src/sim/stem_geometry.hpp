#pragma once
// Internal: the primitives of stems, stumps and logs, which generated and described stands
// share so that both are built alike.
#include <vector>

#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/primitives.hpp"

namespace sylva::sim {

/// The stem of `t` as cones between its axis points (its ellipticity, bark reflectivity).
void addStemPrimitives(const TreeTruth& t, std::vector<Primitive>& out);
/// A stump as a cylinder from 0.3 m below its base to its height.
Primitive stumpPrimitive(const StumpTruth& s);
/// A log as a cylinder between its end centres.
Primitive logPrimitive(const LogTruth& l);

}  // namespace sylva::sim
