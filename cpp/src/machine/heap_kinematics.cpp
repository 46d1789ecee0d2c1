#include "sylva/machine/heap_kinematics.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "sylva/core/error.hpp"
#include "sylva/core/text_format.hpp"
#include "sylva/machine/machine_model.hpp"

namespace sylva::machine {

namespace {
int legIndex(Leg leg) { return static_cast<int>(leg); }
bool isFront(Leg leg) { return leg == Leg::LeftFront || leg == Leg::RightFront; }
const char* legName(Leg leg) {
  static const char* names[kLegCount] = {"left front", "right front", "left rear", "right rear"};
  return names[legIndex(leg)];
}

/// Tolerance (m) of the footprint test: a tyre flush with the footprint's edge is inside.
constexpr double kFlushM = 1e-9;

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

/// Whether the segments ab and cd cross at a point inside both (touching does not count).
bool segmentsCross(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                   const Eigen::Vector2d& d) {
  const double d1 = cross(b - a, c - a), d2 = cross(b - a, d - a);
  const double d3 = cross(d - c, a - c), d4 = cross(d - c, b - c);
  const double tol = kFlushM * std::max(1.0, (b - a).norm() * (d - c).norm());
  return ((d1 > tol && d2 < -tol) || (d1 < -tol && d2 > tol)) && ((d3 > tol && d4 < -tol) || (d3 < -tol && d4 > tol));
}

/// How far (m) the convex polygon `inner` reaches out of the simple polygon `outer`: 0 when
/// it lies inside (edges may touch), else the largest distance of a vertex of `inner` outside
/// `outer`, or a small positive value when only an edge of `outer` cuts into it.
double reachOutside(const Polygon2& inner, const Polygon2& outer) {
  double out = 0.0;
  for (const auto& p : inner.vertices())
    if (!outer.contains(p)) out = std::max(out, outer.distanceToBoundary(p));
  if (out > kFlushM) return out;
  const auto& iv = inner.vertices();
  const auto& ov = outer.vertices();
  for (std::size_t i = 0; i < ov.size(); ++i) {
    const Eigen::Vector2d& c = ov[i];
    const Eigen::Vector2d& d = ov[(i + 1) % ov.size()];
    // A vertex of `outer` strictly inside `inner` (a notch), or an edge of `outer` across one of `inner`.
    if (inner.contains(c) && inner.distanceToBoundary(c) > kFlushM) return std::max(kFlushM, inner.distanceToBoundary(c));
    for (std::size_t j = 0; j < iv.size(); ++j)
      if (segmentsCross(iv[j], iv[(j + 1) % iv.size()], c, d)) return 2.0 * kFlushM;
  }
  return 0.0;
}
}  // namespace

HeapKinematicsConfig HeapKinematicsConfig::fromYaml(const std::string& path) {
  return fromYamlText(readTextFile(path), path);
}
HeapKinematicsConfig HeapKinematicsConfig::fromYamlText(const std::string& text, const std::string& source) {
  // One file describes the machine (config/machines/heap.yaml): the planning geometry
  // (MachineModel keys, read and checked here but kept by MachineModel::fromYaml) and a
  // `kinematics:` section with these fields. A flat file of kinematic keys only (the
  // former heap_kinematics.yaml layout) loads too; the section wins if both are given.
  HeapKinematicsConfig config;
  MachineModel geometry;
  loadYamlFields(text, source, [&](FieldVisitor& v) {
    config.visitFields(v);
    geometry.visitFields(v);
    v.section(kMachineFileKinematicsSection, [&config](FieldVisitor& sub) { config.visitFields(sub); });
  });
  geometry.validate();
  config.validate();
  const HeapKinematics kinematics(config);
  requireFootprintsHoldTyres(geometry, kinematics, source);
  requireRetractedArmInFootprint(geometry, kinematics, source);
  return config;
}
std::string HeapKinematicsConfig::toYaml() const { return configToYaml(*this); }

void HeapKinematicsConfig::visitFields(FieldVisitor& v) {
  v.field("chassis_mass_kg", chassis_mass_kg);
  v.field("cabin_mass_kg", cabin_mass_kg);
  v.field("arm_mass_kg", arm_mass_kg);
  v.field("leg_mass_kg", leg_mass_kg);
  v.field("wheel_mass_kg", wheel_mass_kg);
  v.field("chassis_inertia_kgm2", chassis_inertia_kgm2);
  v.field("leg_mount_xyz", leg_mount_xyz);
  v.field("leg_length_m", leg_length_m);
  v.field("wheel_radius_m", wheel_radius_m);
  v.field("wheel_width_m", wheel_width_m);
  v.field("front_flexion_neutral_rad", front_flexion_neutral_rad);
  v.field("rear_flexion_neutral_rad", rear_flexion_neutral_rad);
  v.field("flexion_min_rad", flexion_min_rad);
  v.field("flexion_max_rad", flexion_max_rad);
  v.field("abduction_limit_rad", abduction_limit_rad);
  v.field("steering_limit_rad", steering_limit_rad);
  v.field("steering_rate_radps", steering_rate_radps);
  v.field("max_speed_mps", max_speed_mps);
  v.field("max_accel_mps2", max_accel_mps2);
  v.field("flexion_lever_m", flexion_lever_m);
  v.field("flexion_max_force_n", flexion_max_force_n);
  v.field("cabin_yaw_rate_radps", cabin_yaw_rate_radps);
  v.field("cabin_body_x_m", cabin_body_x_m);
  v.field("cabin_body_length_m", cabin_body_length_m);
  v.field("cabin_body_width_m", cabin_body_width_m);
  v.field("cabin_body_bottom_z_m", cabin_body_bottom_z_m);
  v.field("cabin_body_height_m", cabin_body_height_m);
  v.field("boom_pivot_x_m", boom_pivot_x_m);
  v.field("boom_pivot_z_m", boom_pivot_z_m);
  v.field("boom_length_m", boom_length_m);
  v.field("dipper_length_m", dipper_length_m);
  v.field("telescope_max_m", telescope_max_m);
  v.field("gripper_drop_m", gripper_drop_m);
  v.field("boom_min_rad", boom_min_rad);
  v.field("boom_max_rad", boom_max_rad);
  v.field("dipper_min_rad", dipper_min_rad);
  v.field("dipper_max_rad", dipper_max_rad);
  v.field("gripper_yaw_limit_rad", gripper_yaw_limit_rad);
  v.field("gripper_jaw_span_m", gripper_jaw_span_m);
  v.field("gripper_close_time_s", gripper_close_time_s);
  v.field("gripper_jaw_zone_m", gripper_jaw_zone_m);
  v.field("boom_radius_m", boom_radius_m);
  v.field("dipper_radius_m", dipper_radius_m);
  v.field("telescope_radius_m", telescope_radius_m);
  v.field("gripper_radius_m", gripper_radius_m);
  v.field("retract_boom_rad", retract_boom_rad);
  v.field("retract_dipper_rad", retract_dipper_rad);
  v.field("retract_telescope_m", retract_telescope_m);
  v.nested("boom_cylinder", boom_cylinder);
  v.nested("dipper_cylinder", dipper_cylinder);
  v.nested("telescope_cylinder", telescope_cylinder);
  v.field("pump_flow_max_m3ps", pump_flow_max_m3ps);
  v.nested("steering_actuator", steering_actuator);
  v.nested("arm_actuator", arm_actuator);
  v.nested("cabin_actuator", cabin_actuator);
  v.field("control_rate_hz", control_rate_hz);
}

void HeapKinematicsConfig::validate() const {
  const std::string n = "HeapKinematicsConfig.";
  auto positive = [&](double value, const char* field) {
    require(std::isfinite(value) && value > 0.0,
            n + field + " must be finite and > 0 (got " + std::to_string(value) + ")");
  };
  positive(chassis_mass_kg, "chassis_mass_kg");
  positive(cabin_mass_kg, "cabin_mass_kg");
  positive(arm_mass_kg, "arm_mass_kg");
  positive(leg_mass_kg, "leg_mass_kg");
  positive(wheel_mass_kg, "wheel_mass_kg");
  require(chassis_inertia_kgm2.size() == 3, n + "chassis_inertia_kgm2 needs 3 values (ixx, iyy, izz)");
  for (double i : chassis_inertia_kgm2) positive(i, "chassis_inertia_kgm2");
  require(leg_mount_xyz.size() == 12, n + "leg_mount_xyz needs 12 values (x, y, z of LF, RF, LR, RR), got " +
                                          std::to_string(leg_mount_xyz.size()));
  for (double c : leg_mount_xyz) require(std::isfinite(c), n + "leg_mount_xyz must be finite");
  require(leg_mount_xyz[0] > 0 && leg_mount_xyz[3] > 0 && leg_mount_xyz[6] < 0 && leg_mount_xyz[9] < 0,
          n + "leg_mount_xyz: front legs need x > 0 and rear legs x < 0");
  require(leg_mount_xyz[1] > 0 && leg_mount_xyz[7] > 0 && leg_mount_xyz[4] < 0 && leg_mount_xyz[10] < 0,
          n + "leg_mount_xyz: left legs need y > 0 and right legs y < 0");
  positive(leg_length_m, "leg_length_m");
  positive(wheel_radius_m, "wheel_radius_m");
  positive(wheel_width_m, "wheel_width_m");
  require(flexion_min_rad < flexion_max_rad, n + "flexion_min_rad must be < flexion_max_rad");
  require(front_flexion_neutral_rad >= flexion_min_rad && front_flexion_neutral_rad <= flexion_max_rad,
          n + "front_flexion_neutral_rad must lie within the flexion limits");
  require(rear_flexion_neutral_rad >= flexion_min_rad && rear_flexion_neutral_rad <= flexion_max_rad,
          n + "rear_flexion_neutral_rad must lie within the flexion limits");
  positive(abduction_limit_rad, "abduction_limit_rad");
  require(std::isfinite(steering_limit_rad) && steering_limit_rad > 0.0 && steering_limit_rad < 1.5,
          n + "steering_limit_rad must be in (0, 1.5)");
  positive(steering_rate_radps, "steering_rate_radps");
  positive(max_speed_mps, "max_speed_mps");
  positive(max_accel_mps2, "max_accel_mps2");
  positive(flexion_lever_m, "flexion_lever_m");
  positive(flexion_max_force_n, "flexion_max_force_n");
  positive(cabin_yaw_rate_radps, "cabin_yaw_rate_radps");
  require(std::isfinite(cabin_body_x_m), n + "cabin_body_x_m must be finite");
  positive(cabin_body_length_m, "cabin_body_length_m");
  positive(cabin_body_width_m, "cabin_body_width_m");
  require(std::isfinite(cabin_body_bottom_z_m), n + "cabin_body_bottom_z_m must be finite");
  positive(cabin_body_height_m, "cabin_body_height_m");
  positive(boom_length_m, "boom_length_m");
  positive(dipper_length_m, "dipper_length_m");
  positive(telescope_max_m, "telescope_max_m");
  require(std::isfinite(gripper_drop_m) && gripper_drop_m >= 0.0, n + "gripper_drop_m must be >= 0");
  require(boom_min_rad < boom_max_rad, n + "boom_min_rad must be < boom_max_rad");
  require(dipper_min_rad < dipper_max_rad, n + "dipper_min_rad must be < dipper_max_rad");
  positive(gripper_yaw_limit_rad, "gripper_yaw_limit_rad");
  positive(gripper_jaw_span_m, "gripper_jaw_span_m");
  positive(gripper_close_time_s, "gripper_close_time_s");
  require(std::isfinite(gripper_jaw_zone_m) && gripper_jaw_zone_m > 0.0 && gripper_jaw_zone_m < dipper_length_m,
          n + "gripper_jaw_zone_m must be > 0 and < dipper_length_m (" + std::to_string(dipper_length_m) +
              "): the jaw zone is the dipper's last part (got " + std::to_string(gripper_jaw_zone_m) + ")");
  positive(boom_radius_m, "boom_radius_m");
  positive(dipper_radius_m, "dipper_radius_m");
  positive(telescope_radius_m, "telescope_radius_m");
  positive(gripper_radius_m, "gripper_radius_m");
  require(std::isfinite(retract_boom_rad) && std::isfinite(retract_dipper_rad) && std::isfinite(retract_telescope_m),
          n + "retract_boom_rad, retract_dipper_rad and retract_telescope_m must be finite");
  boom_cylinder.validate(n + "boom_cylinder");
  dipper_cylinder.validate(n + "dipper_cylinder");
  telescope_cylinder.validate(n + "telescope_cylinder");
  require(telescope_cylinder.linear(), n + "telescope_cylinder must be linear (lever_a_m = 0)");
  positive(pump_flow_max_m3ps, "pump_flow_max_m3ps");
  steering_actuator.validate(n + "steering_actuator");
  arm_actuator.validate(n + "arm_actuator");
  cabin_actuator.validate(n + "cabin_actuator");
  require(control_rate_hz > 0 && control_rate_hz <= 1000, n + "control_rate_hz must be in (0, 1000]");
}

HeapKinematics::HeapKinematics(const HeapKinematicsConfig& config) : config_(config) {
  config_.validate();
  const ArmJoints r = retractPose();
  require(armJointsWithinLimits(r),
          format("HeapKinematicsConfig: the retracted arm (retract_boom_rad %.3f, retract_dipper_rad %.3f, "
                 "retract_telescope_m %.3f) violates a joint or cylinder limit",
                 r.boom_rad, r.dipper_rad, r.telescope_m));
}

ArmJoints HeapKinematics::retractPose() const {
  ArmJoints q;
  q.boom_rad = config_.retract_boom_rad;
  q.dipper_rad = config_.retract_dipper_rad;
  q.telescope_m = config_.retract_telescope_m;
  q.gripper_yaw_rad = 0.0;
  return q;
}

ArmOutline HeapKinematics::armOutline(const ArmJoints& q) const {
  // The chain of gripperInCabin in the cabin's x-z plane; only x matters from above.
  const auto& c = config_;
  const double a1 = q.boom_rad, a12 = q.boom_rad + q.dipper_rad;
  const double pivot = c.boom_pivot_x_m;
  const double elbow = pivot + c.boom_length_m * std::cos(a1);
  const double dipper_end = elbow + c.dipper_length_m * std::cos(a12);
  const double tip = elbow + (c.dipper_length_m + q.telescope_m) * std::cos(a12);  // the gripper hangs below it
  ArmOutline o;
  o.ahead_m = -std::numeric_limits<double>::infinity();
  o.behind_m = std::numeric_limits<double>::infinity();
  const auto part = [&o](const char* name, double x0, double x1, double radius) {
    const double hi = std::max(x0, x1) + radius, lo = std::min(x0, x1) - radius;
    if (hi > o.ahead_m) o.ahead_m = hi, o.farthest_part = name;
    o.behind_m = std::min(o.behind_m, lo);
    o.half_width_m = std::max(o.half_width_m, radius);
  };
  part("boom", pivot, elbow, c.boom_radius_m);
  part("dipper", elbow, dipper_end, c.dipper_radius_m);
  part("telescope", elbow, tip, c.telescope_radius_m);
  part("gripper", tip, tip, c.gripper_radius_m);
  part("open jaws", tip, tip, 0.5 * c.gripper_jaw_span_m);
  return o;
}

Eigen::Vector3d HeapKinematics::hip(Leg leg) const {
  const auto i = static_cast<std::size_t>(3 * legIndex(leg));
  return {config_.leg_mount_xyz[i], config_.leg_mount_xyz[i + 1], config_.leg_mount_xyz[i + 2]};
}

double HeapKinematics::neutralFlexion(Leg leg) const {
  return isFront(leg) ? config_.front_flexion_neutral_rad : config_.rear_flexion_neutral_rad;
}

Eigen::Vector3d HeapKinematics::wheelCenter(Leg leg, double f, double a) const {
  const double l = config_.leg_length_m;
  return hip(leg) + l * Eigen::Vector3d(-std::sin(f), std::cos(f) * std::sin(a), -std::cos(f) * std::cos(a));
}

Eigen::Vector3d HeapKinematics::contactPoint(Leg leg, double f, double a) const {
  return wheelCenter(leg, f, a) - Eigen::Vector3d(0.0, 0.0, config_.wheel_radius_m);
}

bool HeapKinematics::legIk(Leg leg, const Eigen::Vector3d& wheel_center, double& f, double& a) const {
  const Eigen::Vector3d d = wheel_center - hip(leg);
  const double norm = d.norm();
  if (!(norm > 1e-9)) {
    f = neutralFlexion(leg);
    a = 0.0;
    return false;
  }
  const Eigen::Vector3d u = d / norm;  // the leg length is fixed: only the direction counts
  f = std::asin(std::clamp(-u.x(), -1.0, 1.0));
  a = std::atan2(u.y(), -u.z());
  bool ok = true;
  if (f < config_.flexion_min_rad || f > config_.flexion_max_rad) ok = false;
  if (std::abs(a) > config_.abduction_limit_rad) ok = false;
  f = std::clamp(f, config_.flexion_min_rad, config_.flexion_max_rad);
  a = std::clamp(a, -config_.abduction_limit_rad, config_.abduction_limit_rad);
  return ok;
}

double HeapKinematics::flexionForHipHeight(Leg leg, double hip_height_m) const {
  const double c = std::clamp((hip_height_m - config_.wheel_radius_m) / config_.leg_length_m, 0.0, 1.0);
  const double mag = std::acos(c);
  const double f = neutralFlexion(leg) < 0.0 ? -mag : mag;
  return std::clamp(f, config_.flexion_min_rad, config_.flexion_max_rad);
}

double HeapKinematics::verticalForceFromTorque(Leg leg, double f, double torque_nm) const {
  const double dx = wheelCenter(leg, f).x() - hip(leg).x();
  if (std::abs(dx) < 1e-6) return 0.0;  // leg vertical: flexion torque carries no vertical load
  return torque_nm / dx;
}

double HeapKinematics::torqueFromVerticalForce(Leg leg, double f, double force_n) const {
  // Static balance of the leg: tau_act + (r x f)_y = 0 with r = contact - hip, f = (0, 0, Fz).
  const double dx = wheelCenter(leg, f).x() - hip(leg).x();
  return dx * force_n;
}

std::array<Eigen::Vector2d, kLegCount> HeapKinematics::neutralContactsXy() const {
  std::array<Eigen::Vector2d, kLegCount> out;
  for (int i = 0; i < kLegCount; ++i) {
    const Leg leg = static_cast<Leg>(i);
    out[static_cast<std::size_t>(i)] = contactPoint(leg, neutralFlexion(leg)).head<2>();
  }
  return out;
}

Polygon2 HeapKinematics::tyreOutline(Leg leg, double flexion_rad, double steering_rad) const {
  const Eigen::Vector2d c = wheelCenter(leg, flexion_rad).head<2>();
  const Eigen::Vector2d along(std::cos(steering_rad), std::sin(steering_rad));
  const Eigen::Vector2d across(-along.y(), along.x());
  const Eigen::Vector2d a = config_.wheel_radius_m * along;
  const Eigen::Vector2d b = 0.5 * config_.wheel_width_m * across;
  return Polygon2({c + a - b, c + a + b, c - a + b, c - a - b});
}

void requireFootprintsHoldTyres(const MachineModel& model, const HeapKinematics& kinematics, const std::string& source) {
  const HeapKinematicsConfig& k = kinematics.config();
  const std::string prefix = source.empty() ? "" : source + ": ";
  // Where the tyres reach, for the message.
  double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min, y_max = 0.0;
  for (int i = 0; i < kLegCount; ++i) {
    const Leg leg = static_cast<Leg>(i);
    const Polygon2 tyre = kinematics.tyreOutline(leg, kinematics.neutralFlexion(leg));  // kept alive: vertices() is a reference
    for (const auto& p : tyre.vertices()) {
      x_min = std::min(x_min, p.x());
      x_max = std::max(x_max, p.x());
      y_max = std::max(y_max, std::abs(p.y()));
    }
  }
  const std::pair<const char*, Polygon2> footprints[] = {{"path_footprint_xy", model.pathFootprint()},
                                                         {"approach_footprint_xy", model.approachFootprint()}};
  for (const auto& [field, footprint] : footprints) {
    for (int i = 0; i < kLegCount; ++i) {
      const Leg leg = static_cast<Leg>(i);
      const double f = kinematics.neutralFlexion(leg);
      const double out = reachOutside(kinematics.tyreOutline(leg, f), footprint);
      if (out <= kFlushM) continue;
      Eigen::Vector2d lo, hi;
      footprint.boundingBox(lo, hi);
      throw InvalidArgument(format(
          "%sMachineModel.%s (x %.2f to %.2f m, y %.2f to %.2f m) does not contain the tyre of the %s leg: it "
          "reaches %.3f m past the footprint. The tyres, %.2f m in diameter (kinematics.wheel_radius_m %.3f) and "
          "%.2f m wide (kinematics.wheel_width_m) at the wheel centres that kinematics.leg_mount_xyz, leg_length_m "
          "and the neutral flexions (front_flexion_neutral_rad %.2f, rear_flexion_neutral_rad %.2f) give, reach x "
          "%.2f to %.2f m and |y| %.2f m with the wheels straight: the planner would plan for a machine narrower or "
          "shorter than the one that drives; widen or lengthen the footprint, or correct the kinematics",
          prefix.c_str(), field, lo.x(), hi.x(), lo.y(), hi.y(), legName(leg), out, 2.0 * k.wheel_radius_m,
          k.wheel_radius_m, k.wheel_width_m, k.front_flexion_neutral_rad, k.rear_flexion_neutral_rad, x_min, x_max,
          y_max));
    }
  }
}

void requireRetractedArmInFootprint(const MachineModel& model, const HeapKinematics& kinematics,
                                    const std::string& source) {
  const HeapKinematicsConfig& k = kinematics.config();
  const std::string prefix = source.empty() ? "" : source + ": ";
  const ArmOutline arm = kinematics.armOutline(kinematics.retractPose());
  const std::string pose = format(
      "the retracted arm (kinematics.retract_boom_rad %.3f, retract_dipper_rad %.3f, retract_telescope_m %.3f) "
      "reaches %.3f m ahead of the slewing axis (its %s; the links' radii, the gripper's and the open jaws' "
      "kinematics.gripper_jaw_span_m %.2f / 2 included) and %.3f m to either side",
      k.retract_boom_rad, k.retract_dipper_rad, k.retract_telescope_m, arm.ahead_m, arm.farthest_part.c_str(),
      k.gripper_jaw_span_m, arm.half_width_m);
  const Polygon2 footprint = model.pathFootprint();
  const Polygon2 outline({Eigen::Vector2d(arm.behind_m, -arm.half_width_m), Eigen::Vector2d(arm.ahead_m, -arm.half_width_m),
                          Eigen::Vector2d(arm.ahead_m, arm.half_width_m), Eigen::Vector2d(arm.behind_m, arm.half_width_m)});
  const double out = reachOutside(outline, footprint);
  if (out > kFlushM) {
    Eigen::Vector2d lo, hi;
    footprint.boundingBox(lo, hi);
    throw InvalidArgument(format(
        "%sMachineModel.path_footprint_xy (x %.2f to %.2f m, y %.2f to %.2f m) does not contain the retracted arm: %s, "
        "%.3f m past the footprint. The machine starts, drives and swings with the arm retracted: the planner's "
        "start and path would let it meet trunks; fold the arm closer (the retract_* keys) or lengthen the footprint",
        prefix.c_str(), lo.x(), hi.x(), lo.y(), hi.y(), pose.c_str(), out));
  }
  // arm_retracted_reach_m is a figure written in the machine file, to the cm or rounded up;
  // the grab manoeuvre check turns a box that long plus the swing clearance
  // (HarvestMissionConfig::swing_clearance_m, 0.2 m). A value 5 cm short still leaves the real
  // arm three quarters of that clearance; 5 cm long refuses poses by about the map's stem
  // position error (a few cm). Farther off, the file describes another arm than its kinematics.
  constexpr double kReachToleranceM = 0.05;
  if (!(std::abs(model.arm_retracted_reach_m - arm.ahead_m) <= kReachToleranceM))
    throw InvalidArgument(format(
        "%sMachineModel.arm_retracted_reach_m (%.3f m) disagrees with the kinematics: %s. The grab manoeuvre "
        "check turns the cabin with an arm that long; set arm_retracted_reach_m to %.2f (within %.2f m) or change "
        "the retract pose",
        prefix.c_str(), model.arm_retracted_reach_m, pose.c_str(), std::ceil(arm.ahead_m * 100.0 - 1e-6) / 100.0,
        kReachToleranceM));
}

Eigen::Vector3d HeapKinematics::gripperInCabin(const ArmJoints& q) const {
  const double a1 = q.boom_rad;
  const double a12 = q.boom_rad + q.dipper_rad;
  const double outer = config_.dipper_length_m + q.telescope_m;
  const double r = config_.boom_pivot_x_m + config_.boom_length_m * std::cos(a1) + outer * std::cos(a12);
  const double z = config_.boom_pivot_z_m + config_.boom_length_m * std::sin(a1) + outer * std::sin(a12) -
                   config_.gripper_drop_m;
  return {r, 0.0, z};
}

Pose3 HeapKinematics::gripperInBase(double cabin_yaw_rad, const ArmJoints& q) const {
  const Eigen::Vector3d p = gripperInCabin(q);
  const Eigen::AngleAxisd cabin(cabin_yaw_rad, Eigen::Vector3d::UnitZ());
  return Pose3::fromRpy(cabin * p, 0.0, 0.0, wrapAngle(cabin_yaw_rad + q.gripper_yaw_rad));
}

Eigen::Matrix<double, 2, 3> HeapKinematics::armJacobian(const ArmJoints& q) const {
  const double a1 = q.boom_rad;
  const double a12 = q.boom_rad + q.dipper_rad;
  const double lb = config_.boom_length_m;
  const double lo = config_.dipper_length_m + q.telescope_m;
  Eigen::Matrix<double, 2, 3> j;
  j << -lb * std::sin(a1) - lo * std::sin(a12), -lo * std::sin(a12), std::cos(a12),
      lb * std::cos(a1) + lo * std::cos(a12), lo * std::cos(a12), std::sin(a12);
  return j;
}

double HeapKinematics::stretchedReach(double gripper_height_m) const {
  const auto& c = config_;
  const double l = c.boom_length_m + c.dipper_length_m + c.telescope_max_m;
  const double z_rel = gripper_height_m + c.gripper_drop_m - c.boom_pivot_z_m;
  if (!std::isfinite(z_rel) || std::abs(z_rel) > l) return 0.0;
  return c.boom_pivot_x_m + std::sqrt(l * l - z_rel * z_rel);
}

bool HeapKinematics::armJointsWithinLimits(const ArmJoints& q, double tol) const {
  const auto& c = config_;
  if (q.boom_rad < c.boom_min_rad - tol || q.boom_rad > c.boom_max_rad + tol) return false;
  if (q.dipper_rad < c.dipper_min_rad - tol || q.dipper_rad > c.dipper_max_rad + tol) return false;
  if (q.telescope_m < -tol || q.telescope_m > c.telescope_max_m + tol) return false;
  if (std::abs(q.gripper_yaw_rad) > c.gripper_yaw_limit_rad + tol) return false;
  const Eigen::Vector3d l = cylinderLengths(q);
  const CylinderConfig* cyl[3] = {&c.boom_cylinder, &c.dipper_cylinder, &c.telescope_cylinder};
  for (int i = 0; i < 3; ++i) {
    if (l[i] < cyl[i]->stroke_min_m - tol || l[i] > cyl[i]->stroke_max_m + tol) return false;
  }
  return true;
}

Eigen::Vector3d HeapKinematics::cylinderLengths(const ArmJoints& q) const {
  return {config_.boom_cylinder.length(q.boom_rad), config_.dipper_cylinder.length(q.dipper_rad),
          config_.telescope_cylinder.length(q.telescope_m)};
}

double HeapKinematics::armFlow(const ArmJoints& q, const Eigen::Vector3d& qdot) const {
  return config_.boom_cylinder.flow(q.boom_rad, qdot[0]) + config_.dipper_cylinder.flow(q.dipper_rad, qdot[1]) +
         config_.telescope_cylinder.flow(q.telescope_m, qdot[2]);
}

ArmIkSolution HeapKinematics::armIk(const Eigen::Vector3d& target, double gripper_world_yaw_rad,
                                    double preferred_telescope_m) const {
  ArmIkSolution best;
  const double horizontal = std::hypot(target.x(), target.y());
  best.cabin_yaw_rad = horizontal > 1e-9 ? std::atan2(target.y(), target.x()) : 0.0;
  const double r = horizontal - config_.boom_pivot_x_m;
  const double z = target.z() + config_.gripper_drop_m - config_.boom_pivot_z_m;
  const double dist = std::hypot(r, z);
  const double lb = config_.boom_length_m;
  // Scan telescope extensions from the preferred one outwards: the first that gives a
  // two-link solution within every joint and cylinder limit wins (closest to preferred).
  const int steps = 60;
  const double tmax = config_.telescope_max_m;
  const double t0 = std::clamp(preferred_telescope_m, 0.0, tmax);
  bool reachable = false;
  // The scan's grid need not contain the stroke ends; they come last (the fully extended
  // telescope is the only solution at the edge of the reach).
  for (int k = 0; k <= 2 * steps + 2; ++k) {
    const double offset = (k % 2 == 0 ? 1.0 : -1.0) * tmax * static_cast<double>((k + 1) / 2) / steps;
    const double t = k == 2 * steps + 1 ? tmax : k == 2 * steps + 2 ? 0.0 : t0 + offset;
    if (t < -1e-12 || t > tmax + 1e-12) continue;
    const double lo = config_.dipper_length_m + t;
    const double c2 = (dist * dist - lb * lb - lo * lo) / (2.0 * lb * lo);
    if (c2 < -1.0 || c2 > 1.0) continue;
    reachable = true;
    // Elbow down: the dipper folds downwards relative to the boom (q2 <= 0).
    const double q2 = -std::acos(c2);
    const double q1 = std::atan2(z, r) - std::atan2(lo * std::sin(q2), lb + lo * std::cos(q2));
    ArmJoints q;
    q.boom_rad = q1;
    q.dipper_rad = q2;
    q.telescope_m = std::clamp(t, 0.0, tmax);
    q.gripper_yaw_rad = wrapAngle(gripper_world_yaw_rad - best.cabin_yaw_rad);
    if (armJointsWithinLimits(q, 1e-9)) {
      best.joints = q;
      best.status = IkStatus::Ok;
      return best;
    }
    if (best.status == IkStatus::OutOfReach) best.joints = q;
    best.status = IkStatus::JointLimit;
  }
  if (!reachable) best.status = IkStatus::OutOfReach;
  return best;
}

}  // namespace sylva::machine
