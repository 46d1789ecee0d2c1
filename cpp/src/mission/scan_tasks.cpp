// Steps 5 and 6 of the grab sequence: the stop-and-scan cabin sweep around the expected
// tree, the detection of its stem (known-diameter fit first, the detector as fallback) and
// the blind target at the map position when nothing is detected.
#include "mission_task.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "sylva/core/cpu_clock.hpp"
#include "sylva/perception/local_map.hpp"
#include "sylva/planning/approach_swings.hpp"

namespace sylva::mission {
namespace {

/// Stop-and-scan cabin sweep around the expected tree (paper Sec. 6).
class ScanTreeTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  void onRequest(TickContext&) override {
    station_ = 0;
    phase_ = Phase::Slew;
    scans_.clear();
    extrinsics_.clear();
    have_targets_ = false;
    sensors_ = m_.config.scan.sensorList();
  }
  TaskState onPoll(TickContext& ctx) override {
    TreeOutcome* t = m_.tree();
    if (t == nullptr) return failed("scan_failed", "no current tree");
    const ScanConfig& sc = m_.config.scan;
    if (!have_targets_) {
      // Station yaws (cabin relative to the chassis) across the sweep around the tree bearing.
      const Pose2 base = m_.basePose();
      const Eigen::Vector2d rel = base.inverse().transform(t->position_m);
      const double bearing = std::atan2(rel.y(), rel.x());
      std::vector<double> stations;
      for (double o : planning::scanStationOffsets(sc.stations, sc.sweep_half_angle_rad, sc.interleave_rad))
        stations.push_back(bearing + o);
      // The swing to the first station and on across the sweep, checked against the map's
      // trunks on the arm's swept volume (GrabManoeuvreChecker::checkSwing: the arm at its
      // joints now, the base at its 3-D pose where it stopped, roll and pitch included),
      // with swing_clearance_m: across the sweep either way (from its first or its last
      // station), reached the short way or the long way round; the way that reaches the
      // most stations is taken, and the stations past a blocked swing are left out (scanned
      // from fewer yaws rather than not at all): planning::scanStationSwings, the choice the
      // planner tests at every approach pose (planning::ApproachSwingCheck). Blocked at the
      // first station every way, the scan fails and says where: the cabin never swings into
      // a trunk.
      yaw_ = m_.state.cabin_yaw_rad;
      last_yaw_reading_ = yaw_;
      start_yaw_ = yaw_;
      const planning::GrabManoeuvreChecker* checker = m_.planning ? m_.planning->grabChecker().get() : nullptr;
      // The tree scanned is left out by what is known of it: its map position and radius.
      const planning::TargetStem scanned(t->position_m,
                                         m_.treeDbhKnown() ? m_.treeDbhRadius() : std::numeric_limits<double>::quiet_NaN());
      const planning::ScanSwings swings =
          planning::scanStationSwings(checker, m_.kin, m_.state.base_pose, machine::armJoints(m_.state), yaw_, stations,
                                      scanned, m_.config.swing_clearance_m);
      if (checker != nullptr) {
        values_["stations_free"] = static_cast<double>(swings.yaws.size());
        values_["swing_ways_tried"] = static_cast<double>(swings.ways_tried);
        values_["swing_check_trunks"] = static_cast<double>(checker->trunkCount());
        if (swings.yaws.empty()) {
          // Its own reason, with the stand: the grab sequence re-approaches the tree from
          // another pose (the reapproach leaf; plan_approach leaves out the poses the base
          // may stop at here).
          m_.pending = holdCommand();
          values_["base_x_m"] = base.x;
          values_["base_y_m"] = base.y;
          values_["base_yaw_rad"] = base.yaw_rad;
          return failed(kScanBlocked, "the cabin's swing to every scan station is blocked (either way round, from "
                                      "either end of the sweep): " + swings.first_block.describe());
        }
      }
      targets_ = swings.yaws;
      values_["cabin_turn_rad"] = targets_.front() - yaw_;
      values_["stations"] = static_cast<double>(targets_.size());
      have_targets_ = true;
      phase_start_s_ = ctx.now_s;
    }
    // The cabin yaw followed continuously (a reading wrapped to (-pi, pi] or not), so a
    // swing the long way round is not cut short.
    yaw_ += wrapAngle(m_.state.cabin_yaw_rad - last_yaw_reading_);
    last_yaw_reading_ = m_.state.cabin_yaw_rad;
    machine::MachineCommand cmd = holdCommand();
    const double target = targets_[static_cast<std::size_t>(station_)];
    const double err = target - yaw_;
    if (ctx.now_s - phase_start_s_ > sc.max_station_s) {
      m_.pending = cmd;
      const Pose2 base = m_.basePose();
      std::ostringstream os;
      os << "cabin did not reach scan station " << station_ << " within " << sc.max_station_s << " s (cabin yaw "
         << yaw_ << " rad, station at " << target << " rad, swing from " << start_yaw_ << " rad; base at " << base.x
         << ", " << base.y << ", yaw " << base.yaw_rad << " rad)";
      return failed("scan_failed", os.str());
    }
    if (phase_ == Phase::Slew) {
      const double limit = m_.kin.config().cabin_yaw_rate_radps;
      cmd.cabin_yaw_rate_radps = std::clamp(sc.slew_gain_per_s * err, -limit, limit);
      if (std::abs(err) < sc.slew_tolerance_rad && std::abs(m_.state.cabin_yaw_rate_radps) < 0.02) {
        phase_ = Phase::Settle;
        settle_start_s_ = ctx.now_s;
        cmd.cabin_yaw_rate_radps = 0.0;
      }
    } else if (phase_ == Phase::Settle) {
      if (ctx.now_s - settle_start_s_ >= sc.settle_s) {
        phase_ = Phase::Collect;
        collect_after_s_ = ctx.now_s;
        got_.assign(sensors_.size(), 0);
        last_stamp_.assign(sensors_.size(), ctx.now_s);
      }
    } else {
      bool all = true;
      for (std::size_t i = 0; i < sensors_.size(); ++i) {
        if (got_[i] >= sc.scans_per_station) continue;
        machine::LidarScan scan;
        Stopwatch scan_sw;
        const double scan_cpu0 = processCpuSeconds();
        const bool have = m_.machine.latestScan(sensors_[i], last_stamp_[i], scan);
        m_.sensor_s += scan_sw.elapsedSeconds();
        m_.sensor_cpu_s += processCpuSeconds() - scan_cpu0;
        if (have && scan.stamp_s > collect_after_s_) {
          last_stamp_[i] = scan.stamp_s;
          ++got_[i];
          if (scan.points.size() > 0) {
            perception::SweepScan s;
            s.points = std::move(scan.points);
            s.sensor = scan.sensor_id;
            s.chassis_roll_rad = m_.state.imu.roll_rad;
            s.chassis_pitch_rad = m_.state.imu.pitch_rad;
            s.cabin_yaw_rad = m_.state.cabin_yaw_rad;
            scans_.push_back(std::move(s));
            extrinsics_[scan.sensor_id] = scan.sensor_in_base.isometry();
          }
        }
        if (got_[i] < sc.scans_per_station) all = false;
      }
      if (all) {
        ++station_;
        phase_ = Phase::Slew;
        phase_start_s_ = ctx.now_s;
        if (station_ >= static_cast<int>(targets_.size())) return finish();
      }
    }
    m_.pending = cmd;
    return TaskState::Acknowledged;
  }

