// The layers of an elevation map (their names are an API, elevation_mapper.hpp) from the
// per-cell results of the stages, in the map frame, with the report's per-cell counts.
#include <algorithm>
#include <cmath>

#include "elevation_detail.hpp"

namespace sylva::mapping::detail {

GridMap elevationLayers(const ElevationMapperConfig& cfg, const Frame& f, const StageResults& s,
                        const GridMap& geometry, ElevationReport& rep) {
  const std::vector<CellResult>& cells = s.cells;
  GridMap map = geometry.emptyLike();
  map.setGeoOrigin(geometry.geoOrigin());
  map.setCrsWkt(geometry.crsWkt());
  Layer& l_elev = map.add("elevation");
  Layer& l_raw = map.add("elevation_raw");
  Layer& l_count = map.add("point_count", 0.0f);
  Layer& l_min = map.add("min_z");
  Layer& l_max = map.add("max_z");
  Layer& l_clusters = map.add("cluster_count", 0.0f);
  Layer& l_spread = map.add("ground_spread");
  Layer& l_rep = map.add("ground_repaired");
  Layer& l_stem = map.add("stem", 0.0f);
  Layer* l_wall = cfg.walls ? &map.add("wall", 0.0f) : nullptr;
  auto zOut = [&f](float z) { return std::isnan(z) ? kNaN : static_cast<float>(static_cast<double>(z) + f.z_ref); };
  for (int iy = 0; iy < f.ny; ++iy) {
    for (int ix = 0; ix < f.nx; ++ix) {
      const std::size_t c = static_cast<std::size_t>(iy) * static_cast<std::size_t>(f.nx) + static_cast<std::size_t>(ix);
      const CellResult& r = cells[c];
      l_elev(iy, ix) = zOut(s.elevation[c]);
      l_raw(iy, ix) = zOut(r.elev_raw);
      l_count(iy, ix) = static_cast<float>(r.count);
      l_min(iy, ix) = zOut(r.min_z);
      l_max(iy, ix) = zOut(r.max_z);
      l_clusters(iy, ix) = static_cast<float>(r.clusters);
      l_spread(iy, ix) = r.spread;
      l_rep(iy, ix) = s.state[c] == kEmpty ? kNaN : (s.state[c] == kFloating ? 1.0f : 0.0f);
      if (!s.stems.inside.empty() && s.stems.inside[c]) l_stem(iy, ix) = 1.0f;
      if (l_wall && s.wall[c]) (*l_wall)(iy, ix) = 1.0f;
      rep.points_after_filtering += r.count;
      // The report's cell counts are of the needed cells (Frame::needed_box), the map's own.
      if (!f.needed_box.contains(ix, iy)) continue;
      if (!std::isnan(r.elev_raw)) ++rep.cells_with_data;
      rep.cells_below_min_points += r.count < static_cast<std::uint32_t>(cfg.min_points_per_cell) && s.bucket_count[c] > 0;
      rep.column_cells += r.column;
      rep.hole_filled_cells += s.state[c] == kHoleFilled;
    }
  }
  // Of the needed cells too, as the counts above, so that diagnoseMap compares like with like
  // (a tile mapped for its core would otherwise read its unknown halo as missing data).
  rep.cells = static_cast<std::uint64_t>(f.needed_box.width()) * static_cast<std::uint64_t>(f.needed_box.height());
  const std::size_t cell_bytes = cells.size() * sizeof(CellResult);
  rep.peak_memory_bytes = std::max(s.peak_bytes, cell_bytes + map.layerNames().size() * f.cells() * sizeof(float) +
                                                     f.cells() * (2 * sizeof(float) + 2));
  return map;
}

}  // namespace sylva::mapping::detail
