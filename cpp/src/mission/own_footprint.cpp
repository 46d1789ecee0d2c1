#include "own_footprint.hpp"

#include <algorithm>
#include <cmath>

#include "sylva/core/error.hpp"

namespace sylva::mission {

std::int64_t clearOwnFootprint(mapping::GridMap& map, const std::string& layer, const Polygon2& footprint_in_map) {
  require(map.has(layer), "clearOwnFootprint: the map has no layer '" + layer + "'");
  footprint_in_map.validate("clearOwnFootprint footprint");
  Eigen::Vector2d lo, hi;
  footprint_in_map.boundingBox(lo, hi);
  const mapping::CellIndex a = map.indexUnchecked(lo), b = map.indexUnchecked(hi);
  mapping::Layer& cells = map.get(layer);
  std::int64_t cleared = 0;
  for (int y = std::max(0, a.y()); y <= std::min(map.cellsY() - 1, b.y()); ++y)
    for (int x = std::max(0, a.x()); x <= std::min(map.cellsX() - 1, b.x()); ++x) {
      if (!footprint_in_map.contains(map.position(mapping::CellIndex(x, y)))) continue;
      float& v = cells(y, x);
      if (std::isnan(v) || v != 0.0f) {
        v = 0.0f;
        ++cleared;
      }
    }
  return cleared;
}

}  // namespace sylva::mission
