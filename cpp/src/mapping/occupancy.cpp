#include "sylva/mapping/occupancy.hpp"

#include <cmath>

#include "sylva/core/error.hpp"

namespace sylva::mapping {

void OccupancyConfig::visitFields(FieldVisitor& v) {
  v.field("traversability_layer", traversability_layer);
  v.field("obstacle_below", obstacle_below);
  v.field("unknown_as", unknown_as);
  v.field("obstacle_layer", obstacle_layer);
}

void OccupancyConfig::validate() const {
  require(!traversability_layer.empty(), "OccupancyConfig.traversability_layer must not be empty");
  require(std::isfinite(obstacle_below) && obstacle_below >= 0.0 && obstacle_below <= 1.0,
          "OccupancyConfig.obstacle_below must be in [0, 1], got " + std::to_string(obstacle_below));
  require(unknown_as == "obstacle" || unknown_as == "free" || unknown_as == "unknown",
          "OccupancyConfig.unknown_as: '" + unknown_as + "' is not one of 'obstacle', 'free', 'unknown'");
}

Occupancy::Occupancy(OccupancyConfig config) : config_(std::move(config)) { config_.validate(); }

OccupancyResult Occupancy::compute(GridMap& map, const MapCorrections* corrections) const {
  const Layer& trav = map.get(config_.traversability_layer);
  const float unknown_value =
      config_.unknown_as == "obstacle" ? 1.0f : (config_.unknown_as == "free" ? 0.0f : kUnknown);
  const float threshold = static_cast<float>(config_.obstacle_below);
  Layer occ(trav.rows(), trav.cols());
  OccupancyResult r;
  const Layer* forced = !config_.obstacle_layer.empty() && map.has(config_.obstacle_layer) ? &map.get(config_.obstacle_layer) : nullptr;
  const float* t = trav.data();
  float* o = occ.data();
  const Eigen::Index n = trav.size();
  // The corrections' verdict per cell, by the same polygon rasterization as the traversability's
  // (cell centres inside; later polygons win): 1 traversable, 0 not, NaN unknown, kNone untouched.
  constexpr float kNone = -1.0f;
  Layer verdict;
  if (corrections != nullptr && !corrections->empty()) {
    GridMap scratch(map.minCorner(), map.resolution(), map.cellsX(), map.cellsY());
    scratch.setGeoOrigin(map.geoOrigin());
    scratch.add("verdict", kNone);
    corrections->apply(scratch, "verdict");
    verdict = scratch.get("verdict");
  }
  const float* v = verdict.size() == n ? verdict.data() : nullptr;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (v && v[i] != kNone) {
      o[i] = std::isnan(v[i]) ? unknown_value : (v[i] >= 0.5f ? 0.0f : 1.0f);
      ++r.corrected_cells;
      if (std::isnan(o[i])) ++r.unknown_cells;
      else if (o[i] > 0.5f) ++r.obstacle_cells;
      else ++r.free_cells;
      continue;
    }
    if (std::isnan(t[i])) {
      ++r.unknown_input_cells;
      o[i] = unknown_value;
    } else {
      o[i] = t[i] < threshold ? 1.0f : 0.0f;
    }
    if (forced && forced->data()[i] >= 0.5f && !(o[i] > 0.5f)) {
      o[i] = 1.0f;
      ++r.forced_obstacle_cells;
    }
    if (std::isnan(o[i])) ++r.unknown_cells;
    else if (o[i] > 0.5f) ++r.obstacle_cells;
    else ++r.free_cells;
  }
  map.add("occupancy", occ);
  return r;
}

}  // namespace sylva::mapping
