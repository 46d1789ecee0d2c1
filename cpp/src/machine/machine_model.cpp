#include "sylva/machine/machine_model.hpp"

#include <cmath>
#include <string>

#include "sylva/core/error.hpp"
#include "sylva/machine/heap_kinematics.hpp"

namespace sylva::machine {

Polygon2 polygonFromFlat(const std::vector<double>& xy, const char* field) {
  require(xy.size() % 2 == 0, std::string("MachineModel.") + field +
                                  " must list x, y pairs (got an odd number of values: " +
                                  std::to_string(xy.size()) + ")");
  require(xy.size() >= 6, std::string("MachineModel.") + field + " needs at least 3 vertices (got " +
                              std::to_string(xy.size() / 2) + ")");
  std::vector<Eigen::Vector2d> v;
  v.reserve(xy.size() / 2);
  for (std::size_t i = 0; i + 1 < xy.size(); i += 2) v.emplace_back(xy[i], xy[i + 1]);
  Polygon2 p(std::move(v));
  p.validate((std::string("MachineModel.") + field).c_str());
  return p;
}

std::vector<double> polygonToFlat(const Polygon2& polygon) {
  std::vector<double> out;
  out.reserve(polygon.size() * 2);
  for (const auto& v : polygon.vertices()) {
    out.push_back(v.x());
    out.push_back(v.y());
  }
  return out;
}

Polygon2 MachineModel::pathFootprint() const { return polygonFromFlat(path_footprint_xy, "path_footprint_xy"); }
Polygon2 MachineModel::approachFootprint() const {
  return polygonFromFlat(approach_footprint_xy, "approach_footprint_xy");
}

MachineModel MachineModel::fromYaml(const std::string& path) { return fromYamlText(readTextFile(path), path); }
MachineModel MachineModel::fromYamlText(const std::string& yaml_text, const std::string& source) {
  // The machine file also holds the kinematics (`kinematics:` section, read by
  // HeapKinematicsConfig::fromYaml); it is checked here so one bad file fails either loader.
  MachineModel model;
  HeapKinematicsConfig kinematics;
  loadYamlFields(yaml_text, source, [&](FieldVisitor& v) {
    model.visitFields(v);
    v.section(kMachineFileKinematicsSection, [&kinematics](FieldVisitor& sub) { kinematics.visitFields(sub); });
  });
  model.validate();
  kinematics.validate();
  const HeapKinematics kin(kinematics);
  requireFootprintsHoldTyres(model, kin, source);
  requireRetractedArmInFootprint(model, kin, source);
  return model;
}
std::string MachineModel::toYaml() const { return configToYaml(*this); }

void MachineModel::visitFields(FieldVisitor& v) {
  v.field("name", name);
  v.field("path_footprint_xy", path_footprint_xy);
  v.field("approach_footprint_xy", approach_footprint_xy);
  v.field("arm_reach_m", arm_reach_m);
  v.field("arm_min_reach_m", arm_min_reach_m);
  v.field("arm_slab_width_m", arm_slab_width_m);
  v.field("arm_height_m", arm_height_m);
  v.field("arm_retracted_reach_m", arm_retracted_reach_m);
  v.field("turning_radius_m", turning_radius_m);
  v.field("length_m", length_m);
  v.field("width_m", width_m);
  v.field("height_m", height_m);
  v.field("cabin_swing_radius_m", cabin_swing_radius_m);
  v.field("cabin_bottom_height_m", cabin_bottom_height_m);
  v.field("cabin_top_height_m", cabin_top_height_m);
}

void MachineModel::validate() const {
  auto positive = [](double value, const char* field) {
    require(std::isfinite(value) && value > 0.0,
            std::string("MachineModel.") + field + " must be a finite value > 0 (got " + std::to_string(value) + ")");
  };
  const Polygon2 path = pathFootprint();
  const Polygon2 approach = approachFootprint();
  require(path.contains(Eigen::Vector2d::Zero()),
          "MachineModel.path_footprint_xy must contain the base origin (the slewing axis)");
  require(approach.contains(Eigen::Vector2d::Zero()),
          "MachineModel.approach_footprint_xy must contain the base origin (the slewing axis)");
  positive(arm_reach_m, "arm_reach_m");
  positive(arm_min_reach_m, "arm_min_reach_m");
  require(arm_min_reach_m < arm_reach_m, "MachineModel.arm_min_reach_m must be < arm_reach_m");
  positive(arm_slab_width_m, "arm_slab_width_m");
  positive(arm_height_m, "arm_height_m");
  positive(arm_retracted_reach_m, "arm_retracted_reach_m");
  require(arm_retracted_reach_m < arm_reach_m, "MachineModel.arm_retracted_reach_m must be < arm_reach_m");
  positive(turning_radius_m, "turning_radius_m");
  positive(length_m, "length_m");
  positive(width_m, "width_m");
  positive(height_m, "height_m");
  positive(cabin_swing_radius_m, "cabin_swing_radius_m");
  positive(cabin_top_height_m, "cabin_top_height_m");
  require(std::isfinite(cabin_bottom_height_m) && cabin_bottom_height_m >= 0.0 &&
              cabin_bottom_height_m < cabin_top_height_m,
          "MachineModel.cabin_bottom_height_m must be >= 0 and < cabin_top_height_m");
}

}  // namespace sylva::machine
