// Steps 2 and 3 of the grab sequence: plan the approach pose and the path (the mission's
// HarvestPlanner, which drives a start inside a trunk's margin out of it first; a start it
// still refuses has the machine's own footprint freed once), and follow the path with the
// pure-pursuit follower; and the re-approach after a scan blocked where the base stopped
// (another approach pose, the blocked stands left out).
#include "mission_task.hpp"

#include <algorithm>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "sylva/control/planned_path.hpp"

namespace sylva::mission {
namespace {

bool startsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

/// Where the base stood (map frame) when the scan of `tree_id` was blocked at every station:
/// the stands of scan_tree's scan_blocked failures in this run's log, in the order met (a
/// mission resumed from a log does not know the stands blocked before the restart).
std::vector<Eigen::Vector2d> blockedScanStands(const HarvestMission::Impl& m, const std::string& tree_id) {
  std::vector<Eigen::Vector2d> out;
  for (const MissionEvent& e : m.log.events()) {
    if (e.tree != tree_id || e.task != "scan_tree" || e.event != "failed" || !startsWith(e.detail, kScanBlocked))
      continue;
    const auto x = e.values.find("base_x_m"), y = e.values.find("base_y_m");
    if (x != e.values.end() && y != e.values.end()) out.emplace_back(x->second, y->second);
  }
  return out;
}

class PlanApproachTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  TaskState onPoll(TickContext&) override {
    TreeOutcome* t = m_.tree();
    if (t == nullptr) return failed("no_plan", "no current tree");
    ++t->plan_attempts;
    // A stand the scan was blocked at is not driven to again: the candidates the follower may
    // stop there for (within its goal tolerance of it) are left out.
    blocked_ = blockedScanStands(m_, t->tree_id);
    if (!blocked_.empty()) values_["stands_excluded"] = static_cast<double>(blocked_.size());
    planning::PlanResult plan = planFrom(*t);
    if (plan.status == planning::PlanStatus::InvalidStart) {
      // The machine stands where the map says obstacle and the planner's escape found no way
      // out: its footprint touches the contact layer (HarvestPlanner::contactChecker: the
      // machine was pushed against what the map holds as a real obstacle, a trunk it met or
      // a map wrong there), or no drive leaves the margin. Its own footprint is free space
      // wherever it stands, so those cells are freed as the last resort; what lies beyond
      // the footprint stays an obstacle.
      const std::int64_t cleared = m_.planning->clearFootprint(
          m_.planning->basePlanner().pathFootprint().polygon.transformed(m_.basePose()));
      if (cleared > 0) {
        MissionEvent ce = m_.event(type_, "start_cleared",
                                   std::to_string(cleared) + " map cells under the machine's footprint set free");
        ce.values["cells"] = static_cast<double>(cleared);
        m_.emit(ce);
        values_["start_cells_cleared"] = static_cast<double>(cleared);
        plan = planFrom(*t);
      }
    }
    if (plan.success() && plan.start_escape_m > 0.0) {
      // The machine stopped inside a trunk's drive margin: the path begins with the drive out.
      std::ostringstream es;
      es.setf(std::ios::fixed);
      es.precision(2);
      es << "the path begins with a " << plan.start_escape_m
         << " m drive out of the drive layer's margin the machine stands in";
      MissionEvent ee = m_.event(type_, "start_escape", es.str());
      ee.values["length_m"] = plan.start_escape_m;
      m_.emit(ee);
      values_["start_escape_m"] = plan.start_escape_m;
    }
    values_["t_total_s"] = plan.t_total_s;
    values_["t_plan_cpu_s"] = plan.t_plan_cpu_s;
    values_["candidate_sets"] = plan.attempts;
    values_["approach_candidates"] = static_cast<double>(plan.approach.poses.size());
    values_["approach_excluded"] = static_cast<double>(plan.approach.removed_excluded);
    // The drive's body test: stretches of found paths mended, searches run again.
    values_["body_repairs"] = plan.body_repairs;
    values_["body_searches"] = plan.body_searches;
    if (!plan.success()) {
      const std::string why =
          std::string(planning::toString(plan.status)) + (plan.message.empty() ? "" : " (" + plan.message + ")");
      // The tree was reachable; what ends it is the blocked scan, not the planning problem.
      if (!blocked_.empty())
        return failed(kScanBlocked, "no other approach pose than those by the " + std::to_string(blocked_.size()) +
                                        " stand(s) the scan was blocked at: " + why);
      return failed("no_plan", why);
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
    rec.candidates_yaw_rad = plan.candidates_yaw_rad;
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
    pe.values["start_yaw_rad"] = rec.start.yaw_rad;
    // The reference heading of later plans (planFrom): a resumed mission reads it back.
    pe.values["candidates_yaw_rad"] = plan.candidates_yaw_rad;
    m_.emit(pe);
    return TaskState::Succeeded;
  }

