#include "sylva/mission/harvest_mission.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "sylva/control/planned_path.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/mission/async_action.hpp"
#include "sylva/mission/tree_loader.hpp"
#include "sylva/planning/footprint_checker.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"
#include "arm_motion.hpp"
#include "map_trunks.hpp"
#include "own_footprint.hpp"

namespace sylva::mission {

// ---- configs ------------------------------------------------------------------------

void ScanConfig::visitFields(FieldVisitor& v) {
  v.field("sensors", sensors);  // comma-separated
  v.field("sweep_half_angle_rad", sweep_half_angle_rad);
  v.field("stations", stations);
  v.field("interleave_rad", interleave_rad);
  v.field("slew_gain_per_s", slew_gain_per_s);
  v.field("slew_tolerance_rad", slew_tolerance_rad);
  v.field("settle_s", settle_s);
  v.field("scans_per_station", scans_per_station);
  v.field("max_station_s", max_station_s);
  v.field("patch_half_size_m", patch_half_size_m);
}

std::vector<std::string> ScanConfig::sensorList() const {
  std::vector<std::string> out;
  std::stringstream ss(sensors);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto b = item.find_first_not_of(" \t");
    const auto e = item.find_last_not_of(" \t");
    if (b != std::string::npos) out.push_back(item.substr(b, e - b + 1));
  }
  return out;
}

void ScanConfig::validate() const {
  require(!sensorList().empty(), "ScanConfig.sensors must name at least one LiDAR (comma-separated)");
  require(std::isfinite(sweep_half_angle_rad) && sweep_half_angle_rad >= 0.0 && sweep_half_angle_rad < M_PI,
          "ScanConfig.sweep_half_angle_rad must be in [0, pi)");
  require(stations >= 1, "ScanConfig.stations must be >= 1");
  require(std::isfinite(interleave_rad) && std::abs(interleave_rad) < 0.1, "ScanConfig.interleave_rad must be finite and below 0.1 rad");
  require(slew_gain_per_s > 0.0, "ScanConfig.slew_gain_per_s must be > 0");
  require(slew_tolerance_rad > 0.0, "ScanConfig.slew_tolerance_rad must be > 0");
  require(settle_s >= 0.0, "ScanConfig.settle_s must be >= 0");
  require(scans_per_station >= 1, "ScanConfig.scans_per_station must be >= 1");
  require(max_station_s > 0.0, "ScanConfig.max_station_s must be > 0");
  require(patch_half_size_m > 0.0, "ScanConfig.patch_half_size_m must be > 0");
}

void GrabConfig::visitFields(FieldVisitor& v) {
  v.field("gripper_open_s", gripper_open_s);
  v.field("release_after_grab", release_after_grab);
  v.field("check_manoeuvre", check_manoeuvre);
  v.field("stem_layer", stem_layer);
}

void GrabConfig::validate() const {
  require(std::isfinite(gripper_open_s) && gripper_open_s > 0.0, "GrabConfig.gripper_open_s must be > 0");
  require(!check_manoeuvre || !stem_layer.empty(), "GrabConfig.stem_layer must name a layer when check_manoeuvre is on");
}

perception::LocalMapAssemblerConfig HarvestMissionConfig::defaultLocalMap() {
  perception::LocalMapAssemblerConfig c;
  c.cabin_joint_xyz_m = {0.0, 0.0, 0.0};
  c.cabin_crop_box_m = {-1.0, -8.0, -1.0, 9.0, 8.0, 10.0};  // arm reach 8 m (paper Sec. 9.2), ground to crowns
  return c;
}

planning::BasePlannerConfig HarvestMissionConfig::defaultPlanner() {
  planning::BasePlannerConfig c;
  c.approach.distances_m = {4.0, 4.8, 5.6};
  // 8 headings (every 45 deg) instead of the paper's example 5: 5 uniform headings over
  // [-pi, pi) are -180, -108, -36, 36, 108 deg, so in an alley along x only the pose facing
  // back (-180 deg) fits (a 6.2 x 2.4 m footprint at 36 deg is 4.7 m wide, the alley 4 m):
  // the machine had to turn round in the alley (measured: a 46 m path with 12 cusps to a
  // tree 10 m ahead, which the follower could not track). The headings start at the start
  // yaw (the library default), so 8 include the current heading, its reverse and the two
  // perpendicular ones wherever the alley points.
  c.approach.num_headings = 8;
  return c;
}

planning::OccupancyConfig HarvestMissionConfig::defaultReachOccupancy() {
  planning::OccupancyConfig c;
  c.layer = "arm_occupancy";
  c.unknown_is_obstacle = false;
  return c;
}

perception::TreeDetectorConfig HarvestMissionConfig::defaultDetector() {
  perception::TreeDetectorConfig c;
  c.min_cluster_points = 150;        // five VLP-16 revolutions on one stem at 5-7 m
  c.keep_unfitted_clusters = false;  // only stem-confirmed trunks are grasp targets
  c.stem_min_slices = 4;
  // Farther than this from the map position: not our tree. The map position is a stand
  // detection (a few cm) seen through the localization; 1.5 m took a neighbour 1.47 m away
  // for a tree hidden from the LiDARs (measured) and sent the arm to the wrong trunk.
  c.max_target_distance_m = 0.75;
  return c;
}

void HarvestMissionConfig::visitFields(FieldVisitor& v) {
  v.field("tree_file", tree_file);
  v.field("order", order);
  v.field("log_path", log_path);
  v.field("resume_log", resume_log);
  v.nested("planner", planner);
  v.nested("reach_occupancy", reach_occupancy);
  v.nested("mission_planner", mission_planner);
  v.nested("follower", follower);
  v.nested("scan", scan);
  v.nested("local_map", local_map);
  v.nested("detector", detector);
  v.field("use_known_diameter", use_known_diameter);
  v.nested("known_diameter_stem", known_diameter_stem);
  v.nested("grab", grab);
  v.nested("arm_planner", arm_planner);
  v.nested("arm_controller", arm_controller);
}

