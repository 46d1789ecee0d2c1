#include "sylva/planning/planning_layers.hpp"

#include <cmath>

#include "sylva/core/error.hpp"

namespace sylva::planning {

void PlanningLayersConfig::visitFields(FieldVisitor& v) {
  v.field("occupancy_layer", occupancy_layer);
  v.field("stem_layer", stem_layer);
  v.field("drive_layer", drive_layer);
  v.field("drive_stem_margin_m", drive_stem_margin_m);
  v.field("arm_layer", arm_layer);
  v.field("arm_stem_margin_m", arm_stem_margin_m);
  v.nested("traversability", traversability);
}

void PlanningLayersConfig::validate() const {
  for (const std::string* name : {&occupancy_layer, &stem_layer, &drive_layer, &arm_layer}) {
    require(!name->empty(), "PlanningLayersConfig: layer names must not be empty");
  }
  require(drive_layer != occupancy_layer && arm_layer != occupancy_layer && drive_layer != arm_layer &&
              drive_layer != stem_layer && arm_layer != stem_layer,
          "PlanningLayersConfig: the drive and arm layers must differ from each other and from the input layers");
  require(std::isfinite(drive_stem_margin_m) && drive_stem_margin_m >= 0.0,
          "PlanningLayersConfig.drive_stem_margin_m must be >= 0");
  require(std::isfinite(arm_stem_margin_m) && arm_stem_margin_m >= 0.0,
          "PlanningLayersConfig.arm_stem_margin_m must be >= 0");
  traversability.validate();
}

PlanningLayersReport addPlanningLayers(mapping::GridMap& map, const std::vector<mapping::KnownStem>& known_stems,
                                       const PlanningLayersConfig& config) {
  config.validate();
  require(map.has(config.occupancy_layer),
          "addPlanningLayers: the map has no layer '" + config.occupancy_layer +
              "' (occupancy_layer; 'sylva map' writes it)");
  PlanningLayersReport report;
  report.stems_given = known_stems.size();
  report.stem_cells_marked = mapping::markStems(map, known_stems, config.stem_layer);
  const mapping::Layer& stem = map.get(config.stem_layer);
  for (Eigen::Index i = 0; i < stem.size(); ++i) {
    const float v = stem.data()[i];
    if (std::isfinite(v) && v >= 0.5f) ++report.stem_cells;
  }

  mapping::StemObstacleConfig drive;
  drive.occupancy_layer = config.occupancy_layer;
  drive.stem_layer = config.stem_layer;
  drive.output_layer = config.drive_layer;
  drive.dilation_m = config.drive_stem_margin_m;
  report.drive_cells_from_stems = mapping::addStemObstacles(map, drive);

  // The arm layer holds the grown stems only: addStemObstacles over an all-free occupancy.
  const std::string free_layer = config.arm_layer + "__free";
  map.add(free_layer, 0.0f);
  mapping::StemObstacleConfig arm = drive;
  arm.occupancy_layer = free_layer;
  arm.output_layer = config.arm_layer;
  arm.dilation_m = config.arm_stem_margin_m;
  report.arm_obstacle_cells = mapping::addStemObstacles(map, arm);
  map.erase(free_layer);
  return report;
}

}  // namespace sylva::planning