 private:
  enum class Phase { Slew, Settle, Collect };
  TaskState finish() {
    m_.pending = holdCommand();
    if (scans_.empty()) return failed("scan_failed", "no LiDAR returned points (sensors: " + joined() + ")");
    perception::LocalMapAssembler assembler(m_.config.local_map);
    for (const auto& kv : extrinsics_) assembler.setSensorExtrinsic(kv.first, kv.second);
    perception::LocalMapReport report;
    m_.local_map = assembler.assemble(scans_, &report);
    // local: origin at the base, x along the base heading, z against gravity.
    const Pose3& base = m_.state.base_pose;
    m_.map_T_local = Eigen::Translation3d(base.translation) *
                     Eigen::AngleAxisd(base.toPose2().yaw_rad, Eigen::Vector3d::UnitZ());
    m_.have_scan = true;
    values_["scans"] = static_cast<double>(report.scans);
    values_["points"] = static_cast<double>(report.points_out);
    return TaskState::Succeeded;
  }
  std::string joined() const {
    std::string s;
    for (const auto& n : sensors_) s += (s.empty() ? "" : ", ") + n;
    return s;
  }

  int station_ = 0;
  Phase phase_ = Phase::Slew;
  std::vector<double> targets_;  // station yaws, continuous with yaw_
  bool have_targets_ = false;
  double yaw_ = 0.0;               // the cabin yaw, unwrapped from the task's start
  double last_yaw_reading_ = 0.0;
  double start_yaw_ = 0.0;         // the cabin yaw when the swing to the stations began
  double phase_start_s_ = 0.0;
  double settle_start_s_ = 0.0;
  double collect_after_s_ = 0.0;
  std::vector<int> got_;
  std::vector<double> last_stamp_;
  std::vector<std::string> sensors_;
  std::vector<perception::SweepScan> scans_;
  std::map<std::string, Eigen::Isometry3d> extrinsics_;
};

class DetectTreeTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  TaskState onPoll(TickContext&) override {
    TreeOutcome* t = m_.tree();
    if (t == nullptr) return failed("no_tree_detected", "no current tree");
    if (!m_.have_scan || m_.local_map.size() == 0) return failed("no_tree_detected", "no local map (scan first)");
    const Eigen::Isometry3d local_T_map = m_.map_T_local.inverse();
    const Eigen::Vector3d exp3 = local_T_map * Eigen::Vector3d(t->position_m.x(), t->position_m.y(), m_.map_T_local.translation().z());
    const Eigen::Vector2d expected = exp3.head<2>();
    const double prior_dbh = m_.trees[static_cast<std::size_t>(m_.current)].dbh_m;
    std::string known_diameter_why;
    if (m_.config.use_known_diameter && std::isfinite(prior_dbh) && prior_dbh > 0) {
      // Local frame: the sensors looked from about the base (its origin).
      const Eigen::Vector2d origin_xy = m_.local_map.origin().head<2>();
      // The tree list's position is the stem axis at the ground (TargetTree::position_m, the
      // stand detection's TreeDetection::position that `sylva detect` writes).
      constexpr double kTreeListPositionHeightM = 0.0;
      const perception::KnownDiameterStemFit kd = perception::fitStemWithKnownDiameter(
          m_.local_map.xyz(), expected - origin_xy, kTreeListPositionHeightM, -origin_xy, prior_dbh,
          m_.config.known_diameter_stem);
      values_["known_diameter_inliers"] = kd.inliers;
      if (kd.ok) {
        const Eigen::Vector2d axis = kd.centreAt(m_.config.arm_planner.grasp_height_m) + origin_xy;
        setTarget(*t, axis, kd.ground_z_m + m_.local_map.origin().z(), 0.5 * prior_dbh,
                  kd.centreAt(1.0) - kd.centreAt(0.0));
        m_.trunk_radius_known = true;
        values_["known_diameter_arc"] = kd.arc_coverage;
        values_["dbh_m"] = prior_dbh;
        return TaskState::Succeeded;  // the detector is only the fallback: not run
      }
      values_["known_diameter_failed"] = 1.0;
      known_diameter_why = "; known-diameter stem fit: " + kd.why;
    }
    perception::TreeDetectorConfig dc = m_.config.detector;
    const double h = m_.config.scan.patch_half_size_m;
    dc.crop_box_xy_m = {expected.x() - h, expected.y() - h, expected.x() + h, expected.y() + h};
    const perception::TreeDetector detector(dc);
    const perception::DetectionResult r = detector.detect(m_.local_map, expected);
    values_["detections"] = static_cast<double>(r.trees.size());
    values_["detect_time_s"] = r.stats.time_s;
    const perception::TreeDetection* target = r.target();
    if (r.status != perception::DetectionStatus::Ok || target == nullptr) {
      return failed("no_tree_detected", std::string(perception::detectionStatusName(r.status)) + " (" +
                                            std::to_string(r.trees.size()) + " trees in the patch)" +
                                            known_diameter_why);
    }
    // Grasp at the stem axis at the planner's grasp height, as the known-diameter path does:
    // the line through the axis at the ground and the centre at breast height (lean
    // included; the same point without a fitted lean). The breast-height centre itself is
    // the lean times the height between the two off the axis where the gripper closes
    // (0.10 m on a stem leaning 19 deg, measured).
    const bool fitted = std::isfinite(target->dbh_m);
    const Eigen::Vector2d base_xy = target->position.head<2>();
    const double grasp_h = m_.config.arm_planner.grasp_height_m;
    const Eigen::Vector2d local_xy = base_xy + (target->breast_height_xy - base_xy) * (grasp_h / dc.stem.breast_height_m);
    setTarget(*t, local_xy, target->position.z(), fitted ? 0.5 * target->dbh_m : m_.treeDbhRadius(),
              (target->breast_height_xy - base_xy) / dc.stem.breast_height_m);
    m_.trunk_radius_known = fitted || m_.treeDbhKnown();
    if (fitted) values_["dbh_m"] = target->dbh_m;
    return TaskState::Succeeded;
  }