void HarvestMissionConfig::validate() const {
  require(order == "operator" || order == "optimized",
          "HarvestMissionConfig.order must be 'operator' or 'optimized' (got '" + order + "')");
  planner.validate();
  reach_occupancy.validate();
  mission_planner.validate();
  follower.validate();
  scan.validate();
  local_map.validate();
  detector.validate();
  known_diameter_stem.validate();
  grab.validate();
  arm_planner.validate();
  arm_controller.validate();
}

const std::string& defaultGrabSequenceYaml() {
  static const std::string text =
#include "grab_sequence_yaml.inc"
      ;
  return text;
}

const char* toString(TreeStatus status) {
  switch (status) {
    case TreeStatus::Pending: return "pending";
    case TreeStatus::Grabbed: return "grabbed";
    case TreeStatus::GrabbedBlind: return "grabbed_blind";
    case TreeStatus::Skipped: return "skipped";
  }
  return "?";
}

const char* toString(MissionStatus status) {
  switch (status) {
    case MissionStatus::Idle: return "idle";
    case MissionStatus::Running: return "running";
    case MissionStatus::Finished: return "finished";
    case MissionStatus::Stopped: return "stopped";
    case MissionStatus::Failed: return "failed";
  }
  return "?";
}

// ---- implementation -----------------------------------------------------------------

namespace {

constexpr const char* kTaskTypes[] = {"next_tree",   "plan_approach", "follow_path", "retract_arm",
                                      "scan_tree",   "detect_tree",   "blind_target", "grab_tree",
                                      "release_tree", "tree_done",    "skip_tree"};

machine::MachineCommand holdCommand() {
  // Standing still: zero speed and rates, legs held, gripper held, autonomous.
  machine::MachineCommand c;
  c.mode_request = machine::MachineMode::Autonomous;
  return c;
}

}  // namespace

class MissionTask;

struct HarvestMission::Impl {
  machine::Machine& machine;
  machine::HeapKinematics kin;
  machine::MachineModel model;
  HarvestMissionConfig config;
  std::vector<TargetTree> trees;
  /// The prior map's drive layer (planner.occupancy.layer), which the machine's own
  /// footprint may free (see own_footprint.hpp), and the path planner's checker on it.
  mapping::GridMap drive_map;
  std::unique_ptr<planning::FootprintChecker> checker;
  std::unique_ptr<planning::BasePlanner> planner;
  std::unique_ptr<control::PathFollower> follower;
  std::unique_ptr<ArmMotion> arm;
  std::shared_ptr<const planning::GrabManoeuvreChecker> grab_checker;  // null: no FCL manoeuvre check
  mapping::GridMap elevation;  // the prior map's elevation layer (empty without one): ground under a blind target
  std::vector<PlannedPath> planned_paths;
  std::unique_ptr<BehaviorTree> bt;
  MissionLog log;
  std::vector<EventCallback> subscribers;
  PoseSource pose_source;
  std::map<const TreeNode*, MissionTask*> tasks;  // leaf node -> its task (for event values)
  std::vector<std::shared_ptr<MissionTask>> task_storage;

  std::vector<TreeOutcome> outcomes;
  std::vector<std::size_t> order;
  bool order_ready = false;
  int current = -1;
  std::string last_tree_id;  // the tree tree_done / skip_tree just finished (for their events)
  double tree_start_s = 0.0;
  /// Wall time spent in Machine::latestScan since the mission started (sensor simulation:
  /// subtracted from the computing times).
  double sensor_s = 0.0;
  MissionStatus status = MissionStatus::Idle;
  bool stop_engaged = false;
  bool started = false;
  double start_time_s = 0.0;
  double now_s = 0.0;
  int finished_tasks = 0;  // counts task finishes for stepTask()

  machine::MachineState state;          // state of this cycle (pose from the pose source)
  machine::MachineCommand pending;      // the one command of this cycle

  // Working data of the current tree (what the blackboard would hold; typed here).
  control::TrackingPath path;
  Pose2 approach_pose;
  PointCloud local_map;
  Eigen::Isometry3d map_T_local = Eigen::Isometry3d::Identity();
  bool have_scan = false;
  Eigen::Vector2d grasp_target = Eigen::Vector2d::Zero();
  double grasp_ground_z = 0.0;  // ground at the trunk (map frame)
  double trunk_radius_m = 0.2;
  bool blind = false;
  std::string failure_reason;
  std::string failure_detail;

  Impl(machine::Machine& m, const machine::HeapKinematics& k, const machine::MachineModel& mm,
       const HarvestMissionConfig& c)
      : machine(m), kin(k), model(mm), config(c) {}