 private:
  // The heading the tree was found reachable from (HarvestPlanner::plan's reference
  // heading; its candidates first, those around the current heading if they give no path).
  // A replan starts where the machine stopped, turned by its drive, and the candidates
  // around the tree turn with it: in a tight stand the turned ones may not fit or connect
  // where the first plan's did, so a replan plans to the candidates of the tree's first
  // plan. The first plan of a later tree starts where the previous tree's drive ended,
  // while the target selection found the tree reachable with the candidates around the
  // mission's start heading: the heading of the mission's first plan.
  // A resumed mission's plans before the restart are in its log (Impl::logged_references),
  // earlier than any of this run's.
  planning::PlanResult planFrom(const TreeOutcome& t) const {
    return m_.planning->plan(m_.basePose(), t.position_m, referenceFor(t.tree_id), blocked_,
                             m_.config.follower.pursuit.goal_tolerance_m);
  }

  std::optional<double> referenceFor(const std::string& tree_id) const {
    for (const auto& [tree, yaw] : m_.logged_references)
      if (tree == tree_id) return yaw;
    for (const PlannedPath& p : m_.planned_paths)
      if (p.tree_id == tree_id) return p.candidates_yaw_rad;
    if (!m_.logged_references.empty()) return m_.logged_references.front().second;  // the mission's first plan
    if (!m_.planned_paths.empty()) return m_.planned_paths.front().candidates_yaw_rad;
    return std::nullopt;
  }

