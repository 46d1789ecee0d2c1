// The geometry of an elevation map and the frame of its compact coordinates, from the cloud's
// bounds, the configured bounds and the frame origin (docs/mapping_elevation.md, "Bounded
// supports and exact tiling").
#include <algorithm>
#include <cmath>
#include <string>

#include "elevation_detail.hpp"
#include "sylva/core/error.hpp"

namespace sylva::mapping::detail {

MapGeometry makeGeometry(const ElevationMapperConfig& cfg, const Eigen::Vector2d& min_src, const Eigen::Vector2d& max_src,
                         double min_z_map, const Eigen::Vector3d& origin) {
  Eigen::Vector2d lo = min_src, hi = max_src;
  if (cfg.bounds_m.size() == 4) {
    lo = {cfg.bounds_m[0], cfg.bounds_m[1]};
    hi = {cfg.bounds_m[2], cfg.bounds_m[3]};
  }
  MapGeometry out;
  Frame& f = out.frame;
  const double res = cfg.resolution_m;
  if (cfg.frame_origin_m.empty()) {
    // Bounds are in source coordinates; the map frame is source minus the cloud's origin.
    out.grid = GridMap::fromBounds(lo - origin.head<2>(), hi - origin.head<2>(), res);
    f.origin_x = out.grid.minCorner().x();
    f.origin_y = out.grid.minCorner().y();
    f.z_ref = min_z_map;
  } else {
    // The lattice of the frame origin: the map starts at the cell holding `lo` (a corner
    // within 1e-6 cells of a lattice line counts as on it, so bounds computed as origin +
    // k * res in another program give cell k), and covers `hi`.
    const Eigen::Vector3d o(cfg.frame_origin_m[0], cfg.frame_origin_m[1], cfg.frame_origin_m[2]);
    require((hi.array() >= lo.array()).all(), "ElevationMapper: map bounds must have max >= min");
    const double kx = std::floor((lo.x() - o.x()) / res + 1e-6), ky = std::floor((lo.y() - o.y()) / res + 1e-6);
    const double nx = std::floor((hi.x() - o.x()) / res - kx) + 1.0, ny = std::floor((hi.y() - o.y()) / res - ky) + 1.0;
    require(std::fabs(kx) < 1e15 && std::fabs(ky) < 1e15, "ElevationMapper: frame_origin_m is too far from the cloud");
    require(nx * ny < 2.0e9, "ElevationMapper: grid of " + std::to_string(nx) + " x " + std::to_string(ny) +
                                 " cells is too large");
    f.origin_x = o.x() - origin.x();
    f.origin_y = o.y() - origin.y();
    f.z_ref = o.z() - origin.z();
    f.lattice_x = static_cast<std::int64_t>(kx);
    f.lattice_y = static_cast<std::int64_t>(ky);
    out.grid = GridMap(Eigen::Vector2d(f.origin_x + kx * res, f.origin_y + ky * res), res, static_cast<int>(nx),
                       static_cast<int>(ny));
  }
  out.grid.setGeoOrigin(origin);
  f.min_x = out.grid.minCorner().x();
  f.min_y = out.grid.minCorner().y();
  f.res = out.grid.resolution();
  f.nx = out.grid.cellsX();
  f.ny = out.grid.cellsY();
  f.needed_box = f.openings_box = f.full_box = CellBox::whole(f.nx, f.ny);
  if (!cfg.needed_box_m.empty()) {
    const NeededMargins m = neededMargins(cfg);
    f.needed_box = cellsOfBox(out.grid, cfg.needed_box_m);
    f.openings_box = f.needed_box.grown(m.openings, f.nx, f.ny);
    f.full_box = f.needed_box.grown(m.cells, f.nx, f.ny);
  }
  return out;
}

CellBox CellBox::grown(int cells, int nx, int ny) const {
  if (width() <= 0 || height() <= 0) return *this;
  return CellBox{std::max(0, x0 - cells), std::max(0, y0 - cells), std::min(nx, x1 + cells), std::min(ny, y1 + cells)};
}

CellBox cellsOfBox(const GridMap& grid, const std::vector<double>& box_m) {
  const int nx = grid.cellsX(), ny = grid.cellsY();
  if (box_m.empty()) return CellBox::whole(nx, ny);
  const Eigen::Vector2d lo = grid.minCorner() + grid.geoOrigin().head<2>();
  const double res = grid.resolution();
  auto first = [&](double v, double min) { return std::floor((v - min) / res + 1e-6); };
  auto last = [&](double v, double min) { return std::floor((v - min) / res); };
  auto clip = [](double v, int n) { return static_cast<int>(std::min(std::max(v, 0.0), static_cast<double>(n))); };
  CellBox b{clip(first(box_m[0], lo.x()), nx), clip(first(box_m[1], lo.y()), ny), clip(last(box_m[2], lo.x()) + 1.0, nx),
            clip(last(box_m[3], lo.y()) + 1.0, ny)};
  if (b.x1 < b.x0) b.x1 = b.x0;
  if (b.y1 < b.y0) b.y1 = b.y0;
  return b;
}

void clearOutside(GridMap& map, const CellBox& keep) {
  const int nx = map.cellsX(), ny = map.cellsY();
  if (keep.x0 <= 0 && keep.y0 <= 0 && keep.x1 >= nx && keep.y1 >= ny) return;
  for (const std::string& name : map.layerNames()) {
    Layer& l = map.get(name);
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix)
        if (!keep.contains(ix, iy)) l(iy, ix) = kNaN;
  }
}

}  // namespace sylva::mapping::detail
