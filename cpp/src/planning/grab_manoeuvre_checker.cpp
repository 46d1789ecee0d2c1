#include "sylva/planning/grab_manoeuvre_checker.hpp"

#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/capsule.h>
#include <fcl/geometry/shape/cylinder.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

#include "sylva/core/error.hpp"

namespace sylva::planning {

void GrabCheckConfig::validate() const {
  require(std::isfinite(turn_step_rad) && turn_step_rad > 0.0 && turn_step_rad < M_PI,
          "GrabCheckConfig.turn_step_rad must be in (0, pi)");
  require(std::isfinite(terrain_cell_m) && terrain_cell_m > 0.0, "GrabCheckConfig.terrain_cell_m must be > 0");
  require(std::isfinite(terrain_margin_m) && terrain_margin_m >= 0.0, "GrabCheckConfig.terrain_margin_m must be >= 0");
  require(std::isfinite(arm_thickness_m) && arm_thickness_m > 0.0, "GrabCheckConfig.arm_thickness_m must be > 0");
  require(std::isfinite(target_match_radius_m) && target_match_radius_m >= 0.0,
          "GrabCheckConfig.target_match_radius_m must be >= 0");
  require(std::isfinite(boom_radius_m) && boom_radius_m > 0.0, "GrabCheckConfig.boom_radius_m must be > 0");
  require(std::isfinite(dipper_radius_m) && dipper_radius_m > 0.0, "GrabCheckConfig.dipper_radius_m must be > 0");
  require(std::isfinite(gripper_radius_m) && gripper_radius_m > 0.0, "GrabCheckConfig.gripper_radius_m must be > 0");
}

std::string SwingCheck::describe() const {
  if (free) return "free";
  std::ostringstream os;
  os.precision(3);
  if (terrain) {
    os << "the " << part << " meets the terrain column at (" << trunk.position.x() << ", " << trunk.position.y()
       << ") (top " << trunk.base_z_m << " m, " << trunk_distance_m << " m from the slewing axis) at cabin yaw "
       << blocked_yaw_rad << " rad";
    return os.str();
  }
  os << "the " << part << " touches the trunk at (" << trunk.position.x() << ", " << trunk.position.y()
     << ") (radius " << trunk.radius_m << " m, " << trunk_distance_m << " m from the slewing axis) at cabin yaw "
     << blocked_yaw_rad << " rad";
  return os.str();
}

namespace {
struct Column {
  Eigen::Vector2d centre;
  double top_z;
};
}  // namespace

struct GrabManoeuvreChecker::Impl {
  machine::MachineModel model;
  GrabCheckConfig config;
  std::vector<Trunk> trunks;
  std::vector<std::shared_ptr<fcl::Cylinderd>> trunk_shapes;
  std::vector<Column> terrain;  // coarse terrain columns
  std::shared_ptr<fcl::Boxd> terrain_box;
  const mapping::GridMap* terrain_map = nullptr;
  double cell = 0.5;

