#pragma once
// 3D check (FCL) of the paper's grab manoeuvre from a candidate approach pose (Sec. 8.3):
// the cabin slews with the arm retracted from the driving direction to face the tree,
// then the arm extends in its vertical slab to the trunk. The swept cabin body, retracted
// arm and extended arm are tested against trunk cylinders and, optionally, the terrain
// (an elevation layer, as boxes of `terrain_cell_m`). The target trunk itself is excluded.
//
// The mission's swings (checkSwing(), freeSwing(): the scan stations, the grab's turn, the
// retract) are tested on the machine's real swept volume instead: the cabin's body (a box
// whose tail swings out behind the slewing axis) and the arm's links (boom, dipper with
// telescope, hanging gripper, its open jaws) at the arm's actual joints, carried by the base's full 3-D
// pose (roll, pitch, height), against the trunk cylinders at the heights they pass. On a
// chassis tilted towards a trunk, a link 3.5 m above the base
// sweeps 3.5 sin(tilt) m further out in the map than in the base's plane (0.4 m at 6.8 deg),
// which a planar reach cannot see.
#include <Eigen/Core>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/machine/heap_kinematics.hpp"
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

/// The tree a manoeuvre is for, as far as it is known: it is left out of the check (the
/// gripper reaches it on purpose). It is the one trunk of the checker's list within
/// GrabCheckConfig::target_match_radius_m of `position` that is nearest to the target in
/// position plus radius (the sum of the two differences, m; the radius counts when known):
/// a neighbour nearer the expected position than the target's own trunk but of another
/// radius is not taken for it, and a map's raster radii (never below half a cell) never
/// leave the target unmatched. Every other trunk, however near the target, is tested.
struct TargetStem {
  /// Expected stem axis (map frame, m); non-finite: no target, every trunk is tested.
  Eigen::Vector2d position = Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  /// Expected stem radius (m); non-finite: unknown (matched by position alone).
  double radius_m = std::numeric_limits<double>::quiet_NaN();
  TargetStem() = default;
  /// A target at `p` (map frame, m) of radius `r` (m; NaN: unknown). Implicit from a position.
  TargetStem(const Eigen::Vector2d& p, double r = std::numeric_limits<double>::quiet_NaN())  // NOLINT
      : position(p), radius_m(r) {}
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
  /// The farthest the target's trunk in the checker's list may stand from the target's
  /// expected position (m): the map-to-detection offset of a stem (the mission's map trunks
  /// against the detected axis). The swing check leaves out only one trunk, the target's
  /// (TargetStem); isFree(), the planar estimate whose extended arm is a 1.2 m slab, every
  /// trunk within it.
  double target_match_radius_m = 1.0;
  std::string elevation_layer = "elevation";  ///< the terrain map's layer of ground heights (m)
  /// Radius of the boom's capsule in the swing check (m): HEAP's boom as the simulator's
  /// MuJoCo model has it (sim/simulated_machine_model.cpp).
  double boom_radius_m = 0.2;
  /// Radius of the dipper's capsule with the telescope in it (m), as the simulator's model.
  double dipper_radius_m = 0.15;
  /// Radius of the gripper's capsule (m), from the arm tip down to the gripper point
  /// (gripper_drop_m below it): the simulator's 0.25 m gripper body.
  double gripper_radius_m = 0.25;

  /// The fields for YAML and the CLI, by their C++ names.
  void visitFields(FieldVisitor& v) {
    v.field("turn_step_rad", turn_step_rad);
    v.field("terrain_cell_m", terrain_cell_m);
    v.field("terrain_margin_m", terrain_margin_m);
    v.field("arm_thickness_m", arm_thickness_m);
    v.field("target_match_radius_m", target_match_radius_m);
    v.field("elevation_layer", elevation_layer);
    v.field("boom_radius_m", boom_radius_m);
    v.field("dipper_radius_m", dipper_radius_m);
    v.field("gripper_radius_m", gripper_radius_m);
  }
  /// Throws InvalidArgument, naming the field, for a turn step outside (0, pi) or a cell,
  /// margin, thickness or radius that is negative, zero where it must be > 0, or not finite.
  void validate() const;
};

