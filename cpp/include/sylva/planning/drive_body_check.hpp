#pragma once
// The driving machine's upper body (the cabin's box facing forward and the retracted arm) tilted
// as the map's ground tilts the chassis, against the map's trunks: the drive's test beside the
// planar path footprint (BasePlanner::setBodyCheck).

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/mapping/grid_map.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"

namespace sylva::planning {

/// The poses the chassis can rest in at `pose` on the ground of `map`'s `layer` with its
/// legs held (as the mission drives): on three of the four wheels' contacts at neutral
/// flexion (HeapKinematics::neutralContactsXy), the fourth on or below their plane. A rigid
/// chassis on uneven ground rocks between two such planes (on the two wheels of a diagonal
/// and either of the others) and tilts further than the least-squares plane of groundPose():
/// a wheel in a 0.4 m hollow beside a trunk rolled the simulated machine 10 deg where that
/// plane gives 7. Fewer than four contacts on known ground: groundPose() alone.
/// InvalidArgument as groundPose().
std::vector<Pose3> restingPoses(const machine::HeapKinematics& kinematics, const mapping::GridMap& map,
                                const std::string& layer, const Pose2& pose);

/// What the drive's body test checks (DriveBodyCheck).
struct DriveBodyConfig {
  /// Test the driving machine's upper body (the cabin's box facing forward and the arm in the
  /// kinematics' retract pose with its open jaws) at every planned pose, tilted as the ground
  /// tilts the chassis, against the map's trunks; off: the path footprint alone (a cabin
  /// leaning over a hollow can then strike a trunk the footprint passes). The planner tests the
  /// path it found and mends it where the body fails (BasePlannerConfig::body_repair_expansions);
  /// see docs/planning.md.
  bool check = true;
  /// The least horizontal distance (m) kept between the body and a trunk's surface. 0.3 m is
  /// the room the path footprint leaves beside the level cabin (its 1.2 m half width less the
  /// cabin's 0.9 m), so on level ground the check refuses no pose beside the cabin that the
  /// footprint passes and only a tilted chassis is refused more; it is also above the
  /// follower's usual distance from the path (99th percentile 0.27 m over the 257 drives of the
  /// mission matrix at 025cc7b). It does not cover the largest (0.32 m) with the estimate's
  /// error on top: a larger clearance would refuse level poses the footprint passes and
  /// change every plan in a dense stand; a drive that strays farther is stopped by the
  /// follow_path task's corridor (clearance + layers.drive_stem_margin_m).
  double clearance_m = 0.3;
  /// The fields for YAML and the CLI, by their C++ names.
  void visitFields(FieldVisitor& v) {
    v.field("check", check);
    v.field("clearance_m", clearance_m);
  }
  /// Throws InvalidArgument, naming the field, for a negative or non-finite clearance.
  void validate() const;
};

/// The driving machine's upper body against the trunks (thread-safe). The path footprint holds
/// the chassis and tyres, which stay near the ground; the cabin (1.8-3.2 m up) and the
/// retracted arm (its elbow 5.5 m up) lean with the chassis, h sin(tilt) further out in the
/// map than in the base's plane: on a 10 deg roll the cabin's top edge is 1.44 m beside the
/// slewing axis, 0.24 m outside the 1.2 m footprint, and the simulated machine's cabin struck a
/// trunk the path passed 0.4 m outside the footprint (uniform stand, 0.05 trees/m^2, seed 3).
/// A trunk is a vertical cylinder as tall as the machine (the stem layer holds no lean), so
/// the body meets it where the body's outline seen from above (the box's tilted corners'
/// convex hull, the arm's tilted links as capsules, the open jaws as a disc about the gripper)
/// meets the trunk's disc; tested at every resting pose (restingPoses) of the elevation layer
/// of the map, a flat ground at 0 without it.
///
/// Cost: the exact test (four planes from the map, the hull, every link) runs only for the
/// trunks a cheap bound cannot clear: per map cell the range of the ground under any wheel
/// (every heading) bounds the chassis' tilt, and a body point h above the base then moves at
/// most h sin(tilt) (plus a little for its distance from the axis) from where the level body
/// has it, so a trunk whose distance from the level outline exceeds that plus the clearance
/// is clear without placing the body. The answer is the exact test's.
class DriveBodyCheck {
 public:
  /// Where the drive starts: the trunks the body is already nearer to than the clearance,
  /// with that distance (a drive must never come nearer to them than it stands).
  struct Start {
    std::vector<std::pair<std::size_t, double>> near;  ///< trunk index, body distance (m)
  };
  /// `trunks` the map's (trunksFromStemLayer); the cabin box, the arm's retract pose
  /// (HeapKinematics::retractPose), the links' radii and the jaws' span are `kinematics`'; the
  /// elevation layer `elevation_layer` of `map` is copied, each cell the median of the ground
  /// under a tyre about it (its diameter square, every 0.2 m: a map's elevation holds single
  /// cells of stones, stems' edges and brush, 0.2 m and more above the ground in 1 % of a
  /// simulated stand's cells, and one under a wheel would tilt a plane through three).
  /// InvalidArgument for an invalid config or a trunk that is not finite.
  DriveBodyCheck(std::vector<Trunk> trunks, const machine::HeapKinematics& kinematics, const mapping::GridMap& map,
                 const std::string& elevation_layer, const DriveBodyConfig& config = {});
  /// The body's least horizontal distance (m) to each trunk near it at `pose` over the
  /// resting poses (negative: they overlap), as (trunk index, distance) for the trunks nearer
  /// than the clearance; empty when none is.
  std::vector<std::pair<std::size_t, double>> near(const Pose2& pose) const;
  /// The start's allowance (near() at the start pose).
  Start atStart(const Pose2& pose) const { return Start{near(pose)}; }
  /// Whether the body keeps the clearance from every trunk at `pose`; with `start`, a trunk
  /// the start is nearer to keeps the start's distance instead; with `among` (indices into
  /// trunks()), from those trunks only.
  bool isFree(const Pose2& pose, const Start* start = nullptr, const std::vector<std::size_t>* among = nullptr) const;
  /// The trunks (indices into trunks()) isFree() finds the body too near to at `pose`.
  std::vector<std::size_t> refusing(const Pose2& pose, const Start* start = nullptr,
                                    const std::vector<std::size_t>* among = nullptr) const;
  /// The least distance (m) of the body to any trunk at `pose` (+inf when none is within the
  /// body's reach plus 1 km), by the exact test alone: for tests and logs.
  double clearance(const Pose2& pose) const;
  /// The largest chassis tilt (rad) the bound allows at `position` (the range of the ground
  /// under the wheels at any heading; pi/2 off the map): for tests and logs.
  double tiltBound(const Eigen::Vector2d& position) const;
  /// The ground the chassis rests on (the elevation layer's median under a tyre, the
  /// constructor's); an empty map without the elevation layer.
  const mapping::GridMap& ground() const { return elevation_; }
  /// The layer of ground() that holds it.
  const std::string& groundLayer() const { return layer_; }
  /// The trunks tested.
  const std::vector<Trunk>& trunks() const { return trunks_; }
  /// The configuration (validated).
  const DriveBodyConfig& config() const { return config_; }

