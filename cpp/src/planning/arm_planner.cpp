#include "sylva/planning/arm_planner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>

#include "sylva/core/error.hpp"
#include "sylva/planning/grab_manoeuvre_checker.hpp"

namespace sylva::planning {

ArmVector armVector(double cabin_yaw_rad, const machine::ArmJoints& j) {
  ArmVector v;
  v << cabin_yaw_rad, j.boom_rad, j.dipper_rad, j.telescope_m, j.gripper_yaw_rad;
  return v;
}

machine::ArmJoints armJointsOf(const ArmVector& v) {
  machine::ArmJoints j;
  j.boom_rad = v[kArmBoom];
  j.dipper_rad = v[kArmDipper];
  j.telescope_m = v[kArmTelescope];
  j.gripper_yaw_rad = v[kArmGripperYaw];
  return j;
}

const char* armStageName(ArmStage stage) {
  switch (stage) {
    case ArmStage::Retract: return "retract";
    case ArmStage::Turn: return "turn";
    case ArmStage::Extend: return "extend";
  }
  return "unknown";
}

const char* armPlanStatusName(ArmPlanStatus status) {
  switch (status) {
    case ArmPlanStatus::Ok: return "ok";
    case ArmPlanStatus::OutOfReach: return "out_of_reach";
    case ArmPlanStatus::JointLimit: return "joint_limit";
    case ArmPlanStatus::TrunkTooThick: return "trunk_too_thick";
    case ArmPlanStatus::Collision: return "collision";
  }
  return "unknown";
}

// ---------------------------------------------------------------- ArmTrajectory

ArmTrajectory::ArmTrajectory(std::vector<double> times_s, std::vector<ArmVector> positions,
                             std::vector<ArmVector> velocities, std::vector<ArmStage> stages)
    : times_(std::move(times_s)), positions_(std::move(positions)), velocities_(std::move(velocities)),
      stages_(std::move(stages)) {
  require(times_.size() >= 2, "ArmTrajectory: needs at least 2 knots (got " + std::to_string(times_.size()) + ")");
  require(positions_.size() == times_.size() && velocities_.size() == times_.size(),
          "ArmTrajectory: times, positions and velocities need the same number of knots");
  require(stages_.size() + 1 == times_.size(), "ArmTrajectory: stages needs one entry per segment (knots - 1)");
  for (std::size_t k = 0; k < times_.size(); ++k) {
    require(std::isfinite(times_[k]) && positions_[k].allFinite() && velocities_[k].allFinite(),
            "ArmTrajectory: knot " + std::to_string(k) + " is not finite");
    if (k > 0) require(times_[k] > times_[k - 1], "ArmTrajectory: knot times must strictly increase (knot " +
                                                      std::to_string(k) + ")");
  }
}

ArmTrajectorySample ArmTrajectory::sample(double t) const {
  ArmTrajectorySample s;
  s.time_s = t;
  if (empty()) return s;
  if (!(t > times_.front())) {
    s.position = positions_.front();
    s.velocity = t < times_.front() ? ArmVector::Zero() : velocities_.front();
    s.stage = stages_.front();
    return s;
  }
  if (t >= times_.back()) {
    s.position = positions_.back();
    s.velocity.setZero();
    s.stage = stages_.back();
    return s;
  }
  const auto it = std::upper_bound(times_.begin(), times_.end(), t);
  const auto k = static_cast<std::size_t>(std::distance(times_.begin(), it)) - 1;
  const double h = times_[k + 1] - times_[k];
  const double u = (t - times_[k]) / h;
  const double u2 = u * u;
  const double u3 = u2 * u;
  // Cubic Hermite basis and its derivative (d/du).
  const double h00 = 2 * u3 - 3 * u2 + 1, h10 = u3 - 2 * u2 + u, h01 = -2 * u3 + 3 * u2, h11 = u3 - u2;
  const double d00 = 6 * u2 - 6 * u, d10 = 3 * u2 - 4 * u + 1, d01 = -6 * u2 + 6 * u, d11 = 3 * u2 - 2 * u;
  const ArmVector& p0 = positions_[k];
  const ArmVector& p1 = positions_[k + 1];
  const ArmVector& m0 = velocities_[k];
  const ArmVector& m1 = velocities_[k + 1];
  s.position = h00 * p0 + h10 * h * m0 + h01 * p1 + h11 * h * m1;
  s.velocity = (d00 * p0 + d10 * h * m0 + d01 * p1 + d11 * h * m1) / h;
  s.stage = stages_[k];
  return s;
}

double ArmTrajectory::stageStart(ArmStage stage) const {
  for (std::size_t k = 0; k < stages_.size(); ++k)
    if (stages_[k] == stage) return times_[k] - times_.front();
  return -1.0;
}

double ArmTrajectory::stageDuration(ArmStage stage) const {
  double d = 0.0;
  for (std::size_t k = 0; k < stages_.size(); ++k)
    if (stages_[k] == stage) d += times_[k + 1] - times_[k];
  return d;
}

// ---------------------------------------------------------------- config

void ArmPlannerConfig::visitFields(FieldVisitor& v) {
  v.field("linear_speed_mps", linear_speed_mps);
  v.field("angular_speed_radps", angular_speed_radps);
  v.field("approach_speed_mps", approach_speed_mps);
  v.field("waypoint_spacing_m", waypoint_spacing_m);
  v.field("retract_boom_rad", retract_boom_rad);
  v.field("retract_dipper_rad", retract_dipper_rad);
  v.field("retract_telescope_m", retract_telescope_m);
  v.field("retract_tolerance", retract_tolerance);
  v.field("grasp_height_m", grasp_height_m);
  v.field("grasp_height_max_m", grasp_height_max_m);
  v.field("approach_clearance_m", approach_clearance_m);
  v.field("max_trunk_radius_m", max_trunk_radius_m);
  v.field("reach_tolerance_m", reach_tolerance_m);
  v.field("min_dipper_bend_rad", min_dipper_bend_rad);
  v.field("telescope_margin_m", telescope_margin_m);
  v.field("preferred_telescope_m", preferred_telescope_m);
  v.field("limit_fraction", limit_fraction);
  v.field("cabin_accel_max_radps2", cabin_accel_max_radps2);
  v.field("arm_accel_max", arm_accel_max);
  v.field("gripper_yaw_rate_max_radps", gripper_yaw_rate_max_radps);
  v.field("gripper_zone_m", gripper_zone_m);
  v.field("stem_clearance_m", stem_clearance_m);
  v.field("tipping_margin_rad", tipping_margin_rad);
}

void ArmPlannerConfig::validate() const {
  const std::string n = "ArmPlannerConfig.";
  auto positive = [&](double value, const char* field) {
    require(std::isfinite(value) && value > 0.0, n + field + " must be finite and > 0 (got " + std::to_string(value) + ")");
  };
  positive(linear_speed_mps, "linear_speed_mps");
  positive(angular_speed_radps, "angular_speed_radps");
  positive(approach_speed_mps, "approach_speed_mps");
  positive(waypoint_spacing_m, "waypoint_spacing_m");
  require(std::isfinite(retract_boom_rad) && std::isfinite(retract_dipper_rad) && std::isfinite(retract_telescope_m),
          n + "retract_* must be finite");
  positive(retract_tolerance, "retract_tolerance");
  require(std::isfinite(grasp_height_m) && grasp_height_m >= 0.0, n + "grasp_height_m must be >= 0");
  require(std::isfinite(grasp_height_max_m) && grasp_height_max_m >= grasp_height_m,
          n + "grasp_height_max_m must be >= grasp_height_m");
  require(std::isfinite(approach_clearance_m) && approach_clearance_m >= 0.0, n + "approach_clearance_m must be >= 0");
  positive(max_trunk_radius_m, "max_trunk_radius_m");
  require(std::isfinite(reach_tolerance_m) && reach_tolerance_m >= 0.0, n + "reach_tolerance_m must be >= 0");
  require(std::isfinite(min_dipper_bend_rad) && min_dipper_bend_rad >= 0.0 && min_dipper_bend_rad < 1.0,
          n + "min_dipper_bend_rad must be in [0, 1)");
  require(std::isfinite(telescope_margin_m) && telescope_margin_m >= 0.0, n + "telescope_margin_m must be >= 0");
  require(std::isfinite(preferred_telescope_m) && preferred_telescope_m >= 0.0, n + "preferred_telescope_m must be >= 0");
  require(std::isfinite(limit_fraction) && limit_fraction > 0.0 && limit_fraction <= 1.0,
          n + "limit_fraction must be in (0, 1]");
  positive(cabin_accel_max_radps2, "cabin_accel_max_radps2");
  positive(arm_accel_max, "arm_accel_max");
  positive(gripper_yaw_rate_max_radps, "gripper_yaw_rate_max_radps");
  require(std::isfinite(gripper_zone_m) && gripper_zone_m >= 0.0, n + "gripper_zone_m must be finite and >= 0");
  require(std::isfinite(stem_clearance_m) && stem_clearance_m >= 0.0, n + "stem_clearance_m must be finite and >= 0");
  require(std::isfinite(tipping_margin_rad) && tipping_margin_rad >= 0.0 && tipping_margin_rad < 0.5,
          n + "tipping_margin_rad must be in [0, 0.5)");
}

// ---------------------------------------------------------------- planner

namespace {
// The kinematics with the singularity margins as joint limits: the dipper never straight
// (q2 <= -min_dipper_bend_rad) and the telescope short of its stroke end.
machine::HeapKinematics graspKinematics(const machine::HeapKinematics& kin, const ArmPlannerConfig& c) {
  c.validate();
  machine::HeapKinematicsConfig k = kin.config();
  require(c.telescope_margin_m < k.telescope_max_m,
          "ArmPlannerConfig.telescope_margin_m must be < the telescope stroke (" + std::to_string(k.telescope_max_m) + " m)");
  k.telescope_max_m -= c.telescope_margin_m;
  k.dipper_max_rad = std::min(k.dipper_max_rad, -c.min_dipper_bend_rad);
  require(k.dipper_max_rad > k.dipper_min_rad, "ArmPlannerConfig.min_dipper_bend_rad leaves no dipper range");
  return machine::HeapKinematics(k);
}
}  // namespace

ArmPlanner::ArmPlanner(const machine::HeapKinematics& kinematics, const ArmPlannerConfig& config)
    : kin_(kinematics), config_(config), grasp_kin_(graspKinematics(kinematics, config)) {
  config_.validate();
  // One retracted arm: the machine's (the simulator starts in it, the machine file loaders
  // hold it inside the path footprint and arm_retracted_reach_m); the planner drives to it.
  const machine::ArmJoints r = kin_.retractPose();
  constexpr double kSame = 1e-9;
  if (!(std::abs(config_.retract_boom_rad - r.boom_rad) <= kSame &&
        std::abs(config_.retract_dipper_rad - r.dipper_rad) <= kSame &&
        std::abs(config_.retract_telescope_m - r.telescope_m) <= kSame)) {
    char buf[640];
    std::snprintf(buf, sizeof(buf),
                  "ArmPlannerConfig: the retract pose (retract_boom_rad %.4f, retract_dipper_rad %.4f, "
                  "retract_telescope_m %.4f) is not the machine's retracted arm (kinematics.retract_boom_rad %.4f, "
                  "retract_dipper_rad %.4f, retract_telescope_m %.4f): the machine starts in that one and its "
                  "footprint is checked to hold it; set the retract pose in the machine file's kinematics",
                  config_.retract_boom_rad, config_.retract_dipper_rad, config_.retract_telescope_m, r.boom_rad,
                  r.dipper_rad, r.telescope_m);
    throw InvalidArgument(buf);
  }
}

namespace {

struct SegmentRatios {
  double velocity = 0.0;      // cylinder speed, flow, cabin and rotator rates (1 = at the limit)
  double acceleration = 0.0;  // joint accelerations (1 = at the limit)
};

// Hermite second derivative (d^2/dt^2) on segment k at u.
ArmVector hermiteAccel(const ArmVector& p0, const ArmVector& m0, const ArmVector& p1, const ArmVector& m1, double h,
                       double u) {
  return ((12 * u - 6) * p0 + (6 * u - 4) * h * m0 + (-12 * u + 6) * p1 + (6 * u - 2) * h * m1) / (h * h);
}

// Knot tangents for durations h: zero at stops, otherwise the duration-weighted mean of
// the adjacent secant slopes (non-uniform Catmull-Rom), limited so that a joint does not
// overshoot between two knots (monotone where the waypoints are monotone).
std::vector<ArmVector> tangents(const std::vector<ArmVector>& q, const std::vector<double>& h,
                                const std::vector<bool>& stop) {
  std::vector<ArmVector> m(q.size(), ArmVector::Zero());
  for (std::size_t k = 1; k + 1 < q.size(); ++k) {
    if (stop[k]) continue;
    const ArmVector s0 = (q[k] - q[k - 1]) / h[k - 1];
    const ArmVector s1 = (q[k + 1] - q[k]) / h[k];
    for (int j = 0; j < 5; ++j) {
      if (s0[j] * s1[j] <= 0.0) continue;  // local extremum of the waypoints: stop that joint
      const double w = (h[k] * s0[j] + h[k - 1] * s1[j]) / (h[k - 1] + h[k]);
      const double cap = 3.0 * std::min(std::abs(s0[j]), std::abs(s1[j]));  // Fritsch-Carlson bound
      m[k][j] = std::copysign(std::min(std::abs(w), cap), w);
    }
  }
  return m;
}

}  // namespace

double ArmPlanner::graspReach(double grasp_z_m) const {
  require(std::isfinite(grasp_z_m), "ArmPlanner::graspReach: grasp_z_m must be finite");
  const auto& k = grasp_kin_.config();
  // Farthest point of the two-link arm with the outer link at its longest and the dipper
  // bent by the margin: |pivot -> tip| = sqrt(Lb^2 + Lo^2 + 2 Lb Lo cos(bend)).
  const double lo = k.dipper_length_m + k.telescope_max_m;
  const double bend = -k.dipper_max_rad;
  const double dmax = std::sqrt(k.boom_length_m * k.boom_length_m + lo * lo + 2.0 * k.boom_length_m * lo * std::cos(bend));
  const double z_rel = grasp_z_m + k.gripper_drop_m - k.boom_pivot_z_m;
  if (std::abs(z_rel) >= dmax) return 0.0;
  auto ok = [&](double r) { return grasp_kin_.armIk({r, 0.0, grasp_z_m}, 0.0, k.telescope_max_m).status == machine::IkStatus::Ok; };
  double hi = k.boom_pivot_x_m + std::sqrt(dmax * dmax - z_rel * z_rel) - 1e-6;
  if (ok(hi)) return hi;
  // A joint or cylinder limit (not the link lengths) bounds the reach at this height:
  // bisect between a reachable distance and the geometric bound.
  double lo_r = -1.0;
  for (double r = hi; r > k.boom_pivot_x_m; r -= 0.1)
    if (ok(r)) {
      lo_r = r;
      break;
    }
  if (lo_r < 0.0) return 0.0;
  for (int i = 0; i < 40; ++i) {
    const double mid = 0.5 * (lo_r + hi);
    (ok(mid) ? lo_r : hi) = mid;
  }
  return lo_r;
}

double ArmPlanner::maxTrunkDistance(double trunk_radius_m, double trunk_base_z_m) const {
  require(std::isfinite(trunk_radius_m) && trunk_radius_m > 0.0, "ArmPlanner::maxTrunkDistance: trunk_radius_m must be > 0");
  require(std::isfinite(trunk_base_z_m), "ArmPlanner::maxTrunkDistance: trunk_base_z_m must be finite");
  const auto& kc = kin_.config();
  const auto& c = config_;
  // The longest reach is at the boom pivot's height minus the gripper drop, within the
  // allowed grasp heights.
  const double best_h = std::clamp(kc.boom_pivot_z_m - kc.gripper_drop_m - trunk_base_z_m, c.grasp_height_m,
                                   c.grasp_height_max_m);
  return graspReach(trunk_base_z_m + best_h) + std::min(c.reach_tolerance_m, 0.5 * trunk_radius_m);
}

double ArmPlanner::limitRatio(const ArmTrajectory& trajectory, double dt_s) const {
  require(std::isfinite(dt_s) && dt_s > 0.0, "ArmPlanner::limitRatio: dt_s must be > 0");
  const auto& k = kin_.config();
  const double f = config_.limit_fraction;
  const machine::CylinderConfig* cyl[3] = {&k.boom_cylinder, &k.dipper_cylinder, &k.telescope_cylinder};
  double worst = 0.0;
  const double t_end = trajectory.duration();
  const double t0 = trajectory.empty() ? 0.0 : trajectory.knotTimes().front();
  for (double t = 0.0; t <= t_end + 1e-12; t += dt_s) {
    const ArmTrajectorySample s = trajectory.sample(t0 + t);
    const machine::ArmJoints q = armJointsOf(s.position);
    const Eigen::Vector3d qd(s.velocity[kArmBoom], s.velocity[kArmDipper], s.velocity[kArmTelescope]);
    for (int i = 0; i < 3; ++i)
      worst = std::max(worst, std::abs(cyl[i]->lengthRate(s.position[1 + i]) * qd[i]) / (f * cyl[i]->max_speed_mps));
    worst = std::max(worst, kin_.armFlow(q, qd) / (f * k.pump_flow_max_m3ps));
    worst = std::max(worst, std::abs(s.velocity[kArmCabin]) / (f * k.cabin_yaw_rate_radps));
    worst = std::max(worst, std::abs(s.velocity[kArmGripperYaw]) / config_.gripper_yaw_rate_max_radps);
  }
  return worst;
}

namespace {
// Distance from the segment [a, b] to the line through p along the unit vector u.
double segmentToLine(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& p,
                     const Eigen::Vector3d& u) {
  const Eigen::Vector3d w = (a - p) - (a - p).dot(u) * u;  // a's offset across the line ...
  const Eigen::Vector3d d = (b - a) - (b - a).dot(u) * u;  // ... and how it changes along the segment
  const double dd = d.squaredNorm();
  const double t = dd > 1e-12 ? std::clamp(-w.dot(d) / dd, 0.0, 1.0) : 0.0;
  return (w + t * d).norm();
}
}  // namespace

namespace {
/// The nearest surface of the arm behind the gripper zone to a stem: per link (boom from its
/// pivot to the dipper joint; the dipper's tube dipper_length_m on; the telescope's stretch
/// out of it), its axis's distance from the stem's surface less the link's radius
/// (HeapKinematicsConfig::boom_radius_m, dipper_radius_m, telescope_radius_m); < 0: the link
/// is inside the stem.
struct LinkClearance {
  double surface_m = std::numeric_limits<double>::infinity();
  double axis_m = std::numeric_limits<double>::infinity();  // that link's axis from the stem's surface
  double radius_m = 0.0;
  const char* link = "";
};

LinkClearance linkClearance(const machine::HeapKinematicsConfig& k, double gripper_zone_m, double cabin_yaw_rad,
                            const machine::ArmJoints& q, const Eigen::Vector3d& stem_point,
                            const Eigen::Vector3d& stem_axis, double trunk_radius_m) {
  const Eigen::Vector3d u = stem_axis.normalized();
  const Eigen::Vector2d pivot(k.boom_pivot_x_m, k.boom_pivot_z_m);
  const Eigen::Vector2d joint = pivot + k.boom_length_m * Eigen::Vector2d(std::cos(q.boom_rad), std::sin(q.boom_rad));
  const Eigen::Vector2d dir(std::cos(q.boom_rad + q.dipper_rad), std::sin(q.boom_rad + q.dipper_rad));
  const double behind = k.dipper_length_m + q.telescope_m - gripper_zone_m;
  const double c = std::cos(cabin_yaw_rad), s = std::sin(cabin_yaw_rad);
  auto inBase = [&](const Eigen::Vector2d& rz) { return Eigen::Vector3d(rz.x() * c, rz.x() * s, rz.y()); };
  LinkClearance out;
  auto consider = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b, double radius, const char* name) {
    const double axis = segmentToLine(inBase(a), inBase(b), stem_point, u) - trunk_radius_m;
    if (axis - radius < out.surface_m) out = {axis - radius, axis, radius, name};
  };
  consider(pivot, joint, k.boom_radius_m, "boom");
  if (behind > 0.0) consider(joint, joint + std::min(behind, k.dipper_length_m) * dir, k.dipper_radius_m, "dipper");
  if (behind > k.dipper_length_m)
    consider(joint + k.dipper_length_m * dir, joint + behind * dir, k.telescope_radius_m, "telescope");
  return out;
}
}  // namespace