  double groundAt(const Eigen::Vector2d& p) const {
    if (!terrain_map) return 0.0;
    const float z = terrain_map->atPosition(config.elevation_layer, p);
    return std::isfinite(z) ? static_cast<double>(z) : 0.0;
  }
};

GrabManoeuvreChecker::GrabManoeuvreChecker(const machine::MachineModel& model, std::vector<Trunk> trunks,
                                           const mapping::GridMap* terrain, const GrabCheckConfig& config)
    : impl_(std::make_unique<Impl>()) {
  model.validate();
  config.validate();
  impl_->model = model;
  impl_->config = config;
  for (const Trunk& t : trunks) {
    require(t.position.allFinite() && std::isfinite(t.radius_m) && t.radius_m > 0.0 && std::isfinite(t.height_m) &&
                t.height_m > 0.0 && std::isfinite(t.base_z_m),
            "GrabManoeuvreChecker: every trunk needs a finite position, radius > 0 and height > 0");
    impl_->trunk_shapes.push_back(std::make_shared<fcl::Cylinderd>(t.radius_m, t.height_m));
  }
  impl_->trunks = std::move(trunks);
  if (terrain != nullptr) {
    require(terrain->has(config.elevation_layer),
            "GrabManoeuvreChecker: terrain map has no layer '" + config.elevation_layer + "'");
    impl_->terrain_map = terrain;
    // Coarse columns: the highest cell of each terrain_cell_m block (conservative).
    const double cell = std::max(config.terrain_cell_m, terrain->resolution());
    impl_->cell = cell;
    const auto step = std::max(1, static_cast<int>(std::lround(cell / terrain->resolution())));
    const mapping::Layer& z = terrain->get(config.elevation_layer);
    for (int by = 0; by < terrain->cellsY(); by += step) {
      for (int bx = 0; bx < terrain->cellsX(); bx += step) {
        float top = -std::numeric_limits<float>::infinity();
        for (int iy = by; iy < std::min(by + step, terrain->cellsY()); ++iy) {
          for (int ix = bx; ix < std::min(bx + step, terrain->cellsX()); ++ix) {
            const float v = z(iy, ix);
            if (std::isfinite(v)) top = std::max(top, v);
          }
        }
        if (!std::isfinite(top)) continue;
        const Eigen::Vector2d lo = terrain->position(mapping::CellIndex(bx, by)) -
                                   Eigen::Vector2d::Constant(0.5 * terrain->resolution());
        impl_->terrain.push_back({lo + Eigen::Vector2d::Constant(0.5 * step * terrain->resolution()),
                                  static_cast<double>(top)});
      }
    }
    impl_->terrain_box = std::make_shared<fcl::Boxd>(step * terrain->resolution(), step * terrain->resolution(), 1.0);
  }
}

GrabManoeuvreChecker::~GrabManoeuvreChecker() = default;

std::size_t GrabManoeuvreChecker::trunkCount() const { return impl_->trunks.size(); }

namespace {
fcl::Transform3d makeTransform(const Eigen::Vector3d& t, double yaw) {
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  tf.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  tf.translation() = t;
  return tf;
}
bool collide(const fcl::CollisionObjectd& a, const fcl::CollisionObjectd& b) {
  fcl::CollisionRequestd request;
  fcl::CollisionResultd result;
  return fcl::collide(&a, &b, request, result) > 0;
}
}  // namespace

namespace {
/// The index in `trunks` of the target's trunk: within target_match_radius_m of its expected
/// position, the nearest in position plus (when known) radius; trunks.size() if none.
std::size_t targetTrunk(const std::vector<Trunk>& trunks, const TargetStem& target, const GrabCheckConfig& c) {
  std::size_t best = trunks.size();
  if (!target.position.allFinite()) return best;
  double nearest = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < trunks.size(); ++i) {
    const double d = (trunks[i].position - target.position).norm();
    if (d > c.target_match_radius_m) continue;
    const double score = d + (std::isfinite(target.radius_m) ? std::abs(trunks[i].radius_m - target.radius_m) : 0.0);
    if (score >= nearest) continue;
    nearest = score;
    best = i;
  }
  return best;
}

/// The trunks near a manoeuvre from `b` within `influence`, without the target's trunk (the
/// swing check) or, `whole_disc`, without every trunk within target_match_radius_m of the
/// target (isFree(): its extended arm is a slab 1.2 m wide, the open jaws' width and a margin,
/// which the target's close neighbours touch where the real arm does not: alley 0.3 seed 1's t3,
/// refused by it, grabbed without a contact when the disc was left out).
/// `indices`, if given, receives the index in `trunks` of each obstacle.
std::vector<fcl::CollisionObjectd> trunksNear(const std::vector<Trunk>& trunks,
                                              const std::vector<std::shared_ptr<fcl::Cylinderd>>& shapes,
                                              const Eigen::Vector2d& b, const TargetStem& target, double influence,
                                              const GrabCheckConfig& config, bool whole_disc,
                                              std::vector<std::size_t>* indices = nullptr) {
  std::vector<fcl::CollisionObjectd> obstacles;
  const std::size_t skip = targetTrunk(trunks, target, config);
  for (std::size_t i = 0; i < trunks.size(); ++i) {
    const Trunk& t = trunks[i];
    if (i == skip) continue;
    if (whole_disc && target.position.allFinite() && (t.position - target.position).norm() <= config.target_match_radius_m)
      continue;
    if ((t.position - b).norm() > influence + t.radius_m) continue;
    obstacles.emplace_back(shapes[i], makeTransform({t.position.x(), t.position.y(), t.base_z_m + 0.5 * t.height_m}, 0.0));
    if (indices != nullptr) indices->push_back(i);
  }
  return obstacles;
}
}  // namespace

