#include "sylva/mapping/obstacle_layers.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "sylva/core/error.hpp"

namespace sylva::mapping {

namespace {

/// Grows the cells where `mask` is set by `radius_m` (cell centres within the radius).
std::vector<std::uint8_t> grow(const std::vector<std::uint8_t>& mask, int nx, int ny, double res, double radius_m) {
  if (radius_m <= 0.0) return mask;
  const int r = static_cast<int>(std::floor(radius_m / res + 1e-9));
  if (r == 0) return mask;
  std::vector<std::uint8_t> out(mask.size(), 0);
  const double r2 = (radius_m / res) * (radius_m / res) + 1e-9;
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      if (!mask[static_cast<std::size_t>(iy * nx + ix)]) continue;
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx) {
          const int qx = ix + dx, qy = iy + dy;
          if (qx < 0 || qy < 0 || qx >= nx || qy >= ny || dx * dx + dy * dy > r2) continue;
          out[static_cast<std::size_t>(qy * nx + qx)] = 1;
        }
    }
  return out;
}

std::vector<std::uint8_t> stemMask(const GridMap& map, const std::string& layer) {
  const Layer& s = map.get(layer);
  std::vector<std::uint8_t> m(map.cellCount(), 0);
  for (int iy = 0; iy < map.cellsY(); ++iy)
    for (int ix = 0; ix < map.cellsX(); ++ix) {
      const float v = s(iy, ix);
      m[static_cast<std::size_t>(iy * map.cellsX() + ix)] = std::isfinite(v) && v >= 0.5f ? 1 : 0;
    }
  return m;
}

}  // namespace

void StemObstacleConfig::visitFields(FieldVisitor& v) {
  v.field("occupancy_layer", occupancy_layer);
  v.field("stem_layer", stem_layer);
  v.field("output_layer", output_layer);
  v.field("dilation_m", dilation_m);
}

void StemObstacleConfig::validate() const {
  require(!occupancy_layer.empty(), "StemObstacleConfig.occupancy_layer must not be empty");
  require(!stem_layer.empty(), "StemObstacleConfig.stem_layer must not be empty");
  require(!output_layer.empty(), "StemObstacleConfig.output_layer must not be empty");
  require(std::isfinite(dilation_m) && dilation_m >= 0.0, "StemObstacleConfig.dilation_m must be >= 0");
}

std::size_t addStemObstacles(GridMap& map, const StemObstacleConfig& c) {
  c.validate();
  require(map.has(c.occupancy_layer), "addStemObstacles: the map has no layer '" + c.occupancy_layer + "' (occupancy_layer)");
  require(map.has(c.stem_layer), "addStemObstacles: the map has no layer '" + c.stem_layer + "' (stem_layer)");
  const int nx = map.cellsX(), ny = map.cellsY();
  const std::vector<std::uint8_t> stems = grow(stemMask(map, c.stem_layer), nx, ny, map.resolution(), c.dilation_m);
  Layer out = map.get(c.occupancy_layer);
  std::size_t added = 0;
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      if (!stems[static_cast<std::size_t>(iy * nx + ix)]) continue;
      float& o = out(iy, ix);
      if (!(std::isfinite(o) && o >= 0.5f)) ++added;
      o = 1.0f;
    }
  map.add(c.output_layer, out);
  return added;
}

std::size_t markStems(GridMap& map, const std::vector<KnownStem>& stems, const std::string& stem_layer) {
  require(!stem_layer.empty(), "markStems: stem_layer must not be empty");
  for (std::size_t i = 0; i < stems.size(); ++i) {
    require(stems[i].position_m.allFinite(), "markStems: stem " + std::to_string(i) + " has a non-finite position");
    require(std::isfinite(stems[i].diameter_m) && stems[i].diameter_m > 0.0,
            "markStems: stem " + std::to_string(i) + " has diameter " + std::to_string(stems[i].diameter_m) +
                " (must be > 0)");
  }
  if (!map.has(stem_layer)) map.add(stem_layer, 0.0f);
  Layer& layer = map.get(stem_layer);
  std::size_t added = 0;
  for (const KnownStem& st : stems) {
    const double r = 0.5 * st.diameter_m;
    const CellIndex lo = map.indexUnchecked(st.position_m - Eigen::Vector2d::Constant(r));
    const CellIndex hi = map.indexUnchecked(st.position_m + Eigen::Vector2d::Constant(r));
    for (int iy = std::max(0, lo.y()); iy <= std::min(map.cellsY() - 1, hi.y()); ++iy)
      for (int ix = std::max(0, lo.x()); ix <= std::min(map.cellsX() - 1, hi.x()); ++ix) {
        if ((map.position(CellIndex(ix, iy)) - st.position_m).norm() > r) continue;
        float& v = layer(iy, ix);
        if (!(std::isfinite(v) && v >= 0.5f)) ++added;
        v = 1.0f;
      }
  }
  return added;
}

