#include "sylva/mapping/hole_filling.hpp"

#include <algorithm>
#include <cmath>

namespace sylva::mapping {

std::size_t fillHoles(GridMap& map, const std::string& layer, const HoleFillingConfig& config,
                      const std::string& mask_layer) {
  config.validate();
  Layer current = map.get(layer);
  Layer& mask = map.add(mask_layer, 0.0f);
  // One pass reaches one ring of cells. At least one pass whenever filling is on: with cells
  // coarser than max_distance_m (1 m airborne maps) floor() gave 0 passes and nothing was
  // filled, although a cell enclosed by known ones is within any distance of the hole's rim.
  const int passes = config.max_distance_m > 0.0
                         ? std::max(1, static_cast<int>(std::floor(config.max_distance_m / map.resolution() + 1e-9)))
                         : 0;
  const int ny = map.cellsY();
  const int nx = map.cellsX();
  std::size_t filled = 0;
  for (int pass = 0; pass < passes; ++pass) {
    Layer next = current;
    std::size_t filled_this_pass = 0;
    for (int y = 0; y < ny; ++y) {
      for (int x = 0; x < nx; ++x) {
        if (!std::isnan(current(y, x))) continue;
        double sum = 0.0;
        int known = 0;
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            const int yy = y + dy;
            const int xx = x + dx;
            if ((dx == 0 && dy == 0) || yy < 0 || xx < 0 || yy >= ny || xx >= nx) continue;
            const float v = current(yy, xx);
            if (!std::isnan(v)) {
              sum += static_cast<double>(v);
              ++known;
            }
          }
        }
        if (known >= config.min_known_neighbours) {
          next(y, x) = static_cast<float>(sum / known);
          mask(y, x) = 1.0f;
          ++filled_this_pass;
        }
      }
    }
    current.swap(next);
    filled += filled_this_pass;
    if (filled_this_pass == 0) break;
  }
  map.get(layer) = current;
  return filled;
}

}  // namespace sylva::mapping