  void emit(MissionEvent e) {
    log.record(e);
    for (auto& s : subscribers) s(e);
  }
  MissionEvent event(const std::string& task, const std::string& what, const std::string& detail = {}) const {
    MissionEvent e;
    e.time_s = now_s;
    e.tree = current >= 0 ? trees[static_cast<std::size_t>(current)].id : std::string();
    e.task = task;
    e.event = what;
    e.detail = detail;
    return e;
  }
  /// Half the tree list's DBH of the current tree, or a typical 0.2 m trunk radius when unknown.
  double treeDbhRadius() const {
    const double d = current >= 0 ? trees[static_cast<std::size_t>(current)].dbh_m : std::nan("");
    return std::isfinite(d) ? 0.5 * d : 0.2;
  }
  /// Ground height (map) at `p`: the prior map's elevation, else the base's height.
  double groundAt(const Eigen::Vector2d& p) const {
    if (elevation.has("elevation") && elevation.isInside(p)) {
      const float z = elevation.atPosition("elevation", p);
      if (std::isfinite(z)) return static_cast<double>(z);
    }
    return state.base_pose.translation.z();
  }
  TreeOutcome* tree() { return current >= 0 ? &outcomes[static_cast<std::size_t>(current)] : nullptr; }
  Pose2 basePose() const { return state.base_pose.toPose2(); }
  void fail(const std::string& reason, const std::string& detail) {
    failure_reason = reason;
    failure_detail = detail;
    if (TreeOutcome* t = tree()) t->detail = detail;
  }
  void resetTreeData() {
    path = control::TrackingPath{};
    have_scan = false;
    local_map = PointCloud{};
    blind = false;
    failure_reason.clear();
    failure_detail.clear();
  }
  void finishTree(TreeStatus st, const std::string& reason) {
    TreeOutcome* t = tree();
    if (t == nullptr) return;
    t->status = st;
    t->reason = reason;
    t->machine_time_s = now_s - tree_start_s;
    MissionEvent e = event("tree", st == TreeStatus::Skipped ? kEventTreeSkipped : kEventTreeGrabbed,
                           st == TreeStatus::Skipped ? reason + (t->detail.empty() ? "" : ": " + t->detail)
                                                     : std::string(toString(st)));
    e.duration_s = t->machine_time_s;
    e.values["machine_time_s"] = t->machine_time_s;
    e.values["compute_time_s"] = t->compute_time_s;
    e.values["machine_step_time_s"] = t->machine_step_time_s;
    e.values["sensor_time_s"] = t->sensor_time_s;
    e.values["plan_attempts"] = t->plan_attempts;
    e.values["drive_attempts"] = t->drive_attempts;
    e.values["arm_attempts"] = t->arm_attempts;
    if (std::isfinite(t->grasp_error_m)) e.values["grasp_error_m"] = t->grasp_error_m;
    if (std::isfinite(t->grasp_target_m.x())) {
      e.values["grasp_x_m"] = t->grasp_target_m.x();
      e.values["grasp_y_m"] = t->grasp_target_m.y();
    }
    emit(e);
    last_tree_id = t->tree_id;
    current = -1;
    resetTreeData();
  }

  void buildTree();
  void computeOrder();
  void observe(const TreeNode& node, NodeStatus from, NodeStatus to, double t);
  void applyResume(const std::string& log_file);
};

// ---- tasks --------------------------------------------------------------------------

/// A mission task: a subsystem request in the paper's handshake. In-process subsystems
/// acknowledge at once; work happens one control cycle per poll, or all at once inside one
/// poll for computations (planning, detection) while the machine stands.
class MissionTask : public AsyncTask {
 public:
  MissionTask(HarvestMission::Impl& m, std::string type) : m_(m), type_(std::move(type)) {}
  void request(TickContext& ctx) override {
    reason_.clear();
    values_.clear();
    compute_s_ = 0.0;
    sensor_s_ = 0.0;
    start_s_ = ctx.now_s;
    running_ = true;
    tree_id_ = m_.current >= 0 ? m_.trees[static_cast<std::size_t>(m_.current)].id : std::string();
    m_.emit(m_.event(type_, "started"));
    onRequest(ctx);
  }
  TaskState poll(TickContext& ctx) override {
    Stopwatch sw;
    const double sensor0 = m_.sensor_s;
    const TaskState s = onPoll(ctx);
    const double sensor = m_.sensor_s - sensor0;
    compute_s_ += sw.elapsedSeconds() - sensor;
    sensor_s_ += sensor;
    if (s == TaskState::Succeeded || s == TaskState::Failed) finished(ctx.now_s, s == TaskState::Succeeded ? "succeeded" : "failed", reason_);
    return s;
  }
  void cancel(TickContext& ctx) override { onCancel(ctx); }
  /// Logs the end of the task once (success, failure, or a halt / timeout seen by the tree).
  void finished(double now_s, const std::string& what, const std::string& detail) {
    if (!running_) return;
    running_ = false;
    MissionEvent e = m_.event(type_, what, detail);
    if (e.tree.empty()) e.tree = tree_id_;  // tree_done / skip_tree just closed the tree
    e.time_s = now_s;
    e.duration_s = now_s - start_s_;
    e.values = values_;
    e.values["compute_s"] = compute_s_;
    if (sensor_s_ > 0.0) e.values["sensor_s"] = sensor_s_;
    m_.emit(e);
    ++m_.finished_tasks;
  }
  bool running() const { return running_; }
  std::string failureReason() const override { return reason_; }
  const std::map<std::string, double>& values() const { return values_; }
  double computeS() const { return compute_s_; }
  const std::string& type() const { return type_; }

 protected:
  virtual void onRequest(TickContext&) {}
  virtual TaskState onPoll(TickContext& ctx) = 0;
  virtual void onCancel(TickContext&) { m_.pending = holdCommand(); }
  TaskState failed(const std::string& code, const std::string& detail) {
    reason_ = code + ": " + detail;
    m_.fail(code, detail);
    return TaskState::Failed;
  }

  HarvestMission::Impl& m_;
  std::string type_;
  std::string reason_;
  std::map<std::string, double> values_;
  double compute_s_ = 0.0;
  double sensor_s_ = 0.0;  ///< wall time in Machine::latestScan (excluded from compute_s_)
  double start_s_ = 0.0;
  bool running_ = false;
  std::string tree_id_;
};

namespace {

class NextTreeTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  TaskState onPoll(TickContext&) override {
    if (!m_.order_ready) m_.computeOrder();
    for (std::size_t idx : m_.order) {
      if (m_.outcomes[idx].done()) continue;
      m_.current = static_cast<int>(idx);
      m_.tree_start_s = m_.now_s;
      m_.resetTreeData();
      TreeOutcome& t = m_.outcomes[idx];
      // A tree taken again after an operator stop keeps its counters but restarts its clock.
      t.detail.clear();
      values_["x_m"] = t.position_m.x();
      values_["y_m"] = t.position_m.y();
      m_.emit(m_.event("tree", "tree_started"));
      return TaskState::Succeeded;
    }
    reason_ = "no tree left";
    return TaskState::Failed;
  }
};

class PlanApproachTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  TaskState onPoll(TickContext&) override {
    TreeOutcome* t = m_.tree();
    if (t == nullptr) return failed("no_plan", "no current tree");
    ++t->plan_attempts;
    planning::PlanResult plan = m_.planner->plan(*m_.checker, m_.basePose(), t->position_m);
    if (plan.status == planning::PlanStatus::InvalidStart) {
      // The machine stands where the map says obstacle (pushed there by something the map
      // does not hold, or under an inflated trunk margin): its own footprint is free space.
      const std::string& layer = m_.config.planner.occupancy.layer;
      const std::int64_t cleared = clearOwnFootprint(
          m_.drive_map, layer, m_.planner->pathFootprint().polygon.transformed(m_.basePose()));
      if (cleared > 0) {
        m_.checker = std::make_unique<planning::FootprintChecker>(m_.drive_map, m_.config.planner.occupancy);
        MissionEvent ce = m_.event(type_, "start_cleared",
                                   std::to_string(cleared) + " map cells under the machine's footprint set free");
        ce.values["cells"] = static_cast<double>(cleared);
        m_.emit(ce);
        values_["start_cells_cleared"] = static_cast<double>(cleared);
        plan = m_.planner->plan(*m_.checker, m_.basePose(), t->position_m);
      }
    }
    values_["t_total_s"] = plan.t_total_s;
    values_["approach_candidates"] = static_cast<double>(plan.approach.poses.size());
    if (!plan.success()) {
      return failed("no_plan", std::string(planning::toString(plan.status)) +
                                   (plan.message.empty() ? "" : " (" + plan.message + ")"));
    }
    m_.path = control::trackingPathFromPlan(plan);
    m_.approach_pose = plan.approach_pose;
    values_["d_final_m"] = plan.d_final_m;
    values_["cusps"] = m_.path.cuspCount();
    PlannedPath rec;
    rec.tree_id = t->tree_id;
    rec.attempt = t->plan_attempts;
    rec.time_s = m_.now_s;
    rec.start = m_.basePose();
    rec.approach_pose = plan.approach_pose;
    rec.path = m_.path;
    m_.planned_paths.push_back(rec);
    // The path in the log too (so a report can draw it from the log alone): "x y d;..." with
    // d = +1 forward / -1 backward, thinned to about 0.25 m.
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os.precision(2);
    double length = 0.0;
    Eigen::Vector2d kept = Eigen::Vector2d::Zero();
    for (const auto& seg : m_.path.segments) {
      const int dir = seg.direction == control::DriveDirection::Backward ? -1 : 1;
      for (std::size_t i = 0; i < seg.poses.size(); ++i) {
        const Eigen::Vector2d q = seg.poses[i].translation();
        if (i > 0) length += (q - seg.poses[i - 1].translation()).norm();
        if (i == 0 || i + 1 == seg.poses.size() || (q - kept).norm() >= 0.25) {
          os << q.x() << ' ' << q.y() << ' ' << dir << ';';
          kept = q;
        }
      }
    }
    MissionEvent pe = m_.event(type_, "path_planned", os.str());
    pe.values["attempt"] = t->plan_attempts;
    pe.values["length_m"] = length;
    pe.values["cusps"] = m_.path.cuspCount();
    pe.values["approach_x_m"] = plan.approach_pose.x;
    pe.values["approach_y_m"] = plan.approach_pose.y;
    pe.values["approach_yaw_rad"] = plan.approach_pose.yaw_rad;
    m_.emit(pe);
    return TaskState::Succeeded;
  }
};

class FollowPathTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  void onRequest(TickContext&) override {
    started_ = false;
    max_error_m_ = 0.0;
  }
  TaskState onPoll(TickContext& ctx) override {
    TreeOutcome* t = m_.tree();
    if (t == nullptr || m_.path.segments.empty()) return failed("tracking_failed", "no planned path");
    if (!started_) {
      ++t->drive_attempts;
      m_.follower->pursuit().setPath(m_.path);
      start_s_ = ctx.now_s;
      started_ = true;
    }
    if (m_.state.mode != machine::MachineMode::Autonomous) {
      m_.pending = holdCommand();
      return failed("machine_fault", "machine left autonomous mode while driving");
    }
    const machine::MachineCommand cmd = m_.follower->step(m_.state);
    const control::TrackingStatus st = m_.follower->pursuit().status();
    const double err = control::distanceToPath(m_.path, m_.basePose().translation());
    max_error_m_ = std::max(max_error_m_, err);
    values_["max_error_m"] = max_error_m_;
    values_["final_error_m"] = (m_.basePose().translation() - m_.approach_pose.translation()).norm();
    if (st == control::TrackingStatus::GoalReached) {
      m_.pending = holdCommand();
      return TaskState::Succeeded;
    }
    if (control::trackingFailed(st)) {
      m_.pending = holdCommand();
      std::ostringstream os;
      os << control::trackingStatusName(st) << " at " << m_.basePose().x << ", " << m_.basePose().y << " (error "
         << err << " m)";
      return failed("tracking_failed", os.str());
    }
    m_.pending = cmd;
    return TaskState::Acknowledged;
  }

 private:
  bool started_ = false;
  double start_s_ = 0.0;
  double max_error_m_ = 0.0;
};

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
      targets_.clear();
      for (int k = 0; k < sc.stations; ++k) {
        const double f = sc.stations == 1 ? 0.0 : -1.0 + 2.0 * k / (sc.stations - 1.0);
        targets_.push_back(bearing + f * sc.sweep_half_angle_rad + k * sc.interleave_rad);
      }
      have_targets_ = true;
      phase_start_s_ = ctx.now_s;
    }
    machine::MachineCommand cmd = holdCommand();
    const double target = targets_[static_cast<std::size_t>(station_)];
    const double err = wrapAngle(target - m_.state.cabin_yaw_rad);
    if (ctx.now_s - phase_start_s_ > sc.max_station_s) {
      m_.pending = cmd;
      return failed("scan_failed", "cabin did not reach scan station " + std::to_string(station_) + " within " +
                                       std::to_string(sc.max_station_s) + " s");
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
        const bool have = m_.machine.latestScan(sensors_[i], last_stamp_[i], scan);
        m_.sensor_s += scan_sw.elapsedSeconds();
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
  std::vector<double> targets_;
  bool have_targets_ = false;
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
      const perception::KnownDiameterStemFit kd = perception::fitStemWithKnownDiameter(
          m_.local_map.xyz(), expected - origin_xy, -origin_xy, prior_dbh, m_.config.known_diameter_stem);
      values_["known_diameter_inliers"] = kd.inliers;
      if (kd.ok) {
        const Eigen::Vector2d axis = kd.centreAt(m_.config.arm_planner.grasp_height_m) + origin_xy;
        setTarget(*t, axis, kd.ground_z_m + m_.local_map.origin().z(), 0.5 * prior_dbh);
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
    // Grasp at the stem axis: the breast-height centre of a fitted stem (lean included),
    // else the axis at the ground.
    const bool fitted = std::isfinite(target->dbh_m);
    const Eigen::Vector2d local_xy = fitted ? target->breast_height_xy : target->position.head<2>();
    setTarget(*t, local_xy, target->position.z(), fitted ? 0.5 * target->dbh_m : m_.treeDbhRadius());
    if (fitted) values_["dbh_m"] = target->dbh_m;
    return TaskState::Succeeded;
  }

 private:
  // The grasp target from a point of the stem axis in the local map (x-y, ground z).
  void setTarget(TreeOutcome& t, const Eigen::Vector2d& local_xy, double local_ground_z, double trunk_radius_m) {
    const Eigen::Vector3d map_xyz = m_.map_T_local * Eigen::Vector3d(local_xy.x(), local_xy.y(), local_ground_z);
    m_.grasp_target = map_xyz.head<2>();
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
    m_.grasp_ground_z = m_.groundAt(t->position_m);
    m_.trunk_radius_m = m_.treeDbhRadius();
    m_.blind = true;
    t->detected = false;
    t->grasp_target_m = m_.grasp_target;
    return TaskState::Succeeded;
  }
};