struct GrabManoeuvreChecker::Turn {
  // 1) the cabin body (rotation-invariant cylinder) and 2) the turn with the arm retracted,
  // sampled every turn_step_rad from the chassis-relative yaw `from` through `turn`, both
  // grown by `clearance` (the arm box ahead and to both sides). `obstacles[i]` is trunk
  // `index[i]`; the first pose that touches one is named in the result.
  static SwingCheck check(const Impl& m, const Pose2& base, double from, double turn, double clearance,
                          const std::vector<fcl::CollisionObjectd>& obstacles, const std::vector<std::size_t>& index) {
    const machine::MachineModel& mm = m.model;
    const Eigen::Vector2d b = base.translation();
    const double ground = m.groundAt(b);
    const double cabin_h = mm.cabin_top_height_m - mm.cabin_bottom_height_m;
    SwingCheck result;
    const auto block = [&](const char* part, double yaw, std::size_t i) {
      result.free = false;
      result.part = part;
      result.blocked_yaw_rad = yaw;
      result.trunk = m.trunks[index[i]];
      result.trunk_distance_m = (result.trunk.position - b).norm();
      return result;
    };
    auto cabin = std::make_shared<fcl::Cylinderd>(mm.cabin_swing_radius_m + clearance, cabin_h);
    const fcl::CollisionObjectd cabin_obj(
        cabin, makeTransform({b.x(), b.y(), ground + mm.cabin_bottom_height_m + 0.5 * cabin_h}, 0.0));
    result.poses = 1;
    for (std::size_t i = 0; i < obstacles.size(); ++i) {
      if (collide(cabin_obj, obstacles[i])) return block("cabin's swing circle", from, i);
    }
    const double reach = mm.arm_retracted_reach_m + clearance;
    auto retracted = std::make_shared<fcl::Boxd>(reach, mm.arm_slab_width_m + 2.0 * clearance, cabin_h);
    const auto steps = static_cast<int>(std::ceil(std::abs(turn) / m.config.turn_step_rad));
    for (int s = 0; s <= steps; ++s) {
      const double rel = from + (steps == 0 ? 0.0 : turn * s / steps);
      const double yaw = base.yaw_rad + rel;
      const Eigen::Vector2d c = b + 0.5 * reach * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
      const fcl::CollisionObjectd arm(retracted,
                                      makeTransform({c.x(), c.y(), ground + mm.cabin_bottom_height_m + 0.5 * cabin_h}, yaw));
      result.poses = s + 1;
      for (std::size_t i = 0; i < obstacles.size(); ++i) {
        if (collide(arm, obstacles[i])) return block("retracted arm's box", rel, i);
      }
    }
    return result;
  }
};