/// The outcome of a swing check (GrabManoeuvreChecker::checkSwing): free, or the first
/// sampled pose of the swing that touches a trunk and what touches it.
struct SwingCheck {
  bool free = true;  ///< no sampled pose of the swing touches a trunk
  /// Chassis-relative cabin yaw (rad, on the swing's own count: not wrapped) of the first
  /// pose that touches a trunk; NaN when free.
  double blocked_yaw_rad = std::numeric_limits<double>::quiet_NaN();
  /// The part that touches it: "boom", "dipper", "gripper", "open jaws" or "cabin" (the cabin's body) in
  /// checkSwing(); "cabin's swing circle", "retracted arm's box" or "extended arm's slab" in
  /// the planar checkGrab() and checkExtension(); empty when free.
  std::string part;
  /// The obstacle is a terrain column, not a trunk (checkExtension() with a terrain map):
  /// `trunk` then holds the column's centre, half its cell as radius and its top as base_z_m.
  bool terrain = false;
  Trunk trunk;       ///< the trunk it touches (valid when not free)
  /// Horizontal distance (m) of that trunk's axis from the slewing axis; NaN when free.
  double trunk_distance_m = std::numeric_limits<double>::quiet_NaN();
  int poses = 0;  ///< sampled cabin yaws tested
  /// One line for a log: "free", or the link, the cabin yaw and the trunk that blocks it.
  std::string describe() const;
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
  /// collision-free: the planning-time estimate at a planned pose (level base, the retracted
  /// arm as a box of arm_retracted_reach_m at cabin height); the mission checks each swing
  /// it makes with checkSwing() at the pose the base stands at. Thread-safe.
  bool isFree(const Pose2& base, const Eigen::Vector2d& target) const;
  /// isFree() with what blocks it: the first part (the cabin's swing circle, the retracted
  /// arm's box at a sampled yaw of the turn from the driving direction, the extended arm's
  /// slab), the trunk (or terrain column) and the chassis-relative cabin yaw. InvalidArgument
  /// for a non-finite pose or target. Thread-safe.
  SwingCheck checkGrab(const Pose2& base, const Eigen::Vector2d& target) const;
  /// The third part of isFree() alone: the arm extended in its slab (arm_slab_width_m wide,
  /// arm_thickness_m thick at arm_height_m) from arm_retracted_reach_m out to the trunk at
  /// `target`, against the trunks (those within target_match_radius_m of the target left
  /// out) and the terrain. What the arm planner tests of the extension at the stand, where
  /// the cabin's turn before it is tested on the arm's links (checkSwing). InvalidArgument
  /// for a non-finite pose or target. Thread-safe.
  SwingCheck checkExtension(const Pose2& base, const Eigen::Vector2d& target) const;
  /// The cabin's swing from the chassis-relative yaw `from_yaw_rad` through the signed
  /// `turn_rad` (rad, positive counter-clockwise, any magnitude: a turn the long way round is
  /// checked the long way) with the arm held at `arm`, the base at `base_in_map` (its full
  /// 3-D pose: position with the ground height, roll, pitch, yaw). Tested: the cabin's body
  /// (the box of HeapKinematicsConfig's cabin_body_*: its tail swings out behind the axis,
  /// so a trunk beside the machine that the side clears can be struck by the tail) and the
  /// arm's links as capsules (boom, dipper with telescope, gripper hanging gripper_drop_m
  /// below the tip; radii from the config) with the open jaws (a sphere of the kinematics'
  /// gripper_jaw_span_m / 2 about the gripper point, always: the jaws are open through the
  /// mission's swings), grown by `clearance_m` (m, >= 0: the error of the
  /// base's pose and of the map's trunks), at cabin yaws spaced so no point of them moves
  /// more than half a link's radius between two, against the trunk cylinders (the cabin's box
  /// grown by the clearance on each side: its corners by up to sqrt(3) times that). A trunk
  /// that the grown parts touch at the swing's start already (the machine stands there)
  /// must not come closer: the swing is blocked where any bare part's distance to it falls
  /// below its distance at the start or the clearance, whichever is less, and at once where
  /// a bare part touches it at the start. The target's trunk
  /// (TargetStem) is left out. Throws InvalidArgument for a non-finite yaw, turn, pose or
  /// joint, or a negative clearance. Thread-safe.
  SwingCheck checkSwing(const machine::HeapKinematics& kinematics, const Pose3& base_in_map,
                        const machine::ArmJoints& arm, double from_yaw_rad, double turn_rad,
                        const TargetStem& target, double clearance_m = 0.0) const;
  /// The cabin's free way to the chassis-relative yaw `to_yaw_rad` (mod 2 pi) from
  /// `from_yaw_rad` as checkSwing() tests it: the signed turn the short way when that is
  /// free, else the long way round when that is, else NaN (blocked both ways; `blocked`, if
  /// given, then holds the short way's check). 0 when the cabin is there already. Throws as
  /// checkSwing(). Thread-safe.
  double freeSwing(const machine::HeapKinematics& kinematics, const Pose3& base_in_map, const machine::ArmJoints& arm,
                   double from_yaw_rad, double to_yaw_rad, const TargetStem& target, double clearance_m = 0.0,
                   SwingCheck* blocked = nullptr) const;
  /// The terrain map's ground height at `p` (m, map frame): where isFree() stands the base;
  /// 0 without a terrain map or where the map has no height.
  double groundHeight(const Eigen::Vector2d& p) const;
  /// The number of trunks the checker tests against.
  std::size_t trunkCount() const;

 private:
  struct Impl;
  struct Turn;  // the cabin and retracted-arm sweep of isFree() (the planned pose, planar)
  std::unique_ptr<Impl> impl_;
};

}  // namespace sylva::planning