/// Arm motions: the grab planned by planning::ArmPlanner and tracked by
/// control::ArmController (through ArmMotion), the retract, and the open-loop release.
class ArmTask final : public MissionTask {
 public:
  enum class Kind { Retract, Grab, Release };
  ArmTask(HarvestMission::Impl& m, std::string type, Kind kind) : MissionTask(m, std::move(type)), kind_(kind) {}
  void onRequest(TickContext&) override { started_ = false; }
  TaskState onPoll(TickContext& ctx) override {
    TreeOutcome* t = m_.tree();
    if (!started_) {
      started_ = true;
      std::string why;
      bool ok = true;
      if (kind_ == Kind::Retract) ok = m_.arm->startRetract(m_.state, why);
      if (kind_ == Kind::Release) {
        // Without a release the gripper stays closed (held) through the retract.
        m_.arm->startGripper(m_.state, machine::GripperCommand::Open,
                             m_.config.grab.release_after_grab ? m_.config.grab.gripper_open_s : 0.0);
      }
      if (kind_ == Kind::Grab) {
        if (t == nullptr) return failed("arm_failed", "no current tree");
        ++t->arm_attempts;
        // The grasp point on the trunk axis at the planner's grasp height above the ground
        // there, in the (possibly rolled / pitched) base frame; handed to the planner as
        // the trunk base straight below it in base coordinates, so the gripper meets the
        // vertical map axis exactly at that height.
        const double h = m_.config.arm_planner.grasp_height_m;
        const Eigen::Vector3d grasp_map(m_.grasp_target.x(), m_.grasp_target.y(), m_.grasp_ground_z + h);
        const Eigen::Vector3d trunk_base = m_.state.base_pose.inverse().transform(grasp_map) - Eigen::Vector3d(0.0, 0.0, h);
        planning::ArmPlanObstacles obstacles;
        obstacles.checker = m_.grab_checker.get();
        obstacles.base_in_map = m_.basePose();
        Stopwatch sw;
        ok = m_.arm->startGrab(m_.state, trunk_base, m_.trunk_radius_m, obstacles, why);
        values_["plan_s"] = sw.elapsedSeconds();
        if (ok) {
          const planning::ArmPlanResult& p = m_.arm->lastPlan();
          values_["trajectory_s"] = p.trajectory.duration();
          values_["grasp_height_m"] = p.grasp_height_m;
          values_["grasp_offset_m"] = p.grasp_offset_m;
          values_["reach_m"] = trunk_base.head<2>().norm();
        }
      }
      if (!ok) {
        m_.pending = holdCommand();
        return failed("arm_failed", why);
      }
    }
    machine::MachineCommand cmd = holdCommand();
    std::string why;
    const ArmMotion::Progress p = m_.arm->step(m_.state, cmd, m_.machine.controlPeriodS(), why);
    m_.pending = cmd;
    const control::ArmControlStep& st = m_.arm->lastStep();
    values_["max_tracking_error_m"] = std::max(values_["max_tracking_error_m"], st.position_error_m);
    if (p == ArmMotion::Progress::Failed) {
      m_.pending = holdCommand();
      return failed("arm_failed", why);
    }
    if (p == ArmMotion::Progress::Done) {
      m_.pending = holdCommand();
      if (kind_ == Kind::Grab) {
        // The gripper stays closed: the hold command does not move it.
        m_.pending.gripper = machine::GripperCommand::Close;
        if (t != nullptr) {
          const Pose3 gripper_map = m_.state.base_pose * m_.arm->gripperInBase(m_.state);
          t->gripper_at_grasp = gripper_map.toPose2();
          t->gripper_at_grasp_m = gripper_map.translation;
          t->grasp_error_m = (gripper_map.translation.head<2>() - m_.grasp_target).norm();
          values_["grasp_error_m"] = t->grasp_error_m;
          values_["goal_error_m"] = st.goal_position_error_m;
          values_["gripper_x_m"] = gripper_map.translation.x();
          values_["gripper_y_m"] = gripper_map.translation.y();
          values_["gripper_z_m"] = gripper_map.translation.z();
        }
      }
      return TaskState::Succeeded;
    }
    (void)ctx;
    return TaskState::Acknowledged;
  }
  void onCancel(TickContext&) override {
    m_.arm->cancel();
    m_.pending = holdCommand();
  }