 private:
  // A part of the body seen from above with the cabin forward: a segment on the base's x axis
  // (the arm's links, the jaws) or the cabin's box, and what bounds its move on a tilt.
  struct Part {
    Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();  // base frame
    double radius_m = 0.0;
    double z_max = 0.0;   // |z| max of its points above the base origin
    double x_max = 0.0;   // |x| max
    double y_max = 0.0;   // |y| max
  };
  std::vector<std::pair<std::size_t, double>> distances(const Pose2& pose, double within_m, bool bound,
                                                        const std::vector<std::size_t>* among = nullptr) const;
  double sinTiltBound(const Eigen::Vector2d& position, double& cos_tilt) const;
  double levelLowerBound(const Eigen::Vector2d& q, double sin_tilt, double cos_tilt) const;
  std::vector<Trunk> trunks_;
  machine::HeapKinematics kinematics_;
  mapping::GridMap elevation_;
  std::string layer_;
  bool has_elevation_ = false;
  DriveBodyConfig config_;
  std::vector<Eigen::Vector3d> box_;  // the cabin box's corners (base frame)
  Part box_part_;                     // the box as a Part (a, b: its x-y corners, min and max)
  static constexpr std::size_t kLinks = 5;
  std::array<Part, kLinks> links_;    // the arm's links, the gripper and the jaws (base frame)
  std::array<Eigen::Vector2d, machine::kLegCount> contacts_;  // neutralContactsXy
  double reach_xy_ = 0.0;   // the body's farthest horizontal point from the slewing axis, level
  double top_z_ = 0.0;      // the body's highest point above the base origin
  double max_trunk_radius_ = 0.0;
  // The tilt bound: per cell of elevation_ the range (max - min) of the ground within a
  // wheel's reach of the cell at any heading (NaN: none known), and the largest slope of a
  // plane through the contacts (any three, or all in least squares) per metre of range.
  std::vector<float> range_;
  double slope_per_m_ = 0.0;
  // Trunks bucketed on a square grid (cell_m_) for the per-pose search.
  Eigen::Vector2d grid_min_ = Eigen::Vector2d::Zero();
  double cell_m_ = 2.0;
  int nx_ = 0, ny_ = 0;
  std::vector<std::vector<std::size_t>> buckets_;
};

}  // namespace sylva::planning
