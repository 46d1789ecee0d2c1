#pragma once
// The cabin swings the harvesting mission makes where it stops at an approach pose, tested at
// planning time the way the mission tests them there (GrabManoeuvreChecker::checkSwing: the
// arm's links at the arm's joints, carried by the base's 3-D pose): the swing from the
// driving direction to the scan stations and across them (scanStationSwings, the choice the
// mission's scan makes), then the grab's turn from the last station to the tree. The base's
// roll, pitch and height at a planned pose come from the map's elevation (groundPose: the
// plane through the wheels' contacts, as the legs hold the chassis while it stands). The
// planar estimate of the approach poses (GrabManoeuvreChecker::isFree: a level base, the
// retracted arm as a box turning only to the tree) passed poses from which every scan
// station's swing met a neighbour 2.8 m from the slewing axis; with this test such a pose is
// never chosen.
#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/mapping/grid_map.hpp"
#include "sylva/planning/arm_planner.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"

namespace sylva::planning {

/// The scan stations' cabin yaws relative to the bearing of the tree (rad), in the order of the
/// sweep: `stations` spread evenly over +-`sweep_half_angle_rad`, station k turned a further
/// k * `interleave_rad`. InvalidArgument for fewer than one station or a non-finite angle.
std::vector<double> scanStationOffsets(int stations, double sweep_half_angle_rad, double interleave_rad);

/// The scan stations a cabin reaches from where it stands (scanStationSwings).
struct ScanSwings {
  /// Chassis-relative cabin yaws of the stations reached, in the order visited, continuous
  /// with the start yaw (a swing the long way round is not wrapped); empty when the swing to
  /// the first station is blocked every way.
  std::vector<double> yaws;
  int ways_tried = 0;      ///< ways of the sweep checked (at most 4)
  SwingCheck first_block;  ///< the first blocked swing met (free when none was)
};

/// The mission's choice of the scan's swings: across the stations `station_yaws_rad`
/// (chassis-relative, in the sweep's order) from its first or from its last station, each
/// reached from `cabin_yaw_rad` the short way or the long way round, every swing checked by
/// `checker.checkSwing` with the arm at `arm`, the base at `base_in_map` and `clearance_m`
/// (the target's trunk left out: TargetStem). The way that reaches the most stations is taken; a
/// way stops at its first blocked swing. Without a checker (null) every station is reached
/// from the first, the short way. Throws as checkSwing.
ScanSwings scanStationSwings(const GrabManoeuvreChecker* checker, const machine::HeapKinematics& kinematics,
                             const Pose3& base_in_map, const machine::ArmJoints& arm, double cabin_yaw_rad,
                             const std::vector<double>& station_yaws_rad, const TargetStem& target,
                             double clearance_m);

/// The base standing at `pose` on the ground of `map`'s `layer` (elevations, m): the
/// least-squares plane through the wheels' contacts at neutral flexion
/// (HeapKinematics::neutralContactsXy) gives roll and pitch, the height is the plane's at the
/// slewing axis raised until no wheel is below the ground (the simulator's placement of the
/// machine). With fewer than 3 contacts on known ground the base is level, at the mean of
/// the known ones (0 without any). InvalidArgument for a missing layer or a non-finite pose.
Pose3 groundPose(const machine::HeapKinematics& kinematics, const mapping::GridMap& map, const std::string& layer,
                 const Pose2& pose);

/// What the approach poses' swing test checks (ApproachSwingCheck). HarvestMissionConfig::
/// harvestPlanner() sets these from the mission's own scan, arm and swing settings, so the
/// planner tests what the mission will do; the defaults here are those settings' defaults.
struct ApproachSwingConfig {
  /// Test the scan's and the grab's swings at every approach pose (with the grab check's
  /// trunks); off: only the planar grab check (GrabManoeuvreChecker::isFree).
  bool check = true;
  /// Scan stations' cabin yaws relative to the tree's bearing (rad), in the sweep's order:
  /// the mission's default scan (7 stations over +-30 deg, 0.5 deg interleave).
  std::vector<double> station_offsets_rad = scanStationOffsets(7, 0.5235987755982988, 0.008726646259971648);
  /// The arm while the cabin swings to the stations and to the tree: the retract pose the
  /// machine drives in (ArmPlannerConfig's retract_*).
  double arm_boom_rad = ArmPlannerConfig{}.retract_boom_rad;
  double arm_dipper_rad = ArmPlannerConfig{}.retract_dipper_rad;    ///< with arm_boom_rad
  double arm_telescope_m = ArmPlannerConfig{}.retract_telescope_m;  ///< with arm_boom_rad
  /// The links grown by this much (m): the mission's swing_clearance_m.
  double clearance_m = 0.2;
  /// The base stops anywhere within this distance (m) of the planned pose: the path
  /// follower's goal tolerance (control::PurePursuitConfig::goal_tolerance_m, whose default
  /// this is; HarvestMissionConfig::harvestPlanner() sets the mission's). The swings are
  /// tested at the planned pose and at the stops on the tolerance's edge (ApproachSwingCheck::
  /// stopPoses); 0: at the planned pose only. Why: a pose whose swings were free at the plan
  /// (uniform stand, 0.1 trees/m^2, seed 1), the base stopped 0.10 m off it, and from there
  /// every scan station's swing met a trunk 3.14 m from the slewing axis: the tree skipped.
  double stop_position_tolerance_m = 0.25;
  std::string elevation_layer = "elevation";  ///< the map's layer of ground heights (m); flat without it

