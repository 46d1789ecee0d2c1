// The start pose is the user's: the machine stands where the config says or the model is
// refused. A machine put into a trunk or an obstacle cylinder is not moved to a free spot:
// the contact solver would throw it clear while it settles and it would start away from the
// asked pose without a word (a start 0.3 m from a 0.28 m trunk's axis came to rest 2.7 m
// away). Finding a valid start is the caller's (sylva::mission::findStartAndTargets).
#include "simulated_machine_impl.hpp"

#include <cstring>
#include <sstream>
#include <string>

#include "sylva/core/error.hpp"

namespace sylva::sim {

namespace {

/// `v` with two decimals (centimetres for lengths).
std::string f2(double v) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(2);
  s << v;
  return s.str();
}

std::string xy(const double* p) { return "(" + f2(p[0]) + ", " + f2(p[1]) + ")"; }

/// "trunk ..." or "obstacle ..." for a geom the model places around the start; "" otherwise.
std::string blockerOf(const mjModel* m, int geom) {
  const char* name = mj_id2name(m, mjOBJ_GEOM, geom);
  if (!name) return "";
  const double* p = m->geom_pos + 3 * geom;
  const double r = m->geom_size[3 * geom];
  if (std::strncmp(name, "trunk", 5) == 0) return "the trunk at " + xy(p) + " (DBH " + f2(2.0 * r) + " m)";
  if (std::strncmp(name, "obstacle", 8) == 0) return "the obstacle cylinder at " + xy(p) + " (radius " + f2(r) + " m)";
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
      const std::string blocker = blockerOf(m, other);
      if (blocker.empty() || -c.dist <= worst_depth) continue;
      worst_depth = -c.dist;
      worst_blocker = blocker;
      const char* part = mj_id2name(m, mjOBJ_BODY, m->geom_bodyid[mine]);
      worst_part = part ? part : "machine";
    }
  }
  if (worst_blocker.empty()) return;
  throw InvalidArgument("SimulatedMachine: start (" + f2(config.start_x_m) + ", " + f2(config.start_y_m) + ", yaw " +
                        f2(config.start_yaw_rad) + " rad) is blocked: the machine's " + worst_part + " overlaps " +
                        worst_blocker + " by " + f2(worst_depth) +
                        " m; give a start clear of the trunks and obstacles (sylva.mission.find_start_and_targets "
                        "finds one)");
}

}  // namespace sylva::sim
