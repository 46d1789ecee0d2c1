// SimulatedMachineConfig and SimFault: YAML fields, validation, fault kind names.
#include "simulated_machine_impl.hpp"

#include <cmath>
#include <string>

#include "sylva/core/error.hpp"

namespace sylva::sim {

void SimulatedMachineConfig::visitFields(FieldVisitor& v) {
  v.field("friction", friction);
  v.field("friction_dry", friction_dry);
  v.field("friction_wet", friction_wet);
  v.field("timestep_s", timestep_s);
  v.field("slope_deg", slope_deg);
  v.field("slope_azimuth_rad", slope_azimuth_rad);
  v.field("terrain_size_m", terrain_size_m);
  v.field("terrain_resolution_m", terrain_resolution_m);
  v.field("start_x_m", start_x_m);
  v.field("start_y_m", start_y_m);
  v.field("start_yaw_rad", start_yaw_rad);
  v.field("start_autonomous", start_autonomous);
  v.field("command_timeout_s", command_timeout_s);
  v.field("trunk_obstacles", trunk_obstacles);
  v.field("seed", seed);
  v.field("extra_cylinders", extra_cylinders);
  v.field("fault_obstacle_slots", fault_obstacle_slots);
}

void SimulatedMachineConfig::validate() const {
  const std::string n = "SimulatedMachineConfig.";
  require(friction == "dry" || friction == "wet", n + "friction must be \"dry\" or \"wet\" (got \"" + friction + "\")");
  require(std::isfinite(friction_dry) && friction_dry > 0.0, n + "friction_dry must be > 0");
  require(std::isfinite(friction_wet) && friction_wet > 0.0, n + "friction_wet must be > 0");
  require(std::isfinite(timestep_s) && timestep_s > 0.0 && timestep_s <= 0.01,
          n + "timestep_s must be in (0, 0.01] (a divisor of the 10 ms control period)");
  const double ratio = 0.01 / timestep_s;
  require(std::abs(ratio - std::round(ratio)) < 1e-6, n + "timestep_s must divide the 10 ms control period");
  require(std::isfinite(slope_deg) && std::abs(slope_deg) < 45.0, n + "slope_deg must be in (-45, 45)");
  require(std::isfinite(slope_azimuth_rad), n + "slope_azimuth_rad must be finite");
  require(std::isfinite(terrain_size_m) && terrain_size_m >= 20.0 && terrain_size_m <= 2000.0,
          n + "terrain_size_m must be in [20, 2000]");
  require(std::isfinite(terrain_resolution_m) && terrain_resolution_m >= 0.05 && terrain_resolution_m <= 2.0,
          n + "terrain_resolution_m must be in [0.05, 2]");
  require(terrain_size_m / terrain_resolution_m <= 4000.0, n + "terrain_size_m / terrain_resolution_m must be <= 4000");
  require(std::isfinite(start_x_m) && std::isfinite(start_y_m) && std::isfinite(start_yaw_rad),
          n + "start pose must be finite");
  require(std::isfinite(command_timeout_s) && command_timeout_s >= 0.01,
          n + "command_timeout_s must be >= the 10 ms control period (a command lasts at least one cycle)");
  require(extra_cylinders.size() % 4 == 0, n + "extra_cylinders must list [x, y, radius, height] groups of 4");
  for (std::size_t i = 0; i + 3 < extra_cylinders.size(); i += 4)
    require(extra_cylinders[i + 2] > 0.0 && extra_cylinders[i + 3] > 0.0,
            n + "extra_cylinders: radius and height must be > 0");
  require(fault_obstacle_slots >= 0 && fault_obstacle_slots <= 32, n + "fault_obstacle_slots must be in [0, 32]");
}

const char* toString(SimFaultKind kind) {
  switch (kind) {
    case SimFaultKind::ArmStall: return "arm_stall";
    case SimFaultKind::Obstacle: return "obstacle";
    case SimFaultKind::HiddenTree: return "hidden_tree";
    case SimFaultKind::LocalizationDropout: return "localization_dropout";
    case SimFaultKind::LocalizationJump: return "localization_jump";
  }
  return "?";
}

SimFaultKind simFaultKindFromString(const std::string& name) {
  for (auto k : {SimFaultKind::ArmStall, SimFaultKind::Obstacle, SimFaultKind::HiddenTree,
                 SimFaultKind::LocalizationDropout, SimFaultKind::LocalizationJump})
    if (name == toString(k)) return k;
  throw InvalidArgument("unknown simulator fault kind '" + name +
                        "' (arm_stall, obstacle, hidden_tree, localization_dropout, localization_jump)");
}

void SimFault::validate() const {
  const std::string n = std::string("SimFault(") + toString(kind) + ").";
  require(std::isfinite(start_s), n + "start_s must be finite");
  require(!std::isnan(duration_s) && duration_s > 0.0, n + "duration_s must be > 0 (infinity: until cleared)");
  if (kind == SimFaultKind::ArmStall) require(arm_joint >= -1 && arm_joint <= 2, n + "arm_joint must be -1 (all), 0, 1 or 2");
  if (kind == SimFaultKind::Obstacle) {
    require(position_m.allFinite(), n + "position_m must be finite");
    require(std::isfinite(radius_m) && radius_m > 0.0 && radius_m <= 5.0, n + "radius_m must be in (0, 5]");
    require(std::isfinite(height_m) && height_m > 0.0 && height_m <= 10.0, n + "height_m must be in (0, 10]");
  }
  if (kind == SimFaultKind::HiddenTree) require(tree_id >= 0, n + "tree_id must be a tree id of the world (>= 0)");
  if (kind == SimFaultKind::LocalizationJump) require(jump.allFinite(), n + "jump must be finite");
}

}  // namespace sylva::sim