void HeightBandObstacleConfig::visitFields(FieldVisitor& v) {
  v.field("elevation_layer", elevation_layer);
  v.field("stem_layer", stem_layer);
  v.field("output_layer", output_layer);
  v.field("min_height_m", min_height_m);
  v.field("max_height_m", max_height_m);
  v.field("min_points", min_points);
  v.field("dilation_m", dilation_m);
  v.field("unknown_ground_is_obstacle", unknown_ground_is_obstacle);
}

void HeightBandObstacleConfig::validate() const {
  require(!elevation_layer.empty(), "HeightBandObstacleConfig.elevation_layer must not be empty");
  require(!output_layer.empty(), "HeightBandObstacleConfig.output_layer must not be empty");
  require(std::isfinite(min_height_m) && std::isfinite(max_height_m) && min_height_m >= 0.0 && max_height_m > min_height_m,
          "HeightBandObstacleConfig: need 0 <= min_height_m < max_height_m (got " + std::to_string(min_height_m) + ", " +
              std::to_string(max_height_m) + ")");
  require(min_points >= 1, "HeightBandObstacleConfig.min_points must be >= 1");
  require(std::isfinite(dilation_m) && dilation_m >= 0.0, "HeightBandObstacleConfig.dilation_m must be >= 0");
}

HeightBandObstacles::HeightBandObstacles(const HeightBandObstacleConfig& config) : config_(config) { config_.validate(); }

HeightBandReport HeightBandObstacles::compute(const PointCloud& cloud, GridMap& map) const {
  const auto& c = config_;
  require(map.has(c.elevation_layer), "HeightBandObstacles: the map has no layer '" + c.elevation_layer + "' (elevation_layer)");
  require(c.stem_layer.empty() || map.has(c.stem_layer),
          "HeightBandObstacles: the map has no layer '" + c.stem_layer + "' (stem_layer; empty for none)");
  const int nx = map.cellsX(), ny = map.cellsY();
  const Layer& ground = map.get(c.elevation_layer);
  std::vector<int> count(map.cellCount(), 0);
  HeightBandReport report;
  // Stored cloud coordinates -> map frame: both offsets are to the same source coordinates.
  const Eigen::Vector3d shift = cloud.origin() - map.geoOrigin();
  const auto& xyz = cloud.xyz();
  for (Eigen::Index i = 0; i < xyz.rows(); ++i) {
    const Eigen::Vector3d p = xyz.row(i).transpose() + shift;
    if (!p.allFinite()) continue;
    CellIndex idx;
    if (!map.index(p.head<2>(), idx)) continue;
    const float g = ground(idx.y(), idx.x());
    if (!std::isfinite(g)) continue;
    const double h = p.z() - static_cast<double>(g);
    if (h < c.min_height_m || h > c.max_height_m) continue;
    ++report.band_points;
    ++count[static_cast<std::size_t>(idx.y() * nx + idx.x())];
  }
  std::vector<std::uint8_t> mask(map.cellCount(), 0);
  for (std::size_t k = 0; k < mask.size(); ++k) {
    if (count[k] >= c.min_points) {
      mask[k] = 1;
      ++report.band_cells;
    }
  }
  if (!c.stem_layer.empty()) {
    const std::vector<std::uint8_t> stems = stemMask(map, c.stem_layer);
    for (std::size_t k = 0; k < mask.size(); ++k) {
      if (stems[k] && !mask[k]) ++report.stem_cells;
      mask[k] = static_cast<std::uint8_t>(mask[k] | stems[k]);
    }
  }
  if (c.unknown_ground_is_obstacle) {
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix)
        if (!std::isfinite(ground(iy, ix))) mask[static_cast<std::size_t>(iy * nx + ix)] = 1;
  }
  mask = grow(mask, nx, ny, map.resolution(), c.dilation_m);
  Layer out(ny, nx);
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      const bool o = mask[static_cast<std::size_t>(iy * nx + ix)] != 0;
      out(iy, ix) = o ? 1.0f : 0.0f;
      report.obstacle_cells += o ? 1u : 0u;
    }
  map.add(c.output_layer, out);
  return report;
}

}  // namespace sylva::mapping