namespace {
/// A link of the arm as a capsule from `a` to `b` in the cabin frame (the base frame turned
/// by the cabin yaw).
struct Part {
  const char* name;
  std::shared_ptr<fcl::CollisionGeometryd> grown;  // radius + clearance
  std::shared_ptr<fcl::CollisionGeometryd> bare;   // radius only
  Eigen::Isometry3d in_cabin = Eigen::Isometry3d::Identity();  // shape frame (z along the part) in the cabin frame
};

/// The cabin's body: the box of HeapKinematicsConfig's cabin_body_* in the cabin frame, grown
/// by `clearance` on every side.
Part cabinPart(const machine::HeapKinematicsConfig& k, double clearance) {
  const Eigen::Vector3d size(k.cabin_body_length_m, k.cabin_body_width_m, k.cabin_body_height_m);
  const Eigen::Vector3d grown = size + Eigen::Vector3d::Constant(2.0 * clearance);
  Part p{"cabin", std::make_shared<fcl::Boxd>(grown.x(), grown.y(), grown.z()),
         std::make_shared<fcl::Boxd>(size.x(), size.y(), size.z())};
  p.in_cabin.translation() = Eigen::Vector3d(k.cabin_body_x_m, 0.0, k.cabin_body_bottom_z_m + 0.5 * k.cabin_body_height_m);
  return p;
}

Part capsulePart(const char* name, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius, double clearance) {
  const Eigen::Vector3d d = b - a;
  const double len = std::max(d.norm(), 1e-3);
  Part p{name, std::make_shared<fcl::Capsuled>(radius + clearance, len), std::make_shared<fcl::Capsuled>(radius, len)};
  p.in_cabin.translation() = 0.5 * (a + b);
  if (d.norm() > 1e-9) p.in_cabin.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), d).toRotationMatrix();
  return p;
}
}  // namespace