 private:
  Kind kind_;
  bool started_ = false;
};

class TreeDoneTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  TaskState onPoll(TickContext&) override {
    m_.finishTree(m_.blind ? TreeStatus::GrabbedBlind : TreeStatus::Grabbed, "");
    return TaskState::Succeeded;
  }
};

class SkipTreeTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  TaskState onPoll(TickContext&) override {
    if (m_.tree() == nullptr) return TaskState::Succeeded;
    m_.finishTree(TreeStatus::Skipped, m_.failure_reason.empty() ? "failed" : m_.failure_reason);
    return TaskState::Succeeded;
  }
};

}  // namespace

// ---- mission ------------------------------------------------------------------------

void HarvestMission::Impl::buildTree() {
  NodeFactory factory;
  for (const char* type : kTaskTypes) {
    const std::string t = type;
    factory.registerLeaf(t, [this, t](const std::string& name, const NodeParams& params) -> std::unique_ptr<TreeNode> {
      for (const auto& kv : params) {
        if (kv.first != "timeout_s") {
          throw InvalidArgument("mission task '" + name + "' (" + t + "): unknown parameter '" + kv.first +
                                "' (tasks take timeout_s)");
        }
      }
      std::shared_ptr<MissionTask> task;
      if (t == "next_tree") task = std::make_shared<NextTreeTask>(*this, t);
      if (t == "plan_approach") task = std::make_shared<PlanApproachTask>(*this, t);
      if (t == "follow_path") task = std::make_shared<FollowPathTask>(*this, t);
      if (t == "scan_tree") task = std::make_shared<ScanTreeTask>(*this, t);
      if (t == "detect_tree") task = std::make_shared<DetectTreeTask>(*this, t);
      if (t == "blind_target") task = std::make_shared<BlindTargetTask>(*this, t);
      if (t == "retract_arm") task = std::make_shared<ArmTask>(*this, t, ArmTask::Kind::Retract);
      if (t == "grab_tree") task = std::make_shared<ArmTask>(*this, t, ArmTask::Kind::Grab);
      if (t == "release_tree") task = std::make_shared<ArmTask>(*this, t, ArmTask::Kind::Release);
      if (t == "tree_done") task = std::make_shared<TreeDoneTask>(*this, t);
      if (t == "skip_tree") task = std::make_shared<SkipTreeTask>(*this, t);
      AsyncActionConfig ac;
      ac.task_timeout_s = paramDouble(params, "timeout_s", 0.0, name);
      if (ac.task_timeout_s < 0.0) throw InvalidArgument("mission task '" + name + "': timeout_s must be >= 0");
      auto node = std::make_unique<AsyncAction>(name, task, ac);
      tasks[node.get()] = task.get();
      task_storage.push_back(task);
      return node;
    });
  }
  std::unique_ptr<TreeNode> root = config.tree_file.empty()
                                       ? factory.buildFromYaml(defaultGrabSequenceYaml(), "<default grab_sequence.yaml>")
                                       : factory.buildFromFile(config.tree_file);
  bt = std::make_unique<BehaviorTree>(std::move(root));
  bt->setObserver([this](const TreeNode& n, NodeStatus from, NodeStatus to, double t) { observe(n, from, to, t); });
}

void HarvestMission::Impl::observe(const TreeNode& node, NodeStatus from, NodeStatus to, double t) {
  // Tasks log their own start and end; the tree only tells of the ends a task does not see:
  // a halt (operator stop, a reactive parent) and the action's own timeout.
  auto it = tasks.find(&node);
  if (it == tasks.end() || from != NodeStatus::Running || !it->second->running()) return;
  MissionTask& task = *it->second;
  if (to == NodeStatus::Idle) {
    task.finished(t, "halted", "halted by the behavior tree");
  } else if (to == NodeStatus::Failure) {
    const auto* action = dynamic_cast<const AsyncAction*>(&node);
    const std::string why = action != nullptr ? action->lastFailure() : std::string("failed");
    const std::string code = task.type() == "follow_path"     ? "tracking_failed"
                             : task.type() == "plan_approach" ? "no_plan"
                             : task.type() == "scan_tree"     ? "scan_failed"
                             : (task.type() == "grab_tree" || task.type() == "retract_arm" || task.type() == "release_tree")
                                 ? "arm_failed"
                                 : task.type();
    fail(code, why);
    task.finished(t, "failed", code + ": " + why);
  }
}

void HarvestMission::Impl::computeOrder() {
  order.clear();
  std::vector<std::size_t> unfinished;
  for (std::size_t i = 0; i < trees.size(); ++i)
    if (!outcomes[i].done()) unfinished.push_back(i);
  if (config.order == "optimized" && unfinished.size() > 1) {
    planning::MissionPlannerConfig mc = config.mission_planner;
    mc.planner = config.planner;
    planning::MissionPlanner mp(model, mc);
    // The same approach-pose tests as the drive (arm layer for the slab, FCL grab check).
    mp.approachPoseGenerator() = planner->approachPoseGenerator();
    std::vector<Eigen::Vector2d> pos;
    for (std::size_t i : unfinished) pos.push_back(trees[i].position_m);
    const planning::MissionPlan plan = mp.plan(*checker, basePose(), pos);
    for (std::size_t k : plan.order) order.push_back(unfinished[k]);
    // Trees the mission planner found unreachable come last (the grab sequence will try
    // them and skip them with its own reason), so every tree gets an outcome.
    for (const auto& s : plan.skipped) order.push_back(unfinished[s.index]);
    MissionEvent e = event("mission_planner", "order", plan.method);
    e.values["estimated_length_m"] = plan.estimated_length_m;
    e.values["time_s"] = plan.time_s;
    e.values["unreachable"] = static_cast<double>(plan.skipped.size());
    emit(e);
  } else {
    order = unfinished;
  }
  order_ready = true;
}

