// Fault injection in the simulated machine: obstacles, arm stalls, localization jumps and
// dropouts, hidden trees; when they start and end.
#include "simulated_machine_impl.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"

namespace sylva::sim {

void SimulatedMachine::Impl::setFaultActive(int id, bool on, double now_s) {
  FaultEntry& e = faults[static_cast<std::size_t>(id)];
  if (e.active == on) return;
  e.active = on;
  if (!on) e.ended = true;
  const SimFault& f = e.fault;
  if (f.kind == SimFaultKind::Obstacle) {
    if (on) {
      for (std::size_t i = 0; i < obstacle_slots.size(); ++i)
        if (!obstacle_slots[i].used) {
          e.slot = static_cast<int>(i);
          break;
        }
      if (e.slot < 0) {  // checked at injection; all slots taken by now: the fault cannot start
        e.active = false;
        e.ended = true;
        logWarning("SimulatedMachine: no free obstacle slot for fault " + std::to_string(id));
        return;
      }
      ObstacleSlot& o = obstacle_slots[static_cast<std::size_t>(e.slot)];
      o.used = true;
      const int g = o.geom;
      const double half_h = 0.5 * f.height_m + 0.5;  // sunk 0.5 m into the ground (bumpy terrain)
      m->geom_size[3 * g] = f.radius_m;
      m->geom_size[3 * g + 1] = half_h;
      m->geom_rbound[g] = std::sqrt(f.radius_m * f.radius_m + half_h * half_h);
      m->geom_contype[g] = 1;
      d->mocap_pos[3 * o.mocap] = f.position_m.x();
      d->mocap_pos[3 * o.mocap + 1] = f.position_m.y();
      d->mocap_pos[3 * o.mocap + 2] = terrain(f.position_m.x(), f.position_m.y()) + 0.5 * f.height_m - 0.5;
    } else if (e.slot >= 0) {
      ObstacleSlot& o = obstacle_slots[static_cast<std::size_t>(e.slot)];
      o.used = false;
      m->geom_contype[o.geom] = 0;
      d->mocap_pos[3 * o.mocap + 2] -= 100.0;
      e.slot = -1;
    }
  }
  // Aggregate state of the other kinds (several faults may overlap).
  arm_stalled = {false, false, false};
  pose_jump.setZero();
  bool dropout = false;
  std::vector<int> hidden;
  for (const auto& x : faults) {
    if (!x.active) continue;
    switch (x.fault.kind) {
      case SimFaultKind::ArmStall:
        for (int j = 0; j < 3; ++j)
          if (x.fault.arm_joint < 0 || x.fault.arm_joint == j) arm_stalled[static_cast<std::size_t>(j)] = true;
        break;
      case SimFaultKind::LocalizationJump: pose_jump += x.fault.jump; break;
      case SimFaultKind::LocalizationDropout: dropout = true; break;
      case SimFaultKind::HiddenTree: hidden.push_back(x.fault.tree_id); break;
      case SimFaultKind::Obstacle: break;
    }
  }
  if (dropout && !dropout_active) frozen_pose = state.base_pose;  // the last pose reported
  dropout_active = dropout;
  if (f.kind == SimFaultKind::HiddenTree) {
    scan_world = hidden.empty() || !world ? nullptr : std::make_shared<const ForestWorld>(world->withTreesHidden(hidden));
  }
  fault_events.push_back({now_s, id, f.kind, on, f.label});
  logInfo(std::string("SimulatedMachine: fault ") + std::to_string(id) + " (" + toString(f.kind) +
          (f.label.empty() ? "" : ": " + f.label) + ") " + (on ? "starts" : "ends") + " at t = " + std::to_string(now_s) +
          " s");
}

void SimulatedMachine::Impl::updateFaults(double now_s) {
  for (std::size_t i = 0; i < faults.size(); ++i) {
    const FaultEntry& e = faults[i];
    if (e.ended) continue;
    const bool want = now_s + 1e-9 >= e.fault.start_s && now_s < e.fault.start_s + e.fault.duration_s - 1e-9;
    if (want != e.active) setFaultActive(static_cast<int>(i), want, now_s);
  }
}


int SimulatedMachine::injectFault(const SimFault& fault) {
  Impl& s = *impl_;
  fault.validate();
  if (fault.kind == SimFaultKind::HiddenTree) {
    require(s.world != nullptr, "SimulatedMachine.injectFault(hidden_tree): the machine has no ForestWorld");
    const auto& trees = s.world->trees();
    require(std::any_of(trees.begin(), trees.end(), [&](const TreeTruth& t) { return t.id == fault.tree_id; }),
            "SimulatedMachine.injectFault(hidden_tree): no tree with id " + std::to_string(fault.tree_id));
  }
  if (fault.kind == SimFaultKind::Obstacle) {
    int pending = 0;
    for (const auto& e : s.faults)
      if (e.fault.kind == SimFaultKind::Obstacle && !e.ended) ++pending;
    require(pending < static_cast<int>(s.obstacle_slots.size()),
            "SimulatedMachine.injectFault(obstacle): all " + std::to_string(s.obstacle_slots.size()) +
                " obstacle slots are in use (SimulatedMachineConfig.fault_obstacle_slots)");
  }
  Impl::FaultEntry e;
  e.fault = fault;
  s.faults.push_back(e);
  const int id = static_cast<int>(s.faults.size()) - 1;
  s.updateFaults(s.d->time);  // a fault due now takes effect at once (visible from the next cycle's state)
  return id;
}

void SimulatedMachine::clearFault(int fault_id) {
  Impl& s = *impl_;
  require(fault_id >= 0 && fault_id < static_cast<int>(s.faults.size()),
          "SimulatedMachine.clearFault: unknown fault id " + std::to_string(fault_id));
  auto& e = s.faults[static_cast<std::size_t>(fault_id)];
  if (e.active) s.setFaultActive(fault_id, false, s.d->time);
  e.ended = true;
}

void SimulatedMachine::clearFaults() {
  for (int i = 0; i < static_cast<int>(impl_->faults.size()); ++i) clearFault(i);
}

std::vector<int> SimulatedMachine::activeFaults() const {
  std::vector<int> ids;
  for (std::size_t i = 0; i < impl_->faults.size(); ++i)
    if (impl_->faults[i].active) ids.push_back(static_cast<int>(i));
  return ids;
}

const SimFault& SimulatedMachine::fault(int fault_id) const {
  require(fault_id >= 0 && fault_id < static_cast<int>(impl_->faults.size()),
          "SimulatedMachine.fault: unknown fault id " + std::to_string(fault_id));
  return impl_->faults[static_cast<std::size_t>(fault_id)].fault;
}

std::vector<SimFaultEvent> SimulatedMachine::faultEvents() const { return impl_->fault_events; }

}  // namespace sylva::sim