 private:
  // The grasp target from a point of the stem axis in the local map (x-y, ground z).
  // `lean_per_m`: the axis's horizontal shift per m of height (local frame), its direction.
  void setTarget(TreeOutcome& t, const Eigen::Vector2d& local_xy, double local_ground_z, double trunk_radius_m,
                 const Eigen::Vector2d& lean_per_m) {
    const Eigen::Vector3d map_xyz = m_.map_T_local * Eigen::Vector3d(local_xy.x(), local_xy.y(), local_ground_z);
    m_.grasp_target = map_xyz.head<2>();
    const Eigen::Vector3d axis = m_.map_T_local.linear() * Eigen::Vector3d(lean_per_m.x(), lean_per_m.y(), 1.0);
    // A lean the arm cannot follow (beyond 60 deg, or not finite): vertical.
    m_.grasp_axis = axis.allFinite() && axis.z() > 0.5 * axis.norm() ? Eigen::Vector3d(axis.normalized())
                                                                     : Eigen::Vector3d::UnitZ();
    m_.grasp_ground_z = map_xyz.z();  // the ground under the stem, seen by the machine
    m_.trunk_radius_m = trunk_radius_m;
    m_.blind = false;
    t.detected = true;
    t.grasp_target_m = m_.grasp_target;
    values_["offset_m"] = (m_.grasp_target - t.position_m).norm();
  }
};

/// The paper's fallback (Sec. 9.3): no tree detected near the target -> grab at the map position.
class BlindTargetTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  TaskState onPoll(TickContext&) override {
    TreeOutcome* t = m_.tree();
    if (t == nullptr) return failed("arm_failed", "no current tree");
    m_.grasp_target = t->position_m;
    m_.grasp_axis = Eigen::Vector3d::UnitZ();  // no lean known
    m_.grasp_ground_z = m_.groundAt(t->position_m);
    m_.trunk_radius_m = m_.treeDbhRadius();
    m_.trunk_radius_known = m_.treeDbhKnown();
    m_.blind = true;
    t->detected = false;
    t->grasp_target_m = m_.grasp_target;
    return TaskState::Succeeded;
  }
};

}  // namespace

std::shared_ptr<MissionTask> makeScanTask(HarvestMission::Impl& m, const std::string& type) {
  if (type == "scan_tree") return std::make_shared<ScanTreeTask>(m, type);
  if (type == "detect_tree") return std::make_shared<DetectTreeTask>(m, type);
  if (type == "blind_target") return std::make_shared<BlindTargetTask>(m, type);
  return nullptr;
}

}  // namespace sylva::mission