double ArmPlanner::stemClearance(double cabin_yaw_rad, const machine::ArmJoints& q, const Eigen::Vector3d& stem_point,
                                 const Eigen::Vector3d& stem_axis, double trunk_radius_m) const {
  require(std::isfinite(cabin_yaw_rad) && std::isfinite(q.boom_rad) && std::isfinite(q.dipper_rad) &&
              std::isfinite(q.telescope_m) && stem_point.allFinite() && stem_axis.allFinite() && stem_axis.norm() > 1e-9 &&
              std::isfinite(trunk_radius_m),
          "ArmPlanner::stemClearance: the joints, the stem point, its axis (non-zero) and radius must be finite");
  const auto& k = kin_.config();
  const Eigen::Vector3d u = stem_axis.normalized();
  // The arm in the cabin's plane (r, z): boom from its pivot to the dipper joint, then the
  // dipper and telescope in line to the tip, the last gripper_zone_m of which is the gripper.
  const Eigen::Vector2d pivot(k.boom_pivot_x_m, k.boom_pivot_z_m);
  const Eigen::Vector2d joint = pivot + k.boom_length_m * Eigen::Vector2d(std::cos(q.boom_rad), std::sin(q.boom_rad));
  const Eigen::Vector2d dir(std::cos(q.boom_rad + q.dipper_rad), std::sin(q.boom_rad + q.dipper_rad));
  const double behind = k.dipper_length_m + q.telescope_m - config_.gripper_zone_m;
  const double c = std::cos(cabin_yaw_rad), s = std::sin(cabin_yaw_rad);
  auto inBase = [&](const Eigen::Vector2d& rz) { return Eigen::Vector3d(rz.x() * c, rz.x() * s, rz.y()); };
  double d = segmentToLine(inBase(pivot), inBase(joint), stem_point, u);
  if (behind > 0.0) d = std::min(d, segmentToLine(inBase(joint), inBase(joint + behind * dir), stem_point, u));
  return d - trunk_radius_m;
}