  std::vector<Eigen::Vector2d> blocked_;  // the current tree's blocked scan stands
};

/// The re-approach after a scan blocked where the base stands: succeeds when the current
/// tree's last failure is scan_tree's scan_blocked (the grab sequence then plans from where
/// the machine is to another approach pose: plan_approach leaves out the stands the scan was
/// blocked at), and says so in the log; fails otherwise, the tree's failure reason kept (the
/// tree is skipped for it).
class ReapproachTask final : public MissionTask {
 public:
  using MissionTask::MissionTask;
  TaskState onPoll(TickContext&) override {
    TreeOutcome* t = m_.tree();
    if (t == nullptr) {
      reason_ = "no current tree";
      return TaskState::Failed;
    }
    const MissionEvent* last = nullptr;
    for (auto it = m_.log.events().rbegin(); it != m_.log.events().rend() && last == nullptr; ++it)
      if (it->tree == t->tree_id && it->event == "failed" && it->task != type_) last = &*it;
    if (last == nullptr || last->task != "scan_tree" || !startsWith(last->detail, kScanBlocked)) {
      // Not m_.fail(): the failure that ended the tree stays its reason.
      reason_ = "no re-approach: the tree's last failure is not a blocked scan";
      return TaskState::Failed;
    }
    const std::vector<Eigen::Vector2d> stands = blockedScanStands(m_, t->tree_id);
    values_["stands_excluded"] = static_cast<double>(stands.size());
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os.precision(2);
    os << kScanBlocked << ": every scan station's swing blocked where the base stands (" << m_.basePose().x << ", "
       << m_.basePose().y << "): planning to another approach pose, none within "
       << m_.config.follower.pursuit.goal_tolerance_m << " m of the " << stands.size() << " stand(s) blocked";
    MissionEvent e = m_.event(type_, "reapproach", os.str());
    e.values = values_;
    m_.emit(e);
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
      // The path's footprint holds the machine with the arm retracted and the cabin forward
      // only: never drive otherwise (a tree skipped with the arm out left it so).
      std::string why;
      if (!m_.arm->inDrivingPosition(m_.state, why)) {
        m_.pending = holdCommand();
        return failed("arm_not_stowed", why);
      }
      ++t->drive_attempts;
      m_.follower->pursuit().setPath(m_.path);
      start_s_ = ctx.now_s;
      started_ = true;
    }
    if (m_.state.mode != machine::MachineMode::Autonomous) {
      m_.pending = holdCommand();
      return failed("machine_fault", "machine left autonomous mode while driving");
    }
    // The follower's machine-time budget for one path bounds the drive here as it bounds
    // control::PathFollower::follow; a blocked machine fails sooner, through the pursuit's
    // no-progress check (PurePursuitConfig::no_progress_timeout_s).
    if (ctx.now_s - start_s_ > m_.config.follower.timeout_s) {
      m_.pending = holdCommand();
      std::ostringstream os;
      os << "timed out: the path not driven within follower.timeout_s = " << m_.config.follower.timeout_s
         << " s of machine time, at " << m_.basePose().x << ", " << m_.basePose().y;
      return failed("tracking_failed", os.str());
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
    // The drive layer keeps the path footprint layers.drive_stem_margin_m from the trunks, and
    // the level cabin lies drive_body.clearance_m inside the footprint (its 0.3 m room beside
    // the cabin; the body check, when on, keeps the tilted body that far from them): a machine
    // farther from the path than both together (slip, a localization jump) may touch a trunk
    // the plan passed, so it is stopped and the approach replanned from where it is. The follower
    // itself fails only at max_path_error_m (2 m); its normal distance from the path is
    // inside the sum (99th percentile 0.27 m, at most 0.32 m, over the 257 drives of the
    // mission matrix at 025cc7b; the sum 0.6 m by default).
    const planning::HarvestPlannerConfig& pc = m_.planning->config();
    const double corridor_m = pc.drive_body.clearance_m + pc.layers.drive_stem_margin_m;
    if (st == control::TrackingStatus::Tracking && err > corridor_m) {
      m_.pending = holdCommand();
      std::ostringstream os;
      os.setf(std::ios::fixed);
      os.precision(3);
      os << "off_corridor at " << m_.basePose().x << ", " << m_.basePose().y << ": " << err
         << " m from the path, farther than the " << corridor_m
         << " m the plan keeps from the trunks (drive_body.clearance_m + layers.drive_stem_margin_m): replan from here";
      return failed("tracking_failed", os.str());
    }
    if (control::trackingFailed(st)) {
      m_.pending = holdCommand();
      // Where the machine stopped, from the goal (the path's last pose, the approach pose)
      // and from the path: a path that comes back past its own start after a cusp can lie
      // next to a machine that stopped far from the goal.
      const control::PurePursuitOutput& last = m_.follower->pursuit().lastOutput();
      std::ostringstream os;
      os.setf(std::ios::fixed);
      os.precision(3);
      os << control::trackingStatusName(st) << " at " << m_.basePose().x << ", " << m_.basePose().y << ": "
         << last.goal_distance_m << " m from the goal (" << std::abs(last.goal_along_m) << " m "
         << (last.goal_along_m >= 0.0 ? "past" : "short of") << " it along the path, " << std::abs(last.goal_across_m)
         << " m to its " << (last.goal_across_m >= 0.0 ? "left" : "right") << "), " << err << " m from the path";
      values_["goal_along_m"] = last.goal_along_m;
      values_["goal_across_m"] = last.goal_across_m;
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

}  // namespace

std::shared_ptr<MissionTask> makeDriveTask(HarvestMission::Impl& m, const std::string& type) {
  if (type == "plan_approach") return std::make_shared<PlanApproachTask>(m, type);
  if (type == "follow_path") return std::make_shared<FollowPathTask>(m, type);
  if (type == "reapproach") return std::make_shared<ReapproachTask>(m, type);
  return nullptr;
}

}  // namespace sylva::mission
