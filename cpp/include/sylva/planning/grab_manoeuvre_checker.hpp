#pragma once
// 3D check (FCL) of the paper's grab manoeuvre from a candidate approach pose (Sec. 8.3):
// the cabin slews with the arm retracted from the driving direction to face the tree,
// then the arm extends in its vertical slab to the trunk. The swept cabin body, retracted
// arm and extended arm are tested against trunk cylinders and, optionally, the terrain
// (an elevation layer, as boxes of `terrain_cell_m`). The target trunk itself is excluded.
#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/machine/machine_model.hpp"
#include "sylva/mapping/grid_map.hpp"

namespace sylva::planning {

struct Trunk {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  double radius_m = 0.2;
  double height_m = 15.0;
  double base_z_m = 0.0;  ///< ground height at the trunk
};

struct GrabCheckConfig {
  /// Angular step of the sampled cabin turn (5 deg: the retracted arm tip moves < 0.25 m).
  double turn_step_rad = 0.0872664626;
  /// Terrain boxes are built at this cell size from the elevation layer.
  double terrain_cell_m = 0.5;
  /// Safety margin added to the terrain height (m).
  double terrain_margin_m = 0.2;
  /// Vertical thickness of the extended arm's box around arm_height_m (boom and stick).
  double arm_thickness_m = 0.8;
  /// Trunks within this distance of the target position are the target tree (excluded).
  double target_match_radius_m = 1.0;
  std::string elevation_layer = "elevation";

  void visitFields(FieldVisitor& v) {
    v.field("turn_step_rad", turn_step_rad);
    v.field("terrain_cell_m", terrain_cell_m);
    v.field("terrain_margin_m", terrain_margin_m);
    v.field("arm_thickness_m", arm_thickness_m);
    v.field("target_match_radius_m", target_match_radius_m);
    v.field("elevation_layer", elevation_layer);
  }
  void validate() const;
};

class GrabManoeuvreChecker {
 public:
  /// `terrain` may be null (no terrain test) or a map with the elevation layer.
  GrabManoeuvreChecker(const machine::MachineModel& model, std::vector<Trunk> trunks,
                       const mapping::GridMap* terrain = nullptr, const GrabCheckConfig& config = {});
  ~GrabManoeuvreChecker();
  GrabManoeuvreChecker(const GrabManoeuvreChecker&) = delete;
  GrabManoeuvreChecker& operator=(const GrabManoeuvreChecker&) = delete;

  /// True if the cabin turn and arm extension from `base` to the trunk at `target` are
  /// collision-free. Thread-safe.
  bool isFree(const Pose2& base, const Eigen::Vector2d& target) const;
  std::size_t trunkCount() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sylva::planning
