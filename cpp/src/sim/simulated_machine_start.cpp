// The start pose is the user's: the machine stands where the config says or the model is
// refused. A machine put into a trunk or an obstacle cylinder is not moved to a free spot:
// the contact solver would throw it clear while it settles and it would start away from the
// asked pose without a word (a start 0.3 m from a 0.28 m trunk's axis came to rest 2.7 m
// away). Finding a valid start is the caller's (sylva::mission::findStartAndTargets).
#include "simulated_machine_impl.hpp"

#include <algorithm>
#include <cstring>
#include <limits>
#include <string>

#include "sylva/core/error.hpp"
#include "sylva/core/text_format.hpp"
#include "sylva/sim/start_blocked.hpp"

namespace sylva::sim {

namespace {

/// Squared distance of the point `p` to the tree's stem axis (its base position where the
/// tree has no axis points).
double squaredDistanceToStem(const TreeTruth& t, const Eigen::Vector3d& p) {
  if (t.stem_axis.size() < 2) return (p.head<2>() - t.position).squaredNorm();
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k + 1 < t.stem_axis.size(); ++k) {
    const Eigen::Vector3d a = t.stem_axis[k], ab = t.stem_axis[k + 1] - a;
    const double len2 = ab.squaredNorm();
    const double f = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    best = std::min(best, (a + f * ab - p).squaredNorm());
  }
  return best;
}

/// "tree ID at (x, y) (DBH d m)" or "obstacle ..." for a geom the model places around the
/// start; "" otherwise. A trunk geom is one segment of a stem (a described stand's stems
/// lean and sweep) or a whole generated stem: the tree named is the world's whose stem axis
/// passes nearest the geom's centre, at its base position, so the user finds it in the
/// stand's tree list (a segment's midpoint is no tree's position).
std::string blockerOf(const mjModel* m, int geom, const ForestWorld* world) {
  const char* name = mj_id2name(m, mjOBJ_GEOM, geom);
  if (!name) return "";
  const double* p = m->geom_pos + 3 * geom;
  const double r = m->geom_size[3 * geom];
  if (std::strncmp(name, "trunk", 5) == 0) {
    const TreeTruth* tree = nullptr;
    double best = std::numeric_limits<double>::infinity();
    if (world) {
      const Eigen::Vector3d c(p[0], p[1], p[2]);
      for (const auto& t : world->trees()) {
        const double d2 = squaredDistanceToStem(t, c);
        if (d2 < best) best = d2, tree = &t;
      }
    }
    if (tree)
      return format("the trunk of tree %d at (%.2f, %.2f) (DBH %.2f m)", tree->id, tree->position.x(),
                    tree->position.y(), tree->dbh_m);
    return format("the trunk at (%.2f, %.2f) (radius %.2f m)", p[0], p[1], r);
  }
  if (std::strncmp(name, "obstacle", 8) == 0)
    return format("the obstacle cylinder at (%.2f, %.2f) (radius %.2f m)", p[0], p[1], r);
  return "";
}

}  // namespace

void SimulatedMachine::Impl::checkStartClear() const {
  // d holds the contacts of the initial configuration (mj_forward ran): any between a part
  // of the machine and a trunk or obstacle is an overlap at the start.
  std::string worst_blocker, worst_part;
  double worst_depth = 0.0;
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    if (!(c.dist < 0.0)) continue;
    for (int side = 0; side < 2; ++side) {
      const int mine = side == 0 ? c.geom1 : c.geom2;
      const int other = side == 0 ? c.geom2 : c.geom1;
      if (m->body_rootid[m->geom_bodyid[mine]] != chassis_body) continue;
      const std::string blocker = blockerOf(m, other, world.get());
      if (blocker.empty() || -c.dist <= worst_depth) continue;
      worst_depth = -c.dist;
      worst_blocker = blocker;
      const char* part = mj_id2name(m, mjOBJ_BODY, m->geom_bodyid[mine]);
      worst_part = part ? part : "machine";
    }
  }
  if (worst_blocker.empty()) return;
  throw StartBlocked(format("SimulatedMachine: start (%.2f, %.2f, yaw %.2f rad) is blocked: the machine's %s "
                            "overlaps %s by %.2f m; give a start clear of the trunks and obstacles "
                            "(sylva.mission.find_start_and_targets finds one)",
                            config.start_x_m, config.start_y_m, config.start_yaw_rad, worst_part.c_str(),
                            worst_blocker.c_str(), worst_depth),
                     config.start_x_m, config.start_y_m, config.start_yaw_rad);
}

}  // namespace sylva::sim