SwingCheck GrabManoeuvreChecker::checkSwing(const machine::HeapKinematics& kinematics, const Pose3& base_in_map,
                                            const machine::ArmJoints& arm, double from_yaw_rad, double turn_rad,
                                            const TargetStem& target, double clearance_m) const {
  require(std::isfinite(from_yaw_rad) && std::isfinite(turn_rad),
          "GrabManoeuvreChecker::checkSwing: the cabin yaw and the turn must be finite");
  require(std::isfinite(clearance_m) && clearance_m >= 0.0, "GrabManoeuvreChecker::checkSwing: clearance_m must be >= 0");
  require(base_in_map.translation.allFinite() && base_in_map.rotation.coeffs().allFinite(),
          "GrabManoeuvreChecker::checkSwing: base_in_map must be finite");
  require(std::isfinite(arm.boom_rad) && std::isfinite(arm.dipper_rad) && std::isfinite(arm.telescope_m),
          "GrabManoeuvreChecker::checkSwing: the arm joints must be finite");
  const Impl& m = *impl_;
  const machine::HeapKinematicsConfig& k = kinematics.config();
  const GrabCheckConfig& c = m.config;
  // The arm in its cabin x-z plane (HeapKinematics' chain): pivot, boom tip, arm tip, gripper.
  const Eigen::Vector3d pivot(k.boom_pivot_x_m, 0.0, k.boom_pivot_z_m);
  const double a12 = arm.boom_rad + arm.dipper_rad;
  const Eigen::Vector3d elbow = pivot + k.boom_length_m * Eigen::Vector3d(std::cos(arm.boom_rad), 0.0, std::sin(arm.boom_rad));
  const Eigen::Vector3d tip = elbow + (k.dipper_length_m + arm.telescope_m) * Eigen::Vector3d(std::cos(a12), 0.0, std::sin(a12));
  const Eigen::Vector3d gripper = tip - Eigen::Vector3d(0.0, 0.0, k.gripper_drop_m);
  // The open jaws: a sphere of half the jaws' span about the gripper point (against a
  // standing trunk, the disc HeapKinematics::armOutline measures the retracted arm's reach
  // with: 2.90 m ahead, 0.45 m aside). The jaws are open through every swing the mission
  // makes (the grab's turn tracks with them open; the scans and retracts after a release
  // hold them open), so they are tested always: the gripper's 0.25 m capsule alone let a
  // turn pass a trunk the open jaws cleared by 0.02 m.
  const double jaws_radius = 0.5 * k.gripper_jaw_span_m;
  const std::array<Part, 5> parts = {cabinPart(k, clearance_m),
                                     capsulePart("boom", pivot, elbow, c.boom_radius_m, clearance_m),
                                     capsulePart("dipper", elbow, tip, c.dipper_radius_m, clearance_m),
                                     capsulePart("gripper", tip, gripper, c.gripper_radius_m, clearance_m),
                                     capsulePart("open jaws", gripper, gripper, jaws_radius, clearance_m)};
  // The trunks within reach: a point r from the slewing axis and h above the base origin
  // is at most r + |h| sin(tilt) from the base in the map's horizontal, at any cabin yaw.
  const double thickest = std::max({c.boom_radius_m, c.dipper_radius_m, c.gripper_radius_m, jaws_radius});
  const double thinnest = std::min({c.boom_radius_m, c.dipper_radius_m, c.gripper_radius_m});
  const Eigen::Vector3d up = base_in_map.rotation * Eigen::Vector3d::UnitZ();
  const double sin_tilt = up.head<2>().norm();
  double reach = 0.0;
  double radial = 0.0;  // the farthest from the slewing axis: how far a point moves per radian of swing
  for (const Eigen::Vector3d& e : {pivot, elbow, tip, gripper}) {
    const double r = std::abs(e.x()) + thickest;
    reach = std::max(reach, r + (std::abs(e.z()) + thickest) * sin_tilt);
    radial = std::max(radial, r);
  }
  const double cabin_top = std::max(std::abs(k.cabin_body_bottom_z_m), std::abs(k.cabin_body_bottom_z_m + k.cabin_body_height_m));
  for (double sx : {-0.5, 0.5}) {
    const double r = std::hypot(k.cabin_body_x_m + sx * k.cabin_body_length_m, 0.5 * k.cabin_body_width_m);
    reach = std::max(reach, r + cabin_top * sin_tilt);
    radial = std::max(radial, r);
  }
  std::vector<std::size_t> index;
  const Eigen::Vector2d b = base_in_map.translation.head<2>();
  const auto obstacles = trunksNear(m.trunks, m.trunk_shapes, b, target, reach + clearance_m, c, false, &index);
  SwingCheck result;
  if (obstacles.empty()) return result;

  const Eigen::Isometry3d base = base_in_map.isometry();
  // Samples no further apart than half the thinnest link's radius at the farthest point, and
  // never more than turn_step_rad.
  const double step = std::min(c.turn_step_rad, 0.5 * (thinnest + clearance_m) / radial);
  const auto steps = static_cast<int>(std::ceil(std::abs(turn_rad) / step));
  const auto placed = [](const Part& part, const Eigen::Isometry3d& cabin_in_map) {
    const Eigen::Isometry3d pose = cabin_in_map * part.in_cabin;
    fcl::Transform3d tf = fcl::Transform3d::Identity();
    tf.linear() = pose.linear();
    tf.translation() = pose.translation();
    return tf;
  };
  const auto touches = [&](const Part& part, const Eigen::Isometry3d& cabin_in_map, std::size_t i) {
    const fcl::CollisionObjectd obj(part.grown, placed(part, cabin_in_map));
    return collide(obj, obstacles[i]);
  };
  // The bare part's distance to trunk i (<= 0 where they touch).
  const auto distance = [&](const Part& part, const Eigen::Isometry3d& cabin_in_map, std::size_t i) {
    const fcl::CollisionObjectd obj(part.bare, placed(part, cabin_in_map));
    fcl::DistanceRequestd request;
    fcl::DistanceResultd out;
    fcl::distance(&obj, &obstacles[i], request, out);
    return out.min_distance;
  };
  const auto block = [&](const Part& part, double yaw, std::size_t i) {
    result.free = false;
    result.part = part.name;
    result.blocked_yaw_rad = yaw;
    result.trunk = m.trunks[index[i]];
    result.trunk_distance_m = (result.trunk.position - b).norm();
  };
  // A trunk the grown parts touch where the machine stands already: each part must keep at
  // least its distance at the start (or the clearance, if it stood farther), so a swing
  // towards it is refused at once, away from it allowed. A part touching it bare is
  // blocked where it stands.
  const Eigen::Isometry3d cabin_at_start = base * Eigen::AngleAxisd(from_yaw_rad, Eigen::Vector3d::UnitZ());
  constexpr double kDistanceNoiseM = 1e-4;  // the distance solver's noise between two samples (m)
  std::vector<std::array<double, 5>> keep(obstacles.size());  // per trunk and part (near trunks only)
  std::vector<char> near(obstacles.size(), 0);
  result.poses = 1;
  for (std::size_t i = 0; i < obstacles.size(); ++i) {
    for (const Part& p : parts) near[i] = near[i] || touches(p, cabin_at_start, i);
    if (!near[i]) continue;
    for (std::size_t p = 0; p < parts.size(); ++p) {
      const double d = distance(parts[p], cabin_at_start, i);
      if (d <= 0.0) {
        block(parts[p], from_yaw_rad, i);
        return result;
      }
      keep[i][p] = std::min(clearance_m, d) - kDistanceNoiseM;
    }
  }
  for (int s = 0; s <= steps; ++s) {
    const double yaw = from_yaw_rad + (steps == 0 ? 0.0 : turn_rad * s / steps);
    const Eigen::Isometry3d cabin_in_map = base * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ());
    result.poses = s + 1;
    for (std::size_t p = 0; p < parts.size(); ++p) {
      for (std::size_t i = 0; i < obstacles.size(); ++i) {
        const bool hit = near[i] ? (s > 0 && distance(parts[p], cabin_in_map, i) < keep[i][p]) : touches(parts[p], cabin_in_map, i);
        if (hit) {
          block(parts[p], yaw, i);
          return result;
        }
      }
    }
  }
  return result;
}