void HarvestMission::Impl::applyResume(const std::string& log_file) {
  const std::vector<MissionEvent> events = MissionLog::read(log_file);
  for (const MissionEvent& e : events) {
    if (e.event != kEventTreeGrabbed && e.event != kEventTreeSkipped) continue;
    for (std::size_t i = 0; i < trees.size(); ++i) {
      if (trees[i].id != e.tree) continue;
      TreeOutcome& t = outcomes[i];
      if (e.event == kEventTreeGrabbed) {
        t.status = e.detail == toString(TreeStatus::GrabbedBlind) ? TreeStatus::GrabbedBlind : TreeStatus::Grabbed;
        t.reason.clear();
      } else {
        t.status = TreeStatus::Skipped;
        t.reason = e.detail.substr(0, e.detail.find(':'));
      }
      t.detail = "finished in " + log_file;
      auto v = [&](const char* k) {
        auto it = e.values.find(k);
        return it == e.values.end() ? std::numeric_limits<double>::quiet_NaN() : it->second;
      };
      t.machine_time_s = e.duration_s;
      if (std::isfinite(v("compute_time_s"))) t.compute_time_s = v("compute_time_s");
      if (std::isfinite(v("machine_step_time_s"))) t.machine_step_time_s = v("machine_step_time_s");
      if (std::isfinite(v("sensor_time_s"))) t.sensor_time_s = v("sensor_time_s");
      t.grasp_error_m = v("grasp_error_m");
    }
  }
}

HarvestMission::HarvestMission(machine::Machine& machine, const machine::HeapKinematics& kinematics,
                               const machine::MachineModel& model, const mapping::GridMap& prior_map,
                               std::vector<TargetTree> trees, const HarvestMissionConfig& config)
    : impl_(std::make_unique<Impl>(machine, kinematics, model, config)) {
  Impl& m = *impl_;
  config.validate();
  require(!trees.empty(), "HarvestMission: the tree list is empty");
  for (std::size_t i = 0; i < trees.size(); ++i) {
    require(std::isfinite(trees[i].position_m.x()) && std::isfinite(trees[i].position_m.y()),
            "HarvestMission: tree '" + trees[i].id + "' has a non-finite position");
    require(!trees[i].id.empty(), "HarvestMission: tree " + std::to_string(i) + " has no id");
    for (std::size_t j = 0; j < i; ++j)
      require(trees[j].id != trees[i].id, "HarvestMission: duplicate tree id '" + trees[i].id + "'");
  }
  require(prior_map.has(config.planner.occupancy.layer),
          "HarvestMission: the prior map has no layer '" + config.planner.occupancy.layer +
              "' (planner.occupancy.layer)");
  m.trees = std::move(trees);
  for (const auto& t : m.trees) {
    TreeOutcome o;
    o.tree_id = t.id;
    o.position_m = t.position_m;
    m.outcomes.push_back(o);
  }
  m.drive_map = prior_map.emptyLike();
  m.drive_map.add(config.planner.occupancy.layer, prior_map.get(config.planner.occupancy.layer));
  m.checker = std::make_unique<planning::FootprintChecker>(m.drive_map, config.planner.occupancy);
  m.planner = std::make_unique<planning::BasePlanner>(model, config.planner);
  m.follower = std::make_unique<control::PathFollower>(kinematics, config.follower);
  if (prior_map.has(config.reach_occupancy.layer)) {
    m.planner->approachPoseGenerator().setReachabilityChecker(
        std::make_shared<const planning::FootprintChecker>(prior_map, config.reach_occupancy));
  }
  m.arm = std::make_unique<ArmMotion>(kinematics, config.arm_planner, config.arm_controller);
  if (prior_map.has("elevation")) {
    m.elevation = prior_map.emptyLike();
    m.elevation.add("elevation", prior_map.get("elevation"));
  }
  if (config.grab.check_manoeuvre && prior_map.has(config.grab.stem_layer)) {
    // Trunks of the prior map for the FCL check of the grab manoeuvre: when choosing the
    // approach pose (so a pose whose cabin turn or arm hits a neighbour is never driven to)
    // and when planning the arm. The terrain is left to the 2D slab test.
    std::vector<planning::Trunk> trunks = trunksFromStemLayer(prior_map, config.grab.stem_layer);
    m.grab_checker = std::make_shared<const planning::GrabManoeuvreChecker>(model, std::move(trunks));
    m.planner->approachPoseGenerator().setGrabChecker(m.grab_checker);
  }
  m.pose_source = [](const machine::MachineState& s) { return s.base_pose; };
  m.buildTree();
  if (!config.resume_log.empty()) m.applyResume(config.resume_log);
  if (!config.log_path.empty()) m.log = MissionLog(config.log_path);
}

HarvestMission::~HarvestMission() = default;

