#include "sylva/planning/map_trunks.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "sylva/core/error.hpp"

namespace sylva::planning {

std::vector<Trunk> trunksFromStemLayer(const mapping::GridMap& map, const std::string& stem_layer) {
  require(map.has(stem_layer), "trunksFromStemLayer: the map has no layer '" + stem_layer + "'");
  const mapping::Layer& stem = map.get(stem_layer);
  const bool has_elevation = map.has("elevation");
  const int nx = map.cellsX();
  const int ny = map.cellsY();
  const double res = map.resolution();
  std::vector<int> label(static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny), -1);
  auto at = [&](int ix, int iy) { return static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix); };
  auto isStem = [&](int ix, int iy) {
    const float v = stem(iy, ix);
    return std::isfinite(v) && v >= 0.5f;
  };
  std::vector<Trunk> trunks;
  std::vector<std::pair<int, int>> stack;
  for (int iy = 0; iy < ny; ++iy) {
    for (int ix = 0; ix < nx; ++ix) {
      if (label[at(ix, iy)] >= 0 || !isStem(ix, iy)) continue;
      // Flood fill one group (8-connected: a stem cross-section rasterizes with diagonal steps).
      const int id = static_cast<int>(trunks.size());
      Eigen::Vector2d sum = Eigen::Vector2d::Zero();
      int cells = 0;
      double z_sum = 0.0;
      int z_cells = 0;
      // The ground beside the trunk: the elevation of the stem cells is raised by the trunk's
      // own returns (measured: 3.5 m over a trunk on ground at -0.2 m), which stood the
      // cylinder above the cabin and hid the trunk from the cabin-turn check.
      std::vector<float> ring_z;
      stack.assign(1, {ix, iy});
      label[at(ix, iy)] = id;
      while (!stack.empty()) {
        const auto [cx, cy] = stack.back();
        stack.pop_back();
        const Eigen::Vector2d p = map.position(mapping::CellIndex(cx, cy));
        sum += p;
        ++cells;
        if (has_elevation) {
          const float z = map.get("elevation")(cy, cx);
          if (std::isfinite(z)) {
            z_sum += static_cast<double>(z);
            ++z_cells;
          }
        }
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int qx = cx + dx, qy = cy + dy;
            if (qx < 0 || qy < 0 || qx >= nx || qy >= ny || label[at(qx, qy)] >= 0) continue;
            if (!isStem(qx, qy)) {
              if (has_elevation) {
                const float z = map.get("elevation")(qy, qx);
                if (std::isfinite(z)) ring_z.push_back(z);
              }
              continue;
            }
            label[at(qx, qy)] = id;
            stack.emplace_back(qx, qy);
          }
      }
      Trunk t;
      t.position = sum / cells;
      t.radius_m = std::max(0.5 * res, std::sqrt(cells * res * res / M_PI));
      if (!ring_z.empty()) {
        auto mid = ring_z.begin() + static_cast<std::ptrdiff_t>(ring_z.size() / 2);
        std::nth_element(ring_z.begin(), mid, ring_z.end());
        t.base_z_m = static_cast<double>(*mid);
      } else {
        t.base_z_m = z_cells > 0 ? z_sum / z_cells : 0.0;
      }
      trunks.push_back(t);
    }
  }
  return trunks;
}

}  // namespace sylva::planning
