#include "sylva/planning/start_pose.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "sylva/core/error.hpp"

namespace sylva::planning {

void StartPoseConfig::visitFields(FieldVisitor& v) {
  v.field("path_out_distance_m", path_out_distance_m);
  v.field("min_path_out_distance_m", min_path_out_distance_m);
  v.field("path_out_directions", path_out_directions);
  v.field("path_out_headings", path_out_headings);
  v.field("time_budget_s", time_budget_s);
  v.field("search_radius_m", search_radius_m);
  v.field("search_step_m", search_step_m);
  v.field("search_headings", search_headings);
  v.field("max_path_out_checks", max_path_out_checks);
  v.field("placement_tolerance_m", placement_tolerance_m);
  v.field("placement_tolerance_rad", placement_tolerance_rad);
}

void StartPoseConfig::validate() const {
  require(std::isfinite(path_out_distance_m) && path_out_distance_m > 0.0,
          "StartPoseConfig.path_out_distance_m must be > 0");
  require(std::isfinite(min_path_out_distance_m) && min_path_out_distance_m > 0.0 &&
              min_path_out_distance_m <= path_out_distance_m,
          "StartPoseConfig.min_path_out_distance_m must be > 0 and <= path_out_distance_m");
  require(path_out_directions >= 4, "StartPoseConfig.path_out_directions must be >= 4");
  require(path_out_headings >= 1, "StartPoseConfig.path_out_headings must be >= 1");
  require(std::isfinite(time_budget_s) && time_budget_s > 0.0, "StartPoseConfig.time_budget_s must be > 0");
  require(std::isfinite(search_radius_m) && search_radius_m >= 0.0, "StartPoseConfig.search_radius_m must be >= 0");
  require(std::isfinite(search_step_m) && search_step_m > 0.0, "StartPoseConfig.search_step_m must be > 0");
  require(search_headings >= 1, "StartPoseConfig.search_headings must be >= 1");
  require(max_path_out_checks >= 1, "StartPoseConfig.max_path_out_checks must be >= 1");
  require(std::isfinite(placement_tolerance_m) && placement_tolerance_m >= 0.0 && placement_tolerance_m < 1.0,
          "StartPoseConfig.placement_tolerance_m must be in [0, 1) m");
  require(std::isfinite(placement_tolerance_rad) && placement_tolerance_rad >= 0.0 && placement_tolerance_rad < 0.5,
          "StartPoseConfig.placement_tolerance_rad must be in [0, 0.5) rad");
}

std::vector<Pose2> placementPoses(const Pose2& start, const StartPoseConfig& config) {
  std::vector<Pose2> out;
  const double d = config.placement_tolerance_m;
  if (d > 0.0) {
    for (int i = 0; i < 8; ++i) {
      const double phi = start.yaw_rad + M_PI / 4.0 * i;
      out.emplace_back(start.x + d * std::cos(phi), start.y + d * std::sin(phi), start.yaw_rad);
    }
  }
  const double a = config.placement_tolerance_rad;
  if (a > 0.0) {
    out.emplace_back(start.x, start.y, wrapAngle(start.yaw_rad + a));
    out.emplace_back(start.x, start.y, wrapAngle(start.yaw_rad - a));
  }
  return out;
}

namespace {

/// A distance for a message: as short as it is exact to the centimetre ("12", "0.05", "2.5").
std::string metres(double m) {
  std::ostringstream os;
  os << std::round(m * 100.0) / 100.0;
  return os.str();
}

std::string poseText(const Pose2& p) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  os << "(" << p.x << ", " << p.y << ", yaw " << p.yaw_rad << " rad)";
  return os.str();
}

/// The footprint part of the check (cheap): finite, inside the map, no obstacle under it.
/// `in_margin_ok`: a footprint the drive layer refuses but which is clear of the contact
/// layer's obstacles passes too (marked in_margin; the path-out check then needs the escape).
StartPoseCheck checkFootprint(const HarvestPlanner& planner, const Pose2& start, bool in_margin_ok = false) {
  StartPoseCheck c;
  if (!(std::isfinite(start.x) && std::isfinite(start.y) && std::isfinite(start.yaw_rad))) {
    c.reason = "not_finite";
    c.detail = "the start pose must be three finite numbers x, y, yaw";
    return c;
  }
  const FootprintChecker& drive = planner.driveChecker();
  const Polygon2 footprint = planner.basePlanner().pathFootprint().polygon.transformed(start);
  if (!drive.isInsideMap(footprint)) {
    c.reason = "off_map";
    c.detail = "the machine's footprint at " + poseText(start) + " leaves the map (x " + metres(drive.minCorner().x()) +
               " .. " + metres(drive.maxCorner().x()) + ", y " + metres(drive.minCorner().y()) + " .. " +
               metres(drive.maxCorner().y()) + ")";
    return c;
  }
  if (!planner.basePlanner().isPoseFree(drive, start)) {
    c.obstacle_cells = drive.countObstacleCells(footprint);
    const FootprintChecker* contact = planner.contactChecker();
    if (in_margin_ok && contact != nullptr && planner.config().planner.start_escape_max_m > 0.0 &&
        contact->countObstacleCells(footprint) == 0) {
      c.ok = true;
      c.in_margin = true;
      return c;
    }
    c.reason = "in_collision";
    c.detail = "the machine's footprint at " + poseText(start) + " covers " + std::to_string(c.obstacle_cells) +
               " obstacle or unknown cells of the drive layer '" + drive.config().layer +
               "' (trunks, clutter, unmapped ground): move the start to open ground";
    return c;
  }
  c.ok = true;
  return c;
}

StartPoseCheck checkPathOut(const HarvestPlanner& planner, const Pose2& start, const StartPoseConfig& config) {
  StartPoseCheck c;
  const BasePlanner& base = planner.basePlanner();
  const FootprintChecker& drive = planner.driveChecker();
  // The free poses on the rings path_out_distance_m, 1 m nearer each, down to
  // min_path_out_distance_m (the farthest first); one search to any of them.
  std::vector<Pose2> goals;
  for (double distance = config.path_out_distance_m;; distance -= 1.0) {
    distance = std::max(distance, config.min_path_out_distance_m);
    for (int i = 0; i < config.path_out_directions; ++i) {
      const double phi = 2.0 * M_PI * i / config.path_out_directions;
      const Eigen::Vector2d p = start.translation() + distance * Eigen::Vector2d(std::cos(phi), std::sin(phi));
      for (int k = 0; k < config.path_out_headings; ++k) {
        const Pose2 g(p.x(), p.y(), wrapAngle(start.yaw_rad + 2.0 * M_PI * k / config.path_out_headings));
        if (base.isPoseFree(drive, g)) goals.push_back(g);
      }
    }
    if (distance <= config.min_path_out_distance_m) break;
  }
  std::ostringstream os;
  os << "no path leads " << config.min_path_out_distance_m << " to " << config.path_out_distance_m << " m out of "
     << poseText(start) << ": ";
  if (goals.empty()) {
    c.reason = "boxed_in";
    os << "no pose on the rings around it is free (a dense stand or clutter all around); pick a start in an "
          "alley or a clearing";
    c.detail = os.str();
    return c;
  }
  BasePlannerConfig pc = base.config();
  pc.planner = "hybrid_astar";
  pc.time_budget_s = config.time_budget_s;
  pc.stop_at_first_solution = true;
  BasePlanner out(planner.model(), pc);
  out.setContactChecker(base.contactChecker());  // a start inside a margin is left as every plan leaves it
  const PlanResult r = out.planToPoses(drive, start, goals);
  if (r.status == PlanStatus::InvalidStart) {
    // Inside the drive layer's margin, and no escape from it (the message says why).
    c.reason = "in_collision";
    c.in_margin = true;
    c.obstacle_cells = drive.countObstacleCells(base.pathFootprint().polygon.transformed(start));
    c.detail = "the machine's footprint at " + poseText(start) + " covers " + std::to_string(c.obstacle_cells) +
               " cells of the drive layer's margin around an obstacle and cannot leave it (" + r.message +
               "): move the start to open ground";
    return c;
  }
  if (!r.success()) {
    c.reason = "boxed_in";
    os << "the machine is boxed in by trunks or clutter (" << r.message << "); pick a start in an alley or a clearing";
    c.detail = os.str();
    return c;
  }
  c.ok = true;
  c.escape_m = r.start_escape_m;
  c.in_margin = r.start_escape_m > 0.0;
  if (c.in_margin) {
    std::ostringstream note;
    note.setf(std::ios::fixed);
    note.precision(2);
    note << "the machine's footprint at " << poseText(start) << " lies inside the drive layer's margin around an "
         << "obstacle but clear of the obstacle itself: every plan from it first drives " << r.start_escape_m
         << " m out of the margin";
    c.detail = note.str();
  }
  return c;
}

/// The footprint and the path out from `start` and from every placement pose around it
/// (`in_margin_ok` as checkFootprint).
StartPoseCheck checkWithPlacement(const HarvestPlanner& planner, const Pose2& start, const StartPoseConfig& config,
                                  bool in_margin_ok = false) {
  StartPoseCheck c = checkFootprint(planner, start, in_margin_ok);
  if (c.ok) c = checkPathOut(planner, start, config);
  if (!c.ok) return c;
  for (const Pose2& q : placementPoses(start, config)) {
    StartPoseCheck n = checkFootprint(planner, q, in_margin_ok);
    if (n.ok) n = checkPathOut(planner, q, config);
    if (!n.ok) {
      std::ostringstream os;
      os << "the start " << poseText(start) << " is free with a path out, but the machine placed "
         << config.placement_tolerance_m << " m or " << config.placement_tolerance_rad
         << " rad off it (placement_tolerance_m / _rad) is not: " << n.detail;
      n.detail = os.str();
      return n;
    }
  }
  return c;
}

}  // namespace