MissionStatus HarvestMission::tick() {
  Impl& m = *impl_;
  if (m.status == MissionStatus::Finished || m.status == MissionStatus::Failed) return m.status;
  if (m.stop_engaged) {
    // Stopped: keep the machine still; nothing is ticked.
    m.machine.command(machine::MachineCommand::safeStop());
    m.machine.advance();
    return m.status;
  }
  // The machine's step (physics / bus, estimator) is timed apart from the mission's own
  // computing: the target (<= 1 s per tree) excludes the physics.
  Stopwatch machine_sw;
  m.state = m.machine.state();
  double machine_wall_s = machine_sw.elapsedSeconds();
  m.state.base_pose = m.pose_source(m.state);
  m.now_s = m.state.time_s;
  if (!m.started) {
    m.started = true;
    m.start_time_s = m.now_s;
    m.status = MissionStatus::Running;
    std::size_t done = 0;
    for (const auto& o : m.outcomes) done += o.done() ? 1u : 0u;
    MissionEvent e = m.event("mission", "started", m.config.resume_log.empty() ? "" : "resumed from " + m.config.resume_log);
    e.values["trees"] = static_cast<double>(m.trees.size());
    e.values["trees_done_before"] = static_cast<double>(done);
    m.emit(e);
  }
  if ((m.state.faults & machine::kFaultOperatorStop) != 0u) {
    // Someone else pressed the operator stop (e.g. on the CAN machine's remote).
    operatorStop(true);
    return m.status;
  }
  m.pending = holdCommand();
  // The tree taken during this tick (next_tree) or closed in it (tree_done) gets the tick.
  TreeOutcome* ticked = m.tree();
  const double sensor0 = m.sensor_s;
  Stopwatch sw;
  const NodeStatus r = m.bt->tick(m.now_s);
  const double tick_s = sw.elapsedSeconds();
  const double sensor_tick_s = m.sensor_s - sensor0;
  if (ticked == nullptr) ticked = m.tree();
  if (r == NodeStatus::Success || r == NodeStatus::Failure) {
    m.status = r == NodeStatus::Success ? MissionStatus::Finished : MissionStatus::Failed;
    MissionEvent e = m.event("mission", r == NodeStatus::Success ? "finished" : "failed");
    e.duration_s = m.now_s - m.start_time_s;
    std::size_t grabbed = 0, skipped = 0;
    for (const auto& o : m.outcomes) {
      grabbed += (o.status == TreeStatus::Grabbed || o.status == TreeStatus::GrabbedBlind) ? 1 : 0;
      skipped += o.status == TreeStatus::Skipped ? 1 : 0;
    }
    e.values["grabbed"] = static_cast<double>(grabbed);
    e.values["skipped"] = static_cast<double>(skipped);
    m.emit(e);
    m.pending = holdCommand();
  }
  machine_sw.reset();
  m.machine.command(m.pending);
  const bool advanced = m.machine.advance();
  machine_wall_s += machine_sw.elapsedSeconds();
  if (ticked != nullptr) {
    ticked->compute_time_s += tick_s - sensor_tick_s;
    ticked->sensor_time_s += sensor_tick_s;
    ticked->machine_step_time_s += machine_wall_s;
  }
  if (!advanced) {
    m.bt->halt(m.now_s);
    m.status = MissionStatus::Failed;
    MissionEvent e = m.event("mission", "failed", "machine fault (faults 0x" + [&] {
      std::ostringstream os;
      os << std::hex << m.machine.state().faults;
      return os.str();
    }() + ")");
    m.emit(e);
  }
  return m.status;
}

MissionStatus HarvestMission::stepTask(double max_machine_time_s) {
  Impl& m = *impl_;
  const int before = m.finished_tasks;
  const double t0 = m.machine.state().time_s;
  MissionStatus s = m.status;
  do {
    s = tick();
  } while (s != MissionStatus::Finished && s != MissionStatus::Failed && s != MissionStatus::Stopped &&
           m.finished_tasks == before && m.machine.state().time_s - t0 < max_machine_time_s);
  return s;
}

MissionStatus HarvestMission::run(double max_machine_time_s) {
  Impl& m = *impl_;
  const double t0 = m.machine.state().time_s;
  MissionStatus s = m.status;
  do {
    s = tick();
  } while (s != MissionStatus::Finished && s != MissionStatus::Failed && s != MissionStatus::Stopped &&
           m.machine.state().time_s - t0 < max_machine_time_s);
  return s;
}

void HarvestMission::operatorStop(bool engaged) {
  Impl& m = *impl_;
  if (engaged == m.stop_engaged) return;
  if (engaged) {
    // The machine first: it must stop at once, whatever the tree does next.
    m.machine.operatorStop(true);
    m.stop_engaged = true;
    m.now_s = m.machine.state().time_s;
    if (m.bt) m.bt->halt(m.now_s);
    m.emit(m.event("mission", "operator_stop", "engaged"));
    // The interrupted tree is taken again from step (1) after the release.
    m.current = -1;
    m.resetTreeData();
    if (m.status == MissionStatus::Running || m.status == MissionStatus::Idle) m.status = MissionStatus::Stopped;
  } else {
    m.machine.operatorStop(false);
    // One control cycle to re-arm: the machine leaves SafeStop on an autonomous request, so
    // the first task after the release sees an autonomous machine.
    m.machine.command(holdCommand());
    m.machine.advance();
    m.stop_engaged = false;
    m.now_s = m.machine.state().time_s;
    m.emit(m.event("mission", "operator_stop", "released"));
    if (m.status == MissionStatus::Stopped) m.status = m.started ? MissionStatus::Running : MissionStatus::Idle;
  }
}

bool HarvestMission::operatorStopEngaged() const { return impl_->stop_engaged; }
void HarvestMission::subscribe(EventCallback callback) { impl_->subscribers.push_back(std::move(callback)); }
void HarvestMission::setPoseSource(PoseSource source) {
  require(static_cast<bool>(source), "HarvestMission.setPoseSource: the pose source is empty");
  impl_->pose_source = std::move(source);
}
MissionStatus HarvestMission::status() const { return impl_->status; }
const std::vector<TreeOutcome>& HarvestMission::outcomes() const { return impl_->outcomes; }
const TreeOutcome* HarvestMission::currentTree() const {
  return impl_->current >= 0 ? &impl_->outcomes[static_cast<std::size_t>(impl_->current)] : nullptr;
}
const MissionLog& HarvestMission::log() const { return impl_->log; }
const std::vector<PlannedPath>& HarvestMission::plannedPaths() const { return impl_->planned_paths; }
const BehaviorTree& HarvestMission::behaviorTree() const { return *impl_->bt; }
const PointCloud& HarvestMission::localMap() const { return impl_->local_map; }
Eigen::Isometry3d HarvestMission::localMapPose() const { return impl_->map_T_local; }
std::vector<std::string> HarvestMission::taskTypes() { return {std::begin(kTaskTypes), std::end(kTaskTypes)}; }
const HarvestMissionConfig& HarvestMission::config() const { return impl_->config; }
double HarvestMission::machineTimeS() const { return impl_->started ? impl_->now_s - impl_->start_time_s : 0.0; }

}  // namespace sylva::mission
