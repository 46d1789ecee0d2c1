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

/// A standing trunk as a vertical cylinder, an obstacle of the grab check.
struct Trunk {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  ///< trunk axis (map frame, m)
  double radius_m = 0.2;                               ///< cylinder radius (m, > 0)
  double height_m = 15.0;                              ///< cylinder height above base_z_m (m, > 0)
  double base_z_m = 0.0;  ///< ground height at the trunk
};

/// Parameters of the 3D grab manoeuvre check.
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
  std::string elevation_layer = "elevation";  ///< the terrain map's layer of ground heights (m)

  /// The fields for YAML and the CLI, by their C++ names.
  void visitFields(FieldVisitor& v) {
    v.field("turn_step_rad", turn_step_rad);
    v.field("terrain_cell_m", terrain_cell_m);
    v.field("terrain_margin_m", terrain_margin_m);
    v.field("arm_thickness_m", arm_thickness_m);
    v.field("target_match_radius_m", target_match_radius_m);
    v.field("elevation_layer", elevation_layer);
  }
  /// Throws InvalidArgument, naming the field, for a turn step outside (0, pi) or a cell,
  /// margin, thickness or radius that is negative, zero where it must be > 0, or not finite.
  void validate() const;
};

/// FCL test of the grab manoeuvre (cabin turn, arm extension) from a base pose against
/// trunks and terrain (map frame).
class GrabManoeuvreChecker {
 public:
  /// `terrain` may be null (no terrain test) or a map with the elevation layer; it is read
  /// by isFree() and must outlive the checker. Throws InvalidArgument for an invalid model
  /// or config, a trunk with a non-finite position or a radius or height <= 0, or a terrain
  /// map without the elevation layer.
  GrabManoeuvreChecker(const machine::MachineModel& model, std::vector<Trunk> trunks,
                       const mapping::GridMap* terrain = nullptr, const GrabCheckConfig& config = {});
  ~GrabManoeuvreChecker();
  GrabManoeuvreChecker(const GrabManoeuvreChecker&) = delete;
  GrabManoeuvreChecker& operator=(const GrabManoeuvreChecker&) = delete;

  /// True if the cabin turn and arm extension from `base` to the trunk at `target` are
  /// collision-free. Thread-safe.
  bool isFree(const Pose2& base, const Eigen::Vector2d& target) const;
  /// True if the cabin body and the retracted arm turn free of the trunks from the cabin yaw
  /// `from_yaw_rad` (relative to the chassis of `base`, rad) through the signed angle
  /// `turn_rad` (positive counter-clockwise, any magnitude: a turn the long way round is
  /// checked the long way), with both grown by `clearance_m` (m, >= 0: the base's error
  /// about the pose, the trunks' in the map). Trunks within target_match_radius_m of
  /// `target` are left out (a non-finite `target`: none). Throws InvalidArgument for a
  /// non-finite yaw or turn or a negative clearance. Thread-safe.
  bool isTurnFree(const Pose2& base, double from_yaw_rad, double turn_rad, const Eigen::Vector2d& target,
                  double clearance_m = 0.0) const;
  /// The cabin's way round to the chassis-relative yaw `to_yaw_rad` (mod 2 pi) from
  /// `from_yaw_rad` and on through `then_rad` (a scan sweep; 0: none): the signed turn the
  /// short way when isTurnFree() passes both parts with `clearance_m`, else the long way
  /// round when it passes those, else the short way. Throws as isTurnFree(). Thread-safe.
  double freeTurn(const Pose2& base, double from_yaw_rad, double to_yaw_rad, double then_rad,
                  const Eigen::Vector2d& target, double clearance_m = 0.0) const;
  /// The number of trunks the checker tests against.
  std::size_t trunkCount() const;

 private:
  struct Impl;
  struct Turn;  // the cabin and retracted-arm sweep shared by isFree() and isTurnFree()
  std::unique_ptr<Impl> impl_;
};

}  // namespace sylva::planning
