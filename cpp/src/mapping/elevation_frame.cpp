// The geometry of an elevation map and the frame of its compact coordinates, from the cloud's
// bounds, the configured bounds and the frame origin (docs/mapping_elevation.md, "Bounded
// supports and exact tiling").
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
  return out;
}

}  // namespace sylva::mapping::detail