StartPoseCheck checkStartPose(const HarvestPlanner& planner, const Pose2& start, const StartPoseConfig& config) {
  config.validate();
  return checkWithPlacement(planner, start, config, true);
}

StartPoseSearch findStartPose(const HarvestPlanner& planner, const Pose2& preferred, const StartPoseConfig& config) {
  config.validate();
  require(std::isfinite(preferred.x) && std::isfinite(preferred.y) && std::isfinite(preferred.yaw_rad),
          "findStartPose: the preferred pose must be finite");
  StartPoseSearch s;
  const int rings = static_cast<int>(std::floor(config.search_radius_m / config.search_step_m + 1e-9));
  // Headings in the order 0, +d, -d, +2d, ... from the preferred yaw.
  std::vector<double> dyaw;
  for (int k = 0; k < config.search_headings; ++k) {
    const int j = (k + 1) / 2;
    dyaw.push_back((k % 2 == 1 ? 1.0 : -1.0) * 2.0 * M_PI * j / config.search_headings);
  }
  for (int ring = 0; ring <= rings && s.path_out_checks < config.max_path_out_checks; ++ring) {
    const double r = ring * config.search_step_m;
    const int n = ring == 0 ? 1 : std::max(6, static_cast<int>(std::ceil(2.0 * M_PI * r / config.search_step_m)));
    for (int i = 0; i < n && s.path_out_checks < config.max_path_out_checks; ++i) {
      const double phi = 2.0 * M_PI * i / n;
      const Eigen::Vector2d p = preferred.translation() + r * Eigen::Vector2d(std::cos(phi), std::sin(phi));
      for (double dy : dyaw) {
        const Pose2 q(p.x(), p.y(), wrapAngle(preferred.yaw_rad + dy));
        ++s.poses_tried;
        StartPoseCheck c = checkFootprint(planner, q);
        if (ring == 0 && dy == 0.0) s.check = c;  // the preferred pose's verdict, if nothing is found
        if (!c.ok) continue;
        ++s.path_out_checks;
        c = checkWithPlacement(planner, q, config);
        if (ring == 0 && dy == 0.0) s.check = c;
        if (c.ok) {
          s.found = true;
          s.pose = q;
          s.check = c;
          s.distance_m = r;
          return s;
        }
        if (s.path_out_checks >= config.max_path_out_checks) break;
      }
    }
  }
  if (s.check.reason.empty()) {
    s.check.reason = "boxed_in";
    s.check.detail = "no valid start within " + metres(config.search_radius_m) + " m of " + poseText(preferred);
  } else {
    s.check.detail += " (and no valid start within " + metres(config.search_radius_m) + " m of it)";
  }
  s.check.ok = false;
  return s;
}

std::vector<Pose2> standEdgePoses(const HarvestPlanner& planner, double margin_m) {
  require(std::isfinite(margin_m) && margin_m >= 0.0, "standEdgePoses: margin_m must be finite and >= 0");
  const FootprintChecker& drive = planner.driveChecker();
  const Eigen::Vector2d lo = drive.minCorner(), hi = drive.maxCorner();
  const Eigen::Vector2d c = 0.5 * (lo + hi);
  const Eigen::Vector2d a = lo.array() + margin_m, b = hi.array() - margin_m;
  const std::vector<Eigen::Vector2d> points = {{a.x(), c.y()}, {b.x(), c.y()}, {c.x(), a.y()}, {c.x(), b.y()},
                                               {a.x(), a.y()}, {b.x(), b.y()}, {a.x(), b.y()}, {b.x(), a.y()}};
  std::vector<Pose2> out;
  for (const Eigen::Vector2d& p : points) out.emplace_back(p.x(), p.y(), std::atan2(c.y() - p.y(), c.x() - p.x()));
  return out;
}

}  // namespace sylva::planning