ArmPlanResult ArmPlanner::plan(double cabin_yaw_rad, const machine::ArmJoints& current,
                               const Eigen::Vector3d& trunk_base, double trunk_radius_m,
                               const ArmPlanObstacles& obstacles, const Eigen::Vector3d& stem_axis_in_base) const {
  require(std::isfinite(cabin_yaw_rad), "ArmPlanner::plan: cabin_yaw_rad must be finite");
  require(std::isfinite(current.boom_rad) && std::isfinite(current.dipper_rad) && std::isfinite(current.telescope_m) &&
              std::isfinite(current.gripper_yaw_rad),
          "ArmPlanner::plan: current arm joints must be finite");
  require(trunk_base.allFinite(), "ArmPlanner::plan: trunk position must be finite");
  require(std::isfinite(trunk_radius_m) && trunk_radius_m > 0.0,
          "ArmPlanner::plan: trunk_radius_m must be > 0 (got " + std::to_string(trunk_radius_m) + ")");
  require(stem_axis_in_base.allFinite() && stem_axis_in_base.z() > 0.5 * stem_axis_in_base.norm(),
          "ArmPlanner::plan: stem_axis_in_base must be finite and within 60 deg of the vertical (pointing up)");
  const auto& kc = kin_.config();
  const auto& c = config_;
  ArmPlanResult result;

  if (trunk_radius_m > c.max_trunk_radius_m) {
    result.status = ArmPlanStatus::TrunkTooThick;
    result.reason = "trunk radius " + std::to_string(trunk_radius_m) + " m exceeds the gripper's " +
                    std::to_string(c.max_trunk_radius_m) + " m";
    return result;
  }
  const Eigen::Vector3d axis = stem_axis_in_base.normalized();
  // The stem's axis at a height above its base (along the axis: a leaning stem is grasped on it).
  auto axisAt = [&](double h) -> Eigen::Vector3d { return trunk_base + (h / axis.z()) * axis; };
  const double dist = axisAt(c.grasp_height_m).head<2>().norm();
  if (dist < 1e-6) {
    result.status = ArmPlanStatus::OutOfReach;
    result.reason = "trunk on the slewing axis";
    return result;
  }

  // Grasp candidates: on the trunk axis at the grasp height, raised (up to
  // grasp_height_max_m, and to the height of the longest reach) while out of reach or while
  // the arm would come too close to the stem; at each height the telescope extensions from
  // the preferred one outwards (a longer telescope puts the dipper less steep, its end
  // farther from the stem above the jaws).
  struct Grasp {
    double h = 0.0;        // above the trunk base
    double r = 0.0;        // horizontal distance of the grasp point from the slewing axis
    double axis_r = 0.0;   // ... and of the stem's axis at that height
    double bearing = 0.0;  // of the grasp point
    double z = 0.0;        // of the grasp point (base frame)
    machine::ArmIkSolution ik;
    double clearance = 0.0;  // stemClearance at the grasp
  };
  const double best_h = std::clamp(kc.boom_pivot_z_m - kc.gripper_drop_m - trunk_base.z(), c.grasp_height_m,
                                   c.grasp_height_max_m);
  std::vector<double> heights;
  for (int i = 0; c.grasp_height_m + 0.05 * i <= c.grasp_height_max_m + 1e-9; ++i) heights.push_back(c.grasp_height_m + 0.05 * i);
  heights.push_back(best_h);
  const double tmax = grasp_kin_.config().telescope_max_m;
  std::vector<double> telescopes;
  for (int i = 0; 0.15 * i < tmax; ++i) telescopes.push_back(0.15 * i);
  telescopes.push_back(tmax);
  std::stable_sort(telescopes.begin(), telescopes.end(), [&](double a, double b) {
    return std::abs(a - c.preferred_telescope_m) < std::abs(b - c.preferred_telescope_m);
  });
  telescopes.insert(telescopes.begin(), c.preferred_telescope_m);
  // The arm's clearance from the stem as planned and from the stem tipped towards the
  // machine about the grasp point by tipping_margin_rad (the chassis tipping under the arm).
  auto clearanceOf = [&](double cabin, const machine::ArmJoints& joints, const Grasp& g, double tip_rad) {
    const Eigen::Vector3d at = axisAt(g.h);
    const Eigen::Vector3d towards(std::cos(g.bearing), std::sin(g.bearing), 0.0);
    const Eigen::Vector3d tipped = std::cos(tip_rad) * axis - std::sin(tip_rad) * towards;
    return std::min(stemClearance(cabin, joints, at, axis, trunk_radius_m),
                    stemClearance(cabin, joints, at, tipped, trunk_radius_m));
  };
  std::vector<Grasp> grasps;
  machine::IkStatus last_status = machine::IkStatus::OutOfReach;
  auto addGrasp = [&](double h, double r_target) {
    const Eigen::Vector3d on_axis = axisAt(h);
    Grasp g;
    g.h = h;
    g.axis_r = on_axis.head<2>().norm();
    g.r = std::min(r_target, g.axis_r);
    g.bearing = std::atan2(on_axis.y(), on_axis.x());
    g.z = on_axis.z();
    for (double t : telescopes) {
      g.ik = grasp_kin_.armIk({g.r * std::cos(g.bearing), g.r * std::sin(g.bearing), g.z}, g.bearing, t);
      last_status = g.ik.status;
      if (g.ik.status != machine::IkStatus::Ok) break;  // the IK took the nearest feasible telescope: none at all
      const bool seen = std::any_of(grasps.begin(), grasps.end(), [&](const Grasp& o) {
        return o.h == h && std::abs(o.ik.joints.telescope_m - g.ik.joints.telescope_m) < 1e-6;
      });
      if (seen) continue;
      g.clearance = clearanceOf(g.bearing, g.ik.joints, g, c.tipping_margin_rad);
      grasps.push_back(g);
    }
  };
  for (double h : heights) addGrasp(h, std::numeric_limits<double>::infinity());
  const double max_dist = maxTrunkDistance(trunk_radius_m, trunk_base.z());
  if (grasps.empty() && axisAt(best_h).head<2>().norm() <= max_dist) {
    // At the edge of the reach: grab short of the axis (by at most reach_tolerance_m and
    // half the trunk radius; the jaws still close around the trunk).
    addGrasp(best_h, graspReach(axisAt(best_h).z()) - 1e-4);
  }
  if (grasps.empty()) {
    result.status = last_status == machine::IkStatus::JointLimit && dist < max_dist ? ArmPlanStatus::JointLimit
                                                                                   : ArmPlanStatus::OutOfReach;
    char buf[320];
    std::snprintf(buf, sizeof(buf),
                  "trunk at %.3f m from the slewing axis is beyond the arm's reach: %.3f m for a %.2f m radius trunk "
                  "(grasp reach %.3f m at %.2f m height, stretched arm %.3f m; grasp heights %.2f-%.2f m)",
                  dist, max_dist, trunk_radius_m, graspReach(trunk_base.z() + best_h), best_h,
                  kin_.stretchedReach(trunk_base.z() + best_h), c.grasp_height_m, c.grasp_height_max_m);
    if (dist < max_dist)
      std::snprintf(buf, sizeof(buf), "no arm configuration within the joint and cylinder limits reaches the trunk at "
                    "%.3f m between grasp heights %.2f and %.2f m", dist, c.grasp_height_m, c.grasp_height_max_m);
    result.reason = buf;
    return result;
  }

  // The cabin's turn to the tree, as the controller makes it: from the cabin's yaw now (after
  // a scan, at its last station, which may face well away from the tree), the arm in the
  // pose of the turn stage (the retract pose, unless the arm is within retract_tolerance of
  // it and stays), tested on the arm's links and the cabin's body at the base's 3-D pose
  // (checkSwing, with the obstacles' clearance: the test of the scan's swings and of the
  // approach poses' grab turn), the short way when that is free, else the long way round;
  // blocked both ways, refused, naming the trunk, the part and the yaw. The planar box of
  // the retracted arm (isFree(), the approach poses' estimate from the driving direction)
  // is not the turn made here: from the scan's yaw it met trunks the arm's links clear.
  const ArmVector q_now = armVector(cabin_yaw_rad, current);
  ArmVector q_turn = q_now;
  q_turn[kArmBoom] = c.retract_boom_rad;
  q_turn[kArmDipper] = c.retract_dipper_rad;
  q_turn[kArmTelescope] = c.retract_telescope_m;
  q_turn[kArmGripperYaw] = 0.0;
  if ((q_turn - q_now).cwiseAbs().maxCoeff() <= c.retract_tolerance) q_turn = q_now;  // stage 1 skipped (build())
  const Eigen::Vector3d grasp_axis_point = axisAt(c.grasp_height_m);
  const double bearing0 = std::atan2(grasp_axis_point.y(), grasp_axis_point.x());
  double turn0 = wrapAngle(bearing0 - cabin_yaw_rad);  // to the stem's bearing at the grasp height
  std::optional<Pose3> base3;
  TargetStem target_stem;
  if (obstacles.checker != nullptr) {
    require(std::isfinite(obstacles.clearance_m) && obstacles.clearance_m >= 0.0,
            "ArmPlanner::plan: obstacles.clearance_m must be finite and >= 0");
    const Pose2& b = obstacles.base_in_map;
    base3 = obstacles.base_pose_in_map ? *obstacles.base_pose_in_map
                                       : Pose3::fromPose2(b, obstacles.checker->groundHeight(b.translation()));
    const Eigen::Vector2d target_map = base3->transform(grasp_axis_point).head<2>();
    target_stem = TargetStem(target_map, obstacles.target_radius_m);
    SwingCheck blocked;
    turn0 = obstacles.checker->freeSwing(kin_, *base3, armJointsOf(q_turn), cabin_yaw_rad, bearing0, target_stem,
                                         obstacles.clearance_m, &blocked);
    if (!std::isfinite(turn0)) {
      result.status = ArmPlanStatus::Collision;
      char buf[160];
      std::snprintf(buf, sizeof(buf), "the cabin's turn to the tree (from cabin yaw %.3f to %.3f rad) is blocked both "
                    "ways round: ", cabin_yaw_rad, wrapAngle(bearing0));
      result.reason = buf + blocked.describe();
      return result;
    }
    // The arm's extension to the trunk in its slab.
    const SwingCheck ext = obstacles.checker->checkExtension(b, target_map);
    if (!ext.free) {
      result.status = ArmPlanStatus::Collision;
      result.reason = "the arm's extension to the tree is blocked: " + ext.describe();
      return result;
    }
  }

  auto gripperAt = [&](const ArmVector& v) { return kin_.gripperInCabin(armJointsOf(v)); };
  // The arm's closest approach to the stem over the extension (sampled as the controller
  // follows it) and at the grasp.
  auto alongExtension = [&](const ArmTrajectory& trajectory, const Grasp& grasp, double tip_rad) {
    double clearance = clearanceOf(grasp.bearing, grasp.ik.joints, grasp, tip_rad);
    const double t_ext = trajectory.stageStart(ArmStage::Extend);
    for (double t = std::max(t_ext, 0.0); t_ext >= 0.0 && t < trajectory.duration(); t += 0.05) {
      const ArmVector p = trajectory.sample(t).position;
      clearance = std::min(clearance, clearanceOf(p[kArmCabin], armJointsOf(p), grasp, tip_rad));
    }
    return clearance;
  };
  // The trajectory to one grasp candidate.
  auto build = [&](const Grasp& grasp) -> ArmPlanResult {
    ArmPlanResult res;
    const double bearing = grasp.bearing;
    // Cabin faces the tree, turned the way round checked above (turn0, to the bearing at
    // the grasp height; a grasp raised on a leaning stem faces it a little off that).
    const double cabin_final = cabin_yaw_rad + turn0 + wrapAngle(bearing - (cabin_yaw_rad + turn0));
    res.cabin_turn_rad = std::abs(cabin_final - cabin_yaw_rad) > 1e-3 ? cabin_final - cabin_yaw_rad : 0.0;
    res.grasp_height_m = grasp.h;
    const double grasp_z = grasp.z;
    const double grasp_r = grasp.r;
    const machine::ArmIkSolution& grasp_ik = grasp.ik;

    // ---- waypoints ----
    std::vector<ArmVector> q;
    std::vector<ArmStage> stage;  // stage of the segment ending at knot k (k >= 1)
    std::vector<double> min_h;    // average-speed duration of that segment
    std::vector<bool> stop;       // zero velocity at the knot
    const ArmVector q0 = armVector(cabin_yaw_rad, current);
    q.push_back(q0);
    stage.push_back(ArmStage::Retract);
    min_h.push_back(0.0);
    stop.push_back(true);

    ArmVector retract = q0;
    retract[kArmBoom] = c.retract_boom_rad;
    retract[kArmDipper] = c.retract_dipper_rad;
    retract[kArmTelescope] = c.retract_telescope_m;
    retract[kArmGripperYaw] = 0.0;  // gripper faces along the cabin (and so the tree after the turn)
    if ((retract - q0).cwiseAbs().maxCoeff() > c.retract_tolerance) {
      const double lin = (gripperAt(retract) - gripperAt(q0)).norm() / c.linear_speed_mps;
      const double ang = std::abs(retract[kArmGripperYaw] - q0[kArmGripperYaw]) / c.angular_speed_radps;
      q.push_back(retract);
      stage.push_back(ArmStage::Retract);
      min_h.push_back(std::max({lin, ang, 0.5}));
      stop.push_back(true);
    }
    if (std::abs(cabin_final - cabin_yaw_rad) > 1e-3) {
      ArmVector turned = q.back();
      turned[kArmCabin] = cabin_final;
      q.push_back(turned);
      stage.push_back(ArmStage::Turn);
      min_h.push_back(std::max(std::abs(cabin_final - cabin_yaw_rad) / c.angular_speed_radps, 0.5));
      stop.push_back(true);
    }
    // Extension: straight lines in the cabin plane, retracted gripper -> pre-grasp (outside
    // the trunk at grasp height) -> grasp, each solved with the analytic IK.
    const std::size_t keep_before_extension = q.size();
    const Eigen::Vector3d g0 = gripperAt(q.back());
    const Eigen::Vector2d p_start(g0.x(), g0.z());
    const Eigen::Vector2d p_grasp(grasp_r, grasp_z);
    res.grasp_offset_m = grasp.axis_r - grasp_r;
    const Eigen::Vector2d p_pre(grasp.axis_r - trunk_radius_m - c.approach_clearance_m, grasp_z);
    const double t_start = q.back()[kArmTelescope];
    const double t_final = grasp_ik.joints.telescope_m;
    const double len1 = (p_pre - p_start).norm();
    const double len2 = (p_grasp - p_pre).norm();
    const double total = len1 + len2;
    auto addLine = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b, double s_before, double speed,
                       bool last_leg) -> bool {
      const double len = (b - a).norm();
      const int n = std::max(1, static_cast<int>(std::ceil(len / c.waypoint_spacing_m)));
      for (int i = 1; i <= n; ++i) {
        const double f = static_cast<double>(i) / n;
        const Eigen::Vector2d p = a + f * (b - a);
        const double s = (s_before + f * len) / std::max(total, 1e-9);
        const Eigen::Vector3d target(p.x() * std::cos(bearing), p.x() * std::sin(bearing), p.y());
        const machine::ArmIkSolution ik = grasp_kin_.armIk(target, bearing, t_start + s * (t_final - t_start));
        if (ik.status != machine::IkStatus::Ok) {
          res.status = ik.status == machine::IkStatus::JointLimit ? ArmPlanStatus::JointLimit : ArmPlanStatus::OutOfReach;
          res.reason = "extension waypoint at r = " + std::to_string(p.x()) + " m, z = " + std::to_string(p.y()) +
                       " m is not reachable within the joint and cylinder limits";
          return false;
        }
        ArmVector v = armVector(cabin_final, ik.joints);
        v[kArmGripperYaw] = 0.0;
        // Two consecutive waypoints far apart in joint space mean an IK branch switch.
        if ((v - q.back()).segment<3>(kArmBoom).cwiseAbs().maxCoeff() > 0.6) {
          res.status = ArmPlanStatus::JointLimit;
          res.reason = "the extension needs an arm branch switch at r = " + std::to_string(p.x()) + " m";
          return false;
        }
        q.push_back(v);
        stage.push_back(ArmStage::Extend);
        min_h.push_back(std::max(len / n / speed, 0.2));
        stop.push_back(last_leg && i == n);
      }
      return true;
    };
    const ArmPlanResult before_extension = res;
    if (!addLine(p_start, p_pre, 0.0, c.linear_speed_mps, false)) {
      // The straight line from the retracted gripper to the pre-grasp point can cross the
      // region near the cabin that no elbow-down arm reaches (a tree standing higher than the
      // machine: the line runs high and close; measured on the mission eval, r = 2.7 m,
      // z = 2.45 m). Both ends are reachable, so the first leg is then interpolated in joint
      // space instead (box limits on the joints and monotonic cylinder lengths keep every
      // intermediate configuration within limits); the approach to the trunk stays straight.
      const ArmPlanResult line_failure = res;
      q.resize(keep_before_extension);
      stage.resize(keep_before_extension);
      min_h.resize(keep_before_extension);
      stop.resize(keep_before_extension);
      const Eigen::Vector3d pre_target(p_pre.x() * std::cos(bearing), p_pre.x() * std::sin(bearing), p_pre.y());
      const machine::ArmIkSolution pre_ik =
          grasp_kin_.armIk(pre_target, bearing, t_start + len1 / std::max(total, 1e-9) * (t_final - t_start));
      if (pre_ik.status != machine::IkStatus::Ok) {
        ArmPlanResult pre_failure = line_failure;
        pre_failure.reason = "the pre-grasp point at r = " + std::to_string(p_pre.x()) + " m, z = " +
                             std::to_string(p_pre.y()) + " m (" + std::to_string(c.approach_clearance_m) +
                             " m outside the trunk) is not reachable within the joint and cylinder limits";
        return pre_failure;
      }
      ArmVector v_pre = armVector(cabin_final, pre_ik.joints);
      v_pre[kArmGripperYaw] = 0.0;
      const ArmVector v_from = q.back();
      const double len = (gripperAt(v_pre) - gripperAt(v_from)).norm();
      const int n = std::max(1, static_cast<int>(std::ceil(len / c.waypoint_spacing_m)));
      for (int i = 1; i <= n; ++i) {
        const ArmVector v = v_from + (static_cast<double>(i) / n) * (v_pre - v_from);
        q.push_back(v);
        stage.push_back(ArmStage::Extend);
        min_h.push_back(std::max(len / n / c.linear_speed_mps, 0.2));
        stop.push_back(false);
      }
      res = before_extension;
    }
    if (!addLine(p_pre, p_grasp, len1, c.approach_speed_mps, true)) return res;
    stop.back() = true;

    // ---- time scaling: stretch segments until every limit holds ----
    const std::size_t nseg = q.size() - 1;
    std::vector<double> h(nseg);
    for (std::size_t s = 0; s < nseg; ++s) h[s] = min_h[s + 1];
    const machine::CylinderConfig* cyl[3] = {&kc.boom_cylinder, &kc.dipper_cylinder, &kc.telescope_cylinder};
    const double f = c.limit_fraction;
    std::vector<ArmVector> m;
    for (int iter = 0; iter < 60; ++iter) {
      m = tangents(q, h, stop);
      bool all_ok = true;
      for (std::size_t s = 0; s < nseg; ++s) {
        SegmentRatios r;
        for (int i = 0; i <= 16; ++i) {
          const double u = i / 16.0;
          const double u2 = u * u;
          const ArmVector pos = (2 * u2 * u - 3 * u2 + 1) * q[s] + (u2 * u - 2 * u2 + u) * h[s] * m[s] +
                                (-2 * u2 * u + 3 * u2) * q[s + 1] + (u2 * u - u2) * h[s] * m[s + 1];
          const ArmVector vel = ((6 * u2 - 6 * u) * q[s] + (3 * u2 - 4 * u + 1) * h[s] * m[s] +
                                 (-6 * u2 + 6 * u) * q[s + 1] + (3 * u2 - 2 * u) * h[s] * m[s + 1]) /
                                h[s];
          const ArmVector acc = hermiteAccel(q[s], m[s], q[s + 1], m[s + 1], h[s], u);
          const Eigen::Vector3d qd = vel.segment<3>(kArmBoom);
          for (int j = 0; j < 3; ++j)
            r.velocity =
                std::max(r.velocity, std::abs(cyl[j]->lengthRate(pos[1 + j]) * qd[j]) / (f * cyl[j]->max_speed_mps));
          r.velocity = std::max(r.velocity, kin_.armFlow(armJointsOf(pos), qd) / (f * kc.pump_flow_max_m3ps));
          r.velocity = std::max(r.velocity, std::abs(vel[kArmCabin]) / (f * kc.cabin_yaw_rate_radps));
          r.velocity = std::max(r.velocity, std::abs(vel[kArmGripperYaw]) / c.gripper_yaw_rate_max_radps);
          r.acceleration = std::max(r.acceleration, std::abs(acc[kArmCabin]) / c.cabin_accel_max_radps2);
          r.acceleration = std::max(r.acceleration, acc.segment<3>(kArmBoom).cwiseAbs().maxCoeff() / c.arm_accel_max);
        }
        const double scale = std::max(r.velocity, std::sqrt(r.acceleration));
        if (scale > 1.0) {
          all_ok = false;
          h[s] *= std::min(scale, 4.0) * 1.01;
        }
      }
      if (all_ok) break;
      if (iter == 59) {
        res.status = ArmPlanStatus::JointLimit;
        res.reason = "time scaling did not converge within the cylinder and flow limits";
        return res;
      }
    }
    std::vector<double> times(q.size(), 0.0);
    for (std::size_t s = 0; s < nseg; ++s) times[s + 1] = times[s] + h[s];
    std::vector<ArmStage> seg_stage(stage.begin() + 1, stage.end());
    res.trajectory = ArmTrajectory(std::move(times), q, m, std::move(seg_stage));
    for (const ArmVector& v : q) res.waypoints.push_back(kin_.gripperInBase(v[kArmCabin], armJointsOf(v)));
    res.grasp_pose = res.waypoints.back();
    res.stem_clearance_m = alongExtension(res.trajectory, grasp, c.tipping_margin_rad);
    res.status = ArmPlanStatus::Ok;
    return res;
  };

  // The first candidate (lowest, telescope nearest the preferred) whose arm keeps the
  // clearance at the grasp and through the extension; else the one that keeps the most.
  std::optional<ArmPlanResult> first_failure;
  std::optional<ArmPlanResult> best;
  const Grasp* best_grasp = nullptr;
  auto consider = [&](const Grasp& g) -> bool {
    ArmPlanResult r = build(g);
    if (!r.ok()) {
      if (!first_failure) first_failure = r;
      return false;
    }
    const bool clear = r.stem_clearance_m >= c.stem_clearance_m;
    if (!best || r.stem_clearance_m > best->stem_clearance_m) {
      best = std::move(r);
      best_grasp = &g;
    }
    return clear;
  };
  // A grasp raised on a leaning stem faces it a little off bearing0: its own turn is checked
  // as it is made (the arm in the pose at the turn's start), unless it is the one checked.
  auto turnChecked = [&](const ArmPlanResult& r) -> ArmPlanResult {
    if (obstacles.checker == nullptr || std::abs(r.cabin_turn_rad - turn0) <= 1e-9) return r;
    const double t_turn = r.trajectory.stageStart(ArmStage::Turn);
    const ArmVector from = t_turn >= 0.0 ? r.trajectory.sample(t_turn).position : q_turn;
    const SwingCheck check = obstacles.checker->checkSwing(kin_, *base3, armJointsOf(from), cabin_yaw_rad,
                                                           r.cabin_turn_rad, target_stem, obstacles.clearance_m);
    if (check.free) return r;
    ArmPlanResult blocked;
    blocked.status = ArmPlanStatus::Collision;
    blocked.reason = "the cabin's turn to the grasp is blocked: " + check.describe();
    return blocked;
  };
  int built = 0;
  for (const Grasp& g : grasps) {
    if (g.clearance < c.stem_clearance_m) continue;
    if (consider(g)) return turnChecked(*best);
    if (++built >= 8) break;
  }
  if (!best) {
    // No grasp keeps the clearance where the arm stops: the one whose arm stays farthest.
    const auto most = std::max_element(grasps.begin(), grasps.end(),
                                       [](const Grasp& a, const Grasp& b) { return a.clearance < b.clearance; });
    consider(*most);
  }
  if (!best) return *first_failure;
  // Refused when a link's surface would enter the stem as it stands (not tipped): its axis
  // nearer the stem's surface than the link's radius, anywhere on the extension or at the
  // grasp (sampled as alongExtension() samples it); the margins are what the grasp keeps
  // where it can.
  LinkClearance worst;
  {
    const Eigen::Vector3d at = axisAt(best_grasp->h);
    auto touch = [&](double cabin, const machine::ArmJoints& q) {
      const LinkClearance l = linkClearance(kc, c.gripper_zone_m, cabin, q, at, axis, trunk_radius_m);
      if (l.surface_m < worst.surface_m) worst = l;
    };
    touch(best_grasp->bearing, best_grasp->ik.joints);
    const ArmTrajectory& tr = best->trajectory;
    const double t_ext = tr.stageStart(ArmStage::Extend);
    for (double t = std::max(t_ext, 0.0); t_ext >= 0.0 && t < tr.duration(); t += 0.05) {
      const ArmVector p = tr.sample(t).position;
      touch(p[kArmCabin], armJointsOf(p));
    }
  }
  if (worst.surface_m < 0.0) {
    ArmPlanResult blocked;
    blocked.status = ArmPlanStatus::Collision;
    char buf[320];
    std::snprintf(buf, sizeof(buf),
                  "the arm behind the gripper would meet the stem: at best the %s's surface %.3f m inside the %.3f m "
                  "radius stem (its axis %.3f m from the stem's surface, its radius %.2f m; grasp heights %.2f-%.2f m, "
                  "every telescope extension)",
                  worst.link, -worst.surface_m, trunk_radius_m, worst.axis_m, worst.radius_m, c.grasp_height_m,
                  c.grasp_height_max_m);
    blocked.reason = buf;
    return blocked;
  }
  return turnChecked(*best);
}

}  // namespace sylva::planning