double GrabManoeuvreChecker::freeSwing(const machine::HeapKinematics& kinematics, const Pose3& base_in_map,
                                       const machine::ArmJoints& arm, double from_yaw_rad, double to_yaw_rad,
                                       const TargetStem& target, double clearance_m, SwingCheck* blocked) const {
  require(std::isfinite(to_yaw_rad), "GrabManoeuvreChecker::freeSwing: the yaw to turn to must be finite");
  const double short_turn = wrapAngle(to_yaw_rad - from_yaw_rad);
  if (short_turn == 0.0) return 0.0;
  const SwingCheck short_way = checkSwing(kinematics, base_in_map, arm, from_yaw_rad, short_turn, target, clearance_m);
  if (short_way.free) return short_turn;
  const double long_turn = short_turn - std::copysign(2.0 * M_PI, short_turn);
  if (checkSwing(kinematics, base_in_map, arm, from_yaw_rad, long_turn, target, clearance_m).free) return long_turn;
  if (blocked != nullptr) *blocked = short_way;
  return std::numeric_limits<double>::quiet_NaN();
}

double GrabManoeuvreChecker::groundHeight(const Eigen::Vector2d& p) const {
  require(p.allFinite(), "GrabManoeuvreChecker::groundHeight: the position must be finite");
  return impl_->groundAt(p);
}

bool GrabManoeuvreChecker::isFree(const Pose2& base, const Eigen::Vector2d& target) const {
  return checkGrab(base, target).free;
}

SwingCheck GrabManoeuvreChecker::checkGrab(const Pose2& base, const Eigen::Vector2d& target) const {
  require(std::isfinite(base.x) && std::isfinite(base.y) && std::isfinite(base.yaw_rad) && target.allFinite(),
          "GrabManoeuvreChecker::checkGrab: the base pose and the target must be finite");
  const Impl& m = *impl_;
  const machine::MachineModel& mm = m.model;
  const Eigen::Vector2d b = base.translation();
  const Eigen::Vector2d delta = target - b;
  const double bearing = std::atan2(delta.y(), delta.x());
  const double influence = std::max(mm.arm_reach_m, delta.norm()) + 1.0;
  std::vector<std::size_t> index;
  const auto obstacles = trunksNear(m.trunks, m.trunk_shapes, b, TargetStem(target), influence, m.config, true, &index);
  // 1) and 2): the cabin body and the retracted arm turning the short way from the driving
  // direction (the cabin faces forward while the machine drives) to face the tree.
  const SwingCheck turn = Turn::check(m, base, 0.0, wrapAngle(bearing - base.yaw_rad), 0.0, obstacles, index);
  if (!turn.free) return turn;
  return checkExtension(base, target);
}

