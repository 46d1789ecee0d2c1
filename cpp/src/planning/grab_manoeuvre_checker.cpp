#include "sylva/planning/grab_manoeuvre_checker.hpp"

#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>

#include <algorithm>
#include <cmath>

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
/// The trunks near a manoeuvre from `b` within `influence`, without the target tree.
std::vector<fcl::CollisionObjectd> trunksNear(const std::vector<Trunk>& trunks,
                                              const std::vector<std::shared_ptr<fcl::Cylinderd>>& shapes,
                                              const Eigen::Vector2d& b, const Eigen::Vector2d& target,
                                              double influence, double target_match_radius_m) {
  std::vector<fcl::CollisionObjectd> obstacles;
  for (std::size_t i = 0; i < trunks.size(); ++i) {
    const Trunk& t = trunks[i];
    if (target.allFinite() && (t.position - target).norm() <= target_match_radius_m) continue;
    if ((t.position - b).norm() > influence + t.radius_m) continue;
    obstacles.emplace_back(shapes[i], makeTransform({t.position.x(), t.position.y(), t.base_z_m + 0.5 * t.height_m}, 0.0));
  }
  return obstacles;
}
}  // namespace

struct GrabManoeuvreChecker::Turn {
  // 1) the cabin body (rotation-invariant cylinder) and 2) the turn with the arm retracted,
  // sampled every turn_step_rad from the chassis-relative yaw `from` through `turn`, both
  // grown by `clearance` (the arm box ahead and to both sides).
  static bool free(const Impl& m, const Pose2& base, double from, double turn, double clearance,
                   const std::vector<fcl::CollisionObjectd>& obstacles) {
    const machine::MachineModel& mm = m.model;
    const Eigen::Vector2d b = base.translation();
    const double ground = m.groundAt(b);
    const double cabin_h = mm.cabin_top_height_m - mm.cabin_bottom_height_m;
    auto cabin = std::make_shared<fcl::Cylinderd>(mm.cabin_swing_radius_m + clearance, cabin_h);
    const fcl::CollisionObjectd cabin_obj(
        cabin, makeTransform({b.x(), b.y(), ground + mm.cabin_bottom_height_m + 0.5 * cabin_h}, 0.0));
    for (const auto& o : obstacles) {
      if (collide(cabin_obj, o)) return false;
    }
    const double reach = mm.arm_retracted_reach_m + clearance;
    auto retracted = std::make_shared<fcl::Boxd>(reach, mm.arm_slab_width_m + 2.0 * clearance, cabin_h);
    const auto steps = static_cast<int>(std::ceil(std::abs(turn) / m.config.turn_step_rad));
    for (int s = 0; s <= steps; ++s) {
      const double yaw = base.yaw_rad + from + (steps == 0 ? 0.0 : turn * s / steps);
      const Eigen::Vector2d c = b + 0.5 * reach * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
      const fcl::CollisionObjectd arm(retracted,
                                      makeTransform({c.x(), c.y(), ground + mm.cabin_bottom_height_m + 0.5 * cabin_h}, yaw));
      for (const auto& o : obstacles) {
        if (collide(arm, o)) return false;
      }
    }
    return true;
  }
};

bool GrabManoeuvreChecker::isTurnFree(const Pose2& base, double from_yaw_rad, double turn_rad,
                                      const Eigen::Vector2d& target, double clearance_m) const {
  require(std::isfinite(from_yaw_rad) && std::isfinite(turn_rad),
          "GrabManoeuvreChecker::isTurnFree: the cabin yaw and the turn must be finite");
  require(std::isfinite(clearance_m) && clearance_m >= 0.0, "GrabManoeuvreChecker::isTurnFree: clearance_m must be >= 0");
  const Impl& m = *impl_;
  const double influence = std::max(m.model.arm_retracted_reach_m, m.model.cabin_swing_radius_m) + clearance_m + 1.0;
  const auto obstacles = trunksNear(m.trunks, m.trunk_shapes, base.translation(), target, influence,
                                    m.config.target_match_radius_m);
  return Turn::free(m, base, from_yaw_rad, turn_rad, clearance_m, obstacles);
}

double GrabManoeuvreChecker::freeTurn(const Pose2& base, double from_yaw_rad, double to_yaw_rad, double then_rad,
                                      const Eigen::Vector2d& target, double clearance_m) const {
  require(std::isfinite(to_yaw_rad) && std::isfinite(then_rad),
          "GrabManoeuvreChecker::freeTurn: the yaw to turn to and the turn after it must be finite");
  const auto free = [&](double turn) {
    return isTurnFree(base, from_yaw_rad, turn, target, clearance_m) &&
           (then_rad == 0.0 || isTurnFree(base, from_yaw_rad + turn, then_rad, target, clearance_m));
  };
  const double short_turn = wrapAngle(to_yaw_rad - from_yaw_rad);
  if (short_turn == 0.0 || free(short_turn)) return short_turn;
  const double long_turn = short_turn - std::copysign(2.0 * M_PI, short_turn);
  return free(long_turn) ? long_turn : short_turn;
}

bool GrabManoeuvreChecker::isFree(const Pose2& base, const Eigen::Vector2d& target) const {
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
  const auto obstacles = trunksNear(m.trunks, m.trunk_shapes, b, target, influence, m.config.target_match_radius_m);
  // 1) and 2): the cabin body and the retracted arm turning the short way from the driving
  // direction (the cabin faces forward while the machine drives) to face the tree.
  if (!Turn::free(m, base, 0.0, wrapAngle(bearing - base.yaw_rad), 0.0, obstacles)) return false;
  // 3) the arm extended in its slab at grab height up to the trunk.
  const Eigen::Vector2d u(std::cos(bearing), std::sin(bearing));
  const Eigen::Vector2d c = b + (mm.arm_retracted_reach_m + 0.5 * reach_len) * u;
  const fcl::CollisionObjectd arm(extended, makeTransform({c.x(), c.y(), ground + mm.arm_height_m}, bearing));
  for (const auto& o : obstacles) {
    if (collide(arm, o)) return false;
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
      if (collide(arm, column)) return false;
    }
  }
  return true;
}

}  // namespace sylva::planning