  /// The retract pose as joints.
  machine::ArmJoints arm() const;
  /// The fields for YAML and the CLI, by their C++ names.
  void visitFields(FieldVisitor& v) {
    v.field("check", check);
    v.field("station_offsets_rad", station_offsets_rad);
    v.field("arm_boom_rad", arm_boom_rad);
    v.field("arm_dipper_rad", arm_dipper_rad);
    v.field("arm_telescope_m", arm_telescope_m);
    v.field("clearance_m", clearance_m);
    v.field("stop_position_tolerance_m", stop_position_tolerance_m);
    v.field("elevation_layer", elevation_layer);
  }
  /// Throws InvalidArgument, naming the field, for no station, a non-finite offset or joint,
  /// or a negative clearance or stop tolerance.
  void validate() const;
};

/// The outcome of ApproachSwingCheck::check at one pose.
struct ApproachSwingVerdict {
  /// The mission scans from here (at least one station reached) and its grab's turn from
  /// the last station reached to the tree is free.
  bool free = true;
  /// Every configured station reached (free or not): the scan the detection was made for.
  bool full_scan = true;
  int stations_reached = 0;  ///< of the configured stations
  /// The blocked swing ("scan": no station reached; "grab_turn"); empty when free.
  std::string swing;
  SwingCheck block;  ///< the check that blocked it, or the first blocked station swing of a part scan
  Pose3 base;        ///< the base's 3-D pose at the planned pose (groundPose)
  /// Where the verdict's swings were met, from the planned pose (map frame, m): zero there;
  /// a stop on the tolerance's edge that is blocked (or scans part of the stations) otherwise.
  Eigen::Vector2d stop_offset_m = Eigen::Vector2d::Zero();
  int stops_tested = 0;  ///< poses tested: the planned one and the stops on the tolerance's edge
  /// One line for a log: "free", or the swing, the stations reached and what blocks it.
  std::string describe() const;
};

/// The mission's swings at a planned approach pose: the cabin from the driving direction
/// (yaw 0) across the scan stations around the tree's bearing (scanStationSwings, the
/// mission's choice of the way), then the grab's turn the short way from the last station
/// reached to the tree, each by GrabManoeuvreChecker::checkSwing at groundPose() with the
/// config's arm and clearance; tested where the base may stop (stopPoses: the planned pose
/// and the edge of the follower's goal tolerance), the verdict the worst of them. Thread-safe.
class ApproachSwingCheck {
 public:
  /// `checker` must not be null; the elevation layer of `map` is copied (a map without it:
  /// a flat ground at 0). InvalidArgument for a null checker or an invalid config.
  ApproachSwingCheck(std::shared_ptr<const GrabManoeuvreChecker> checker, const machine::HeapKinematics& kinematics,
                     const mapping::GridMap& map, const ApproachSwingConfig& config = {});
  /// The swings from `pose` (map frame) to the tree at `target`, at every stop of
  /// stopPoses(pose): free when they are free at each, a full scan when each gets the whole
  /// sweep; stations_reached the fewest, swing, block and stop_offset_m those of the first
  /// stop (in stopPoses' order) that is blocked, else of the first that scans part of them.
  ApproachSwingVerdict check(const Pose2& pose, const Eigen::Vector2d& target) const;
  /// Where the base may stop when driven to `pose`: `pose` itself, then, with a stop
  /// tolerance t > 0, the 8 poses at t from it every 45 deg about it (ahead first,
  /// counter-clockwise), at its heading. The follower bounds the position only (it stops once
  /// within t of the goal; the along-path distance is controlled, the across-path one is not).
  /// The heading is not varied: the scan's stations and the grab's turn are placed about the
  /// tree's bearing from where the base stands (ScanTreeTask, check()), so a heading error
  /// leaves their swings where they are in the map; it moves only the start of the first swing
  /// (the cabin facing the driving direction, the room the machine drove in) and the tilt of
  /// the chassis (the same ground under the rotated wheels). The stops between the samples
  /// (inside the disc, on the arcs between two) are not tested: a scan may still be blocked
  /// where the base stopped, and the mission then re-approaches from another pose.
  std::vector<Pose2> stopPoses(const Pose2& pose) const;
  /// The base's 3-D pose at `pose` as check() tests it.
  Pose3 basePose(const Pose2& pose) const;
  /// The configuration (validated).
  const ApproachSwingConfig& config() const { return config_; }

 private:
  std::shared_ptr<const GrabManoeuvreChecker> checker_;
  machine::HeapKinematics kinematics_;
  mapping::GridMap elevation_;
  bool has_elevation_ = false;
  ApproachSwingConfig config_;
  /// The swings from one stop (check() without the stops).
  ApproachSwingVerdict checkAt(const Pose2& pose, const Eigen::Vector2d& target) const;
};

}  // namespace sylva::planning