SwingCheck GrabManoeuvreChecker::checkExtension(const Pose2& base, const Eigen::Vector2d& target) const {
  require(std::isfinite(base.x) && std::isfinite(base.y) && std::isfinite(base.yaw_rad) && target.allFinite(),
          "GrabManoeuvreChecker::checkExtension: the base pose and the target must be finite");
  const Impl& m = *impl_;
  const machine::MachineModel& mm = m.model;
  const Eigen::Vector2d b = base.translation();
  const double ground = m.groundAt(b);
  const Eigen::Vector2d delta = target - b;
  const double dist = delta.norm();
  const double bearing = std::atan2(delta.y(), delta.x());
  const double influence = std::max(mm.arm_reach_m, dist) + 1.0;
  const double reach_len = std::max(0.1, dist - mm.arm_retracted_reach_m);
  auto extended = std::make_shared<fcl::Boxd>(reach_len, mm.arm_slab_width_m, m.config.arm_thickness_m);
  std::vector<std::size_t> index;
  const auto obstacles = trunksNear(m.trunks, m.trunk_shapes, b, TargetStem(target), influence, m.config, true, &index);
  SwingCheck result;
  result.poses = 1;
  const double yaw = wrapAngle(bearing - base.yaw_rad);
  // 3) the arm extended in its slab at grab height up to the trunk.
  const Eigen::Vector2d u(std::cos(bearing), std::sin(bearing));
  const Eigen::Vector2d c = b + (mm.arm_retracted_reach_m + 0.5 * reach_len) * u;
  const fcl::CollisionObjectd arm(extended, makeTransform({c.x(), c.y(), ground + mm.arm_height_m}, bearing));
  for (std::size_t i = 0; i < obstacles.size(); ++i) {
    if (collide(arm, obstacles[i])) {
      result.free = false;
      result.part = "extended arm's slab";
      result.blocked_yaw_rad = yaw;
      result.trunk = m.trunks[index[i]];
      result.trunk_distance_m = (result.trunk.position - b).norm();
      return result;
    }
  }
  if (m.terrain_box) {
    // Terrain columns from far below up to top + margin; only those under the slab matter.
    const double half_diag = 0.75 * m.cell;
    for (const Column& col : m.terrain) {
      const Eigen::Vector2d rel = col.centre - b;
      const double along = rel.dot(u);
      const double across = std::abs(rel.x() * u.y() - rel.y() * u.x());
      if (along < mm.arm_retracted_reach_m - half_diag || along > dist + half_diag ||
          across > 0.5 * mm.arm_slab_width_m + half_diag)
        continue;
      // Target trunk neighbourhood: the gripper reaches down there on purpose.
      if ((col.centre - target).norm() <= m.config.target_match_radius_m) continue;
      const double top = col.top_z + m.config.terrain_margin_m;
      auto box = std::make_shared<fcl::Boxd>(m.cell, m.cell, std::max(0.01, top - (ground - 50.0)));
      const fcl::CollisionObjectd column(box, makeTransform({col.centre.x(), col.centre.y(), 0.5 * (top + ground - 50.0)}, 0.0));
      if (collide(arm, column)) {
        result.free = false;
        result.part = "extended arm's slab";
        result.blocked_yaw_rad = yaw;
        result.terrain = true;
        result.trunk.position = col.centre;
        result.trunk.radius_m = 0.5 * m.cell;
        result.trunk.base_z_m = col.top_z;
        result.trunk_distance_m = rel.norm();
        return result;
      }
    }
  }
  return result;
}

}  // namespace sylva::planning
