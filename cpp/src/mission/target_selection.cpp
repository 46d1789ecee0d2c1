#include "sylva/mission/target_selection.hpp"

#include <cmath>
#include <sstream>

#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"

namespace sylva::mission {

void TargetSelectionConfig::visitFields(FieldVisitor& v) {
  v.field("count", count);
  v.field("min_dbh_m", min_dbh_m);
  v.field("max_dbh_m", max_dbh_m);
  v.field("min_spacing_m", min_spacing_m);
  v.field("keep_snags", keep_snags);
  v.field("planner", planner);
  v.field("time_budget_s", time_budget_s);
  v.field("first_solution_only", first_solution_only);
  v.field("max_checks", max_checks);
  v.nested("start", start);
}

void TargetSelectionConfig::validate() const {
  require(count >= 1, "TargetSelectionConfig.count must be >= 1");
  require(std::isfinite(min_dbh_m) && min_dbh_m >= 0.0 && !(max_dbh_m < min_dbh_m),
          "TargetSelectionConfig: need 0 <= min_dbh_m <= max_dbh_m");
  require(std::isfinite(min_spacing_m) && min_spacing_m >= 0.0, "TargetSelectionConfig.min_spacing_m must be >= 0");
  planning::BasePlannerConfig probe;
  probe.planner = planner;
  probe.time_budget_s = time_budget_s;
  probe.validate();  // names an unknown planner or a bad budget
  start.validate();
}

namespace {

bool passesDbhRule(const TargetTree& t, const TargetSelectionConfig& c) {
  const bool unrestricted = c.min_dbh_m <= 0.0 && std::isinf(c.max_dbh_m);
  if (unrestricted) return true;
  return std::isfinite(t.dbh_m) && t.dbh_m >= c.min_dbh_m && t.dbh_m <= c.max_dbh_m;
}

std::string summarize(const TargetSelection& s, const TargetSelectionConfig& c) {
  std::ostringstream os;
  os << s.selected.size() << " of " << s.requested << " trees selected";
  if (!s.start.ok) {
    os << ": the start pose is not valid (" << s.start.reason << ": " << s.start.detail << ")";
    return os.str();
  }
  if (s.complete()) return os.str();
  std::size_t snags = 0, dbh = 0, close = 0, unreachable = 0, unchecked = 0;
  for (const auto& v : s.candidates) {
    snags += v.verdict == "snag";
    dbh += v.verdict == "dbh_outside_rule";
    close += v.verdict == "too_close";
    unreachable += v.verdict == "unreachable";
    unchecked += v.verdict == "not_checked";
  }
  os << ": only " << s.selected.size() << " of the " << s.candidates.size()
     << " candidates are reachable and far enough apart (" << unreachable << " unreachable from the start, " << close
     << " closer than " << c.min_spacing_m << " m to a chosen tree, " << dbh << " outside the DBH rule";
  if (snags > 0) os << ", " << snags << " snags (keep_snags is off)";
  if (unchecked > 0) os << ", " << unchecked << " not checked (max_checks)";
  os << "); the mission runs the " << s.selected.size() << " it has";
  return os.str();
}

}  // namespace

TargetSelection selectReachableTargets(const planning::HarvestPlanner& planner, const Pose2& start,
                                       const std::vector<TargetTree>& candidates, const TargetSelectionConfig& config) {
  config.validate();
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    require(candidates[i].position_m.allFinite(),
            "selectReachableTargets: candidate " + std::to_string(i) + " ('" + candidates[i].id +
                "') has a non-finite position");
  }
  Stopwatch watch;
  TargetSelection s;
  s.requested = config.count;
  s.start = planning::checkStartPose(planner, start, config.start);
  planning::BasePlannerConfig check = planner.basePlanner().config();
  check.planner = config.planner;
  check.time_budget_s = config.time_budget_s;
  planning::BasePlannerConfig from_start = check;
  check.stop_at_first_solution = true;  // existence is the question, not the shortest path
  if (config.first_solution_only) from_start = check;
  std::vector<Eigen::Vector2d> chosen;
  for (const TargetTree& t : candidates) {
    CandidateVerdict v;
    v.tree = t;
    if (t.snag && !config.keep_snags) {
      v.verdict = "snag";
      v.detail = "a snag (a dead stem broken off, no crown): not a harvest target unless keep_snags is on";
    } else if (!passesDbhRule(t, config)) {
      v.verdict = "dbh_outside_rule";
      v.detail = std::isfinite(t.dbh_m) ? "DBH " + std::to_string(t.dbh_m) + " m" : "DBH unknown";
    } else if (!s.start.ok || s.selected.size() >= config.count ||
               (config.max_checks > 0 && s.checked >= config.max_checks)) {
      v.verdict = "not_checked";
      v.detail = !s.start.ok ? "the start pose is not valid" : s.selected.size() >= config.count
                                                                    ? "enough trees selected"
                                                                    : "max_checks reached";
    } else {
      bool near_chosen = false;
      for (const Eigen::Vector2d& c : chosen) near_chosen = near_chosen || (c - t.position_m).norm() < config.min_spacing_m;
      if (near_chosen) {
        v.verdict = "too_close";
        v.detail = "closer than " + std::to_string(config.min_spacing_m) + " m to a chosen tree";
      } else {
        Stopwatch one;
        const planning::PlanResult r = planner.plan(start, t.position_m, from_start);
        ++s.checked;
        v.plan_status = r.status;
        // The machine leaves from wherever it stands within the placement tolerance of the
        // start: a tree counts as reachable only if it is from every such pose.
        std::string fragile;
        if (r.success()) {
          for (const Pose2& q : planning::placementPoses(start, config.start)) {
            const planning::PlanResult rq = planner.plan(q, t.position_m, check);
            if (!rq.success()) {
              std::ostringstream os;
              os << "reachable from the start but not from (" << q.x << ", " << q.y << ", yaw " << q.yaw_rad
                 << "), within the placement tolerance (" << config.start.placement_tolerance_m << " m, "
                 << config.start.placement_tolerance_rad << " rad) of it: " << planning::toString(rq.status) << ": "
                 << rq.message;
              fragile = os.str();
              v.plan_status = rq.status;
              break;
            }
          }
        }
        v.check_time_s = one.elapsedSeconds();
        v.plan = r;
        if (!fragile.empty()) {
          v.verdict = "unreachable";
          v.detail = fragile;
        } else if (r.success()) {
          v.verdict = "selected";
          v.path_length_m = r.d_final_m;
          v.approach_pose = r.approach_pose;
          v.detail = "path of " + std::to_string(r.d_final_m) + " m to an approach pose";
          chosen.push_back(t.position_m);
          s.selected.push_back(t);
        } else {
          v.verdict = "unreachable";
          v.detail = std::string(planning::toString(r.status)) + ": " + r.message;
        }
      }
    }
    s.candidates.push_back(std::move(v));
  }
  s.message = summarize(s, config);
  s.time_s = watch.elapsedSeconds();
  return s;
}

TargetSelection selectReachableTargets(const mapping::GridMap& map, const Pose2& start,
                                       const std::vector<TargetTree>& candidates, const TargetSelectionConfig& config,
                                       const planning::HarvestPlannerConfig& planning,
                                       const machine::MachineModel& model,
                                       const machine::HeapKinematics& kinematics) {
  const planning::HarvestPlanner planner(model, map, planning, kinematics);
  return selectReachableTargets(planner, start, candidates, config);
}

}  // namespace sylva::mission
