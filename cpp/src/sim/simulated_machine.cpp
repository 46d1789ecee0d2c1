// MuJoCo model of HEAP and the Machine interface over it. See simulated_machine.hpp.
#include "sylva/sim/simulated_machine.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <deque>
#include <limits>
#include <map>
#include <mutex>
#include <sstream>

#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/machine/hydraulics.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/lidar.hpp"
#include "sylva/sim/primitives.hpp"

namespace sylva::sim {

using machine::kLegCount;
using machine::Leg;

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

namespace {

constexpr double kControlPeriodS = 0.01;  // paper Sec. 4.1: 100 Hz
/// Last stretch of the dipper and telescope (m) that does not collide with trunks: the
/// gripper link and the open jaws, which close around the trunk (see the collision groups).
/// The model has no rotator link beside the trunk: the dipper runs straight to the tip above
/// the grasp point, so at 0.7 m its folded end met a 0.5 m DBH trunk at 4.5 m reach and the
/// gripper stopped 7 cm short (measured); 1.2 m covers the steepest dipper at grasp height.
constexpr double kJawZoneM = 1.2;
const char* kLegNames[kLegCount] = {"lf", "rf", "lr", "rr"};

std::string num(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}
std::string vec3(double a, double b, double c) { return num(a) + " " + num(b) + " " + num(c); }

struct SensorMount {
  std::string id;
  LidarModel model;
  Pose3 in_cabin;  ///< sensor pose in the cabin frame (cabin frame = base frame at cabin yaw 0)
};

// Per-joint controller gains (P on position or velocity, the joint damping is implicit in MuJoCo).
struct JointIds {
  int qpos = -1;
  int dof = -1;
  int act = -1;
};

}  // namespace

struct SimulatedMachine::Impl {
  SimulatedMachineConfig config;
  machine::HeapKinematics kin;
  std::shared_ptr<const ForestWorld> world;
  std::string xml;
  mjModel* m = nullptr;
  mjData* d = nullptr;
  int substeps = 5;
  double friction = 0.9;

  // Terrain sampling
  double plane_z0 = 0.0;
  Eigen::Vector2d slope_grad = Eigen::Vector2d::Zero();

  // Ids
  int chassis_body = -1;
  int cabin_body = -1;
  int imu_site = -1;
  std::array<JointIds, kLegCount> abd{}, flex{}, steer{}, wheel{};
  std::array<int, kLegCount> wheel_geom{};
  JointIds cabin, boom, dipper, tele, gyaw;
  int gyro_adr = -1, acc_adr = -1;

  // Actuator models (hydraulic-like)
  std::array<machine::HydraulicActuator, kLegCount> steer_act;
  machine::HydraulicActuator cabin_act;
  std::array<machine::HydraulicActuator, 3> arm_act;
  machine::HydraulicActuator gyaw_act;

  // References
  std::array<double, kLegCount> flex_hold{};
  double drive_integral = 0.0;
  double speed_ref = 0.0;
  std::array<double, 3> arm_pos_ref{};
  double cabin_vel_ref = 0.0;
  double gyaw_pos_ref = 0.0;
  double gripper_opening = 1.0;

  machine::MachineCommand cmd;
  machine::MachineMode mode = machine::MachineMode::Autonomous;
  bool operator_stop = false;
  std::uint32_t cycle_faults = 0;
  std::uint32_t sticky_faults = 0;
  std::array<double, 3> arm_vel_applied{};

  // Pose history for motion-skewed LiDAR sweeps (time, base pose, cabin yaw).
  struct PoseSample {
    double t;
    Pose3 base;
    double cabin_yaw;
  };
  std::deque<PoseSample> history;
  std::vector<SensorMount> sensors;
  std::map<std::string, double> last_scan_stamp;

  // Fault injection.
  struct FaultEntry {
    SimFault fault;
    bool active = false;
    bool ended = false;
    int slot = -1;  // obstacle slot
  };
  std::vector<FaultEntry> faults;
  std::vector<SimFaultEvent> fault_events;
  struct ObstacleSlot {
    int geom = -1;
    int mocap = -1;
    bool used = false;
  };
  std::vector<ObstacleSlot> obstacle_slots;
  std::shared_ptr<const ForestWorld> scan_world;  // world with hidden trees, or null
  Pose3 frozen_pose;
  bool dropout_active = false;
  std::array<bool, 3> arm_stalled{false, false, false};
  Eigen::Vector3d pose_jump = Eigen::Vector3d::Zero();

  mutable std::mutex mutex;
  machine::MachineState state;

  Impl(const SimulatedMachineConfig& c, const machine::HeapKinematicsConfig& k, std::shared_ptr<const ForestWorld> w)
      : config(c), kin(k), world(std::move(w)) {}
  ~Impl() {
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
  }

  double terrain(double x, double y) const {
    if (world) return world->terrainHeight(x, y);
    return plane_z0 + slope_grad.dot(Eigen::Vector2d(x - config.start_x_m, y - config.start_y_m));
  }

  void buildXml();
  void load();
  void fillHeightField(int hfield_id, double cx, double cy, double half, double zmin, double zrange);
  void settle();
  void controlSubstep();
  void updateState();
  Pose3 basePose() const;
  Pose3 sensorWorldPose(const SensorMount& s, const Pose3& base, double cabin_yaw) const;
  std::vector<Primitive> bodyPrimitives() const;
  JointIds ids(const char* joint, const char* actuator) const;
  void updateFaults(double now_s);
  void setFaultActive(int id, bool active, double now_s);
  bool isFaultGeom(int geom) const {
    for (const auto& o : obstacle_slots)
      if (o.geom == geom) return true;
    return false;
  }
};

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

void SimulatedMachine::Impl::buildXml() {
  const auto& k = kin.config();
  const double cx = config.start_x_m;
  const double cy = config.start_y_m;
  const double half = 0.5 * config.terrain_size_m;
  std::ostringstream x;
  x << "<mujoco model=\"heap\">\n"
    << "  <compiler angle=\"radian\" autolimits=\"true\"/>\n"
    // Euler with implicit joint damping; the stiff hydraulic joints rely on it.
    << "  <option timestep=\"" << num(config.timestep_s) << "\" gravity=\"0 0 -9.81\" integrator=\"Euler\""
    << " cone=\"elliptic\" impratio=\"4\"/>\n"
    << "  <size njmax=\"2000\" nconmax=\"600\"/>\n"
    << "  <default>\n"
    // Collision groups: the terrain and obstacles have contype 1, the trunks contype 2; the
    // machine's geoms have conaffinity 3 (they touch both), except the gripper and the last
    // part of the arm before it (conaffinity 1): the open jaws close AROUND a trunk, so the
    // trunk must not push the gripper off its axis (a solid sphere there kept the gripper
    // its radius plus the trunk radius away, 0.4 m).
    << "    <geom contype=\"0\" conaffinity=\"3\" condim=\"3\" friction=\"" << num(friction) << " 0.01 0.001\""
    << " solref=\"0.01 1\" solimp=\"0.95 0.99 0.001\"/>\n"
    << "    <motor ctrllimited=\"true\"/>\n"
    << "  </default>\n";
  const int n = static_cast<int>(std::ceil(config.terrain_size_m / config.terrain_resolution_m)) + 1;
  // Height range of the terrain around the start.
  double zmin = std::numeric_limits<double>::infinity();
  double zmax = -zmin;
  for (int r = 0; r < n; r += 4)
    for (int c = 0; c < n; c += 4) {
      const double h = terrain(cx - half + 2.0 * half * c / (n - 1), cy - half + 2.0 * half * r / (n - 1));
      zmin = std::min(zmin, h);
      zmax = std::max(zmax, h);
    }
  zmin -= 1.0;
  zmax += 1.0;
  x << "  <asset>\n    <hfield name=\"terrain\" nrow=\"" << n << "\" ncol=\"" << n << "\" size=\""
    << num(half) << " " << num(half) << " " << num(zmax - zmin) << " 1\"/>\n  </asset>\n";
  x << "  <worldbody>\n";
  x << "    <geom name=\"terrain\" type=\"hfield\" hfield=\"terrain\" pos=\"" << vec3(cx, cy, zmin)
    << "\" contype=\"1\" conaffinity=\"0\" friction=\"" << num(friction) << " 0.01 0.001\"/>\n";
  // Trunks (and test stumps) as static cylinders.
  int obstacle = 0;
  if (world && config.trunk_obstacles) {
    for (const auto& t : world->trees()) {
      const double r = 0.5 * t.dbh_m;
      if (std::abs(t.position.x() - cx) > half || std::abs(t.position.y() - cy) > half) continue;
      x << "    <geom name=\"trunk" << obstacle++ << "\" type=\"cylinder\" size=\"" << num(r) << " 3\" pos=\""
        << vec3(t.position.x(), t.position.y(), t.base_z + 2.0) << "\" contype=\"2\" conaffinity=\"0\"/>\n";
    }
  }
  for (std::size_t i = 0; i + 3 < config.extra_cylinders.size(); i += 4) {
    const double ox = config.extra_cylinders[i], oy = config.extra_cylinders[i + 1];
    const double r = config.extra_cylinders[i + 2], h = config.extra_cylinders[i + 3];
    x << "    <geom name=\"obstacle" << obstacle++ << "\" type=\"cylinder\" size=\"" << num(r) << " " << num(0.5 * h + 0.5)
      << "\" pos=\"" << vec3(ox, oy, terrain(ox, oy) + 0.5 * h - 0.5) << "\" contype=\"1\" conaffinity=\"0\"/>\n";
  }
  // Fault obstacles: mocap bodies parked far below the terrain, collisions off until a
  // fault moves one into place (see injectFault).
  for (int i = 0; i < config.fault_obstacle_slots; ++i) {
    x << "    <body name=\"fault_obstacle" << i << "\" mocap=\"true\" pos=\"" << vec3(cx, cy, zmin - 50.0 - 5.0 * i)
      << "\">\n      <geom name=\"fault_obstacle" << i
      << "\" type=\"cylinder\" size=\"0.5 1\" contype=\"0\" conaffinity=\"0\" mass=\"1\"/>\n    </body>\n";
  }
  // ---- chassis (free body), origin = base frame origin (ground below the slewing axis) ----
  const double yaw = config.start_yaw_rad;
  x << "    <body name=\"chassis\" pos=\"" << vec3(cx, cy, 0.0) << "\" quat=\"" << num(std::cos(0.5 * yaw)) << " 0 0 "
    << num(std::sin(0.5 * yaw)) << "\">\n"
    << "      <freejoint name=\"base\"/>\n"
    << "      <inertial pos=\"-0.1 0 1.45\" mass=\"" << num(k.chassis_mass_kg) << "\" diaginertia=\""
    << vec3(k.chassis_inertia_kgm2[0], k.chassis_inertia_kgm2[1], k.chassis_inertia_kgm2[2]) << "\"/>\n"
    << "      <geom name=\"chassis\" type=\"box\" size=\"2.3 0.95 0.35\" pos=\"-0.1 0 1.45\" mass=\"0\"/>\n"
    << "      <site name=\"imu\" pos=\"0 0 1.45\"/>\n";
  // ---- legs ----
  for (int i = 0; i < kLegCount; ++i) {
    const Leg leg = static_cast<Leg>(i);
    const Eigen::Vector3d hip = kin.hip(leg);
    const double f0 = kin.neutralFlexion(leg);
    const std::string nm = kLegNames[i];
    const double L = k.leg_length_m;
    // Leg body at the hip: abduction (x) then flexion (y); geometry drawn with the leg straight down.
    x << "      <body name=\"leg_" << nm << "\" pos=\"" << vec3(hip.x(), hip.y(), hip.z()) << "\">\n"
      << "        <joint name=\"abd_" << nm << "\" type=\"hinge\" axis=\"1 0 0\" range=\"" << num(-k.abduction_limit_rad)
      << " " << num(k.abduction_limit_rad) << "\" damping=\"2e5\" armature=\"200\"/>\n"
      << "        <joint name=\"flex_" << nm << "\" type=\"hinge\" axis=\"0 1 0\" range=\"" << num(k.flexion_min_rad) << " "
      << num(k.flexion_max_rad) << "\" damping=\"3e4\" armature=\"300\"/>\n"
      << "        <geom type=\"capsule\" fromto=\"0 0 0 0 0 " << num(-L + 0.3) << "\" size=\"0.15\" mass=\""
      << num(k.leg_mass_kg) << "\"/>\n"
      // Steering frame at the leg end, counter-rotated so its axis is vertical at neutral flexion.
      << "        <body name=\"steer_" << nm << "\" pos=\"0 0 " << num(-L) << "\" quat=\"" << num(std::cos(-0.5 * f0))
      << " 0 " << num(std::sin(-0.5 * f0)) << " 0\">\n"
      << "          <joint name=\"steer_" << nm << "\" type=\"hinge\" axis=\"0 0 1\" range=\"" << num(-k.steering_limit_rad - 0.05)
      << " " << num(k.steering_limit_rad + 0.05) << "\" damping=\"3e4\" armature=\"100\"/>\n"
      << "          <inertial pos=\"0 0 0\" mass=\"20\" diaginertia=\"5 5 5\"/>\n"
      << "          <body name=\"wheel_" << nm << "\">\n"
      << "            <joint name=\"wheel_" << nm << "\" type=\"hinge\" axis=\"0 1 0\" damping=\"50\" armature=\"20\"/>\n"
      // A sphere tyre: point contact, robust on height fields; rolling only about the axle.
      << "            <geom name=\"tyre_" << nm << "\" type=\"sphere\" size=\"" << num(k.wheel_radius_m) << "\" mass=\""
      << num(k.wheel_mass_kg) << "\" friction=\"" << num(friction) << " 0.01 0.001\"/>\n"
      << "          </body>\n        </body>\n      </body>\n";
  }
  // ---- cabin, arm ----
  x << "      <body name=\"cabin\" pos=\"0 0 0\">\n"
    << "        <joint name=\"cabin\" type=\"hinge\" axis=\"0 0 1\" damping=\"2e4\" armature=\"2000\"/>\n"
    << "        <geom name=\"cabin\" type=\"box\" size=\"1.1 0.9 0.7\" pos=\"-0.5 0 2.5\" mass=\"" << num(k.cabin_mass_kg)
    << "\"/>\n"
    << "        <body name=\"boom\" pos=\"" << vec3(k.boom_pivot_x_m, 0.0, k.boom_pivot_z_m) << "\">\n"
    << "          <joint name=\"boom\" type=\"hinge\" axis=\"0 -1 0\" range=\"" << num(k.boom_min_rad) << " "
    << num(k.boom_max_rad) << "\" damping=\"5e4\" armature=\"2000\"/>\n"
    << "          <geom type=\"capsule\" fromto=\"0 0 0 " << num(k.boom_length_m) << " 0 0\" size=\"0.2\" mass=\""
    << num(0.5 * k.arm_mass_kg) << "\"/>\n"
    << "          <body name=\"dipper\" pos=\"" << num(k.boom_length_m) << " 0 0\">\n"
    << "            <joint name=\"dipper\" type=\"hinge\" axis=\"0 -1 0\" range=\"" << num(k.dipper_min_rad) << " "
    << num(k.dipper_max_rad) << "\" damping=\"3e4\" armature=\"1000\"/>\n"
    << "            <geom type=\"capsule\" fromto=\"0 0 0 " << num(k.dipper_length_m - kJawZoneM) << " 0 0\" size=\"0.15\" mass=\""
    << num(0.2 * k.arm_mass_kg) << "\"/>\n"
    << "            <geom type=\"capsule\" fromto=\"" << num(k.dipper_length_m - kJawZoneM) << " 0 0 " << num(k.dipper_length_m)
    << " 0 0\" size=\"0.15\" conaffinity=\"1\" mass=\"" << num(0.05 * k.arm_mass_kg) << "\"/>\n"
    << "            <body name=\"telescope\" pos=\"0 0 0\">\n"
    << "              <joint name=\"telescope\" type=\"slide\" axis=\"1 0 0\" range=\"0 " << num(k.telescope_max_m)
    << "\" damping=\"2e4\" armature=\"500\"/>\n"
    << "              <geom type=\"capsule\" fromto=\"0.5 0 0 " << num(k.dipper_length_m - kJawZoneM) << " 0 0\" size=\"0.11\" mass=\""
    << num(0.08 * k.arm_mass_kg) << "\"/>\n"
    << "              <geom type=\"capsule\" fromto=\"" << num(k.dipper_length_m - kJawZoneM) << " 0 0 " << num(k.dipper_length_m)
    << " 0 0\" size=\"0.11\" conaffinity=\"1\" mass=\"" << num(0.02 * k.arm_mass_kg) << "\"/>\n"
    // The gripper hangs vertically below the tip (roll/pitch fixed, paper Sec. 8.3): a body
    // counter-rotating the arm angles is not modelled, its hanging point is what the kinematics use.
    << "              <body name=\"gripper\" pos=\"" << num(k.dipper_length_m) << " 0 0\">\n"
    << "                <joint name=\"gripper_yaw\" type=\"hinge\" axis=\"0 0 1\" damping=\"2e3\" armature=\"50\"/>\n"
    << "                <geom type=\"sphere\" size=\"0.25\" pos=\"0 0 0\" conaffinity=\"1\" mass=\"" << num(0.15 * k.arm_mass_kg) << "\"/>\n"
    << "              </body>\n            </body>\n          </body>\n        </body>\n      </body>\n";
  x << "    </body>\n  </worldbody>\n";
  // Actuators: motors whose torques the hydraulic controllers below compute.
  x << "  <actuator>\n";
  const double flex_torque = k.flexion_max_force_n * k.flexion_lever_m;
  for (int i = 0; i < kLegCount; ++i) {
    const std::string nm = kLegNames[i];
    x << "    <motor name=\"abd_" << nm << "\" joint=\"abd_" << nm << "\" ctrlrange=\"-2e5 2e5\"/>\n"
      << "    <motor name=\"flex_" << nm << "\" joint=\"flex_" << nm << "\" ctrlrange=\"" << num(-flex_torque) << " "
      << num(flex_torque) << "\"/>\n"
      << "    <motor name=\"steer_" << nm << "\" joint=\"steer_" << nm << "\" ctrlrange=\"-6e4 6e4\"/>\n"
      << "    <motor name=\"wheel_" << nm << "\" joint=\"wheel_" << nm << "\" ctrlrange=\"-2.5e4 2.5e4\"/>\n";
  }
  x << "    <motor name=\"cabin\" joint=\"cabin\" ctrlrange=\"-1.5e5 1.5e5\"/>\n"
    << "    <motor name=\"boom\" joint=\"boom\" ctrlrange=\"" << num(-k.boom_cylinder.maxForce(true) * 1.2) << " "
    << num(k.boom_cylinder.maxForce(true) * 1.2) << "\"/>\n"
    << "    <motor name=\"dipper\" joint=\"dipper\" ctrlrange=\"" << num(-k.dipper_cylinder.maxForce(true) * 1.0) << " "
    << num(k.dipper_cylinder.maxForce(true) * 1.0) << "\"/>\n"
    << "    <motor name=\"telescope\" joint=\"telescope\" ctrlrange=\"" << num(-k.telescope_cylinder.maxForce(true)) << " "
    << num(k.telescope_cylinder.maxForce(true)) << "\"/>\n"
    << "    <motor name=\"gripper_yaw\" joint=\"gripper_yaw\" ctrlrange=\"-2e4 2e4\"/>\n"
    << "  </actuator>\n";
  x << "  <sensor>\n    <gyro name=\"gyro\" site=\"imu\"/>\n    <accelerometer name=\"acc\" site=\"imu\"/>\n  </sensor>\n";
  x << "</mujoco>\n";
  xml = x.str();
}

void SimulatedMachine::Impl::fillHeightField(int id, double cx, double cy, double half, double zmin, double zrange) {
  const int nrow = m->hfield_nrow[id];
  const int ncol = m->hfield_ncol[id];
  float* data = m->hfield_data + m->hfield_adr[id];
  // MuJoCo: sample (r, c) sits at x = -half + 2 half c / (ncol-1), y = -half + 2 half r / (nrow-1).
  for (int r = 0; r < nrow; ++r) {
    const double y = cy - half + 2.0 * half * r / (nrow - 1);
    for (int c = 0; c < ncol; ++c) {
      const double xx = cx - half + 2.0 * half * c / (ncol - 1);
      const double h = (terrain(xx, y) - zmin) / zrange;
      data[r * ncol + c] = static_cast<float>(std::clamp(h, 0.0, 1.0));
    }
  }
}

JointIds SimulatedMachine::Impl::ids(const char* joint, const char* actuator) const {
  JointIds j;
  const int jid = mj_name2id(m, mjOBJ_JOINT, joint);
  require(jid >= 0, std::string("SimulatedMachine: joint missing in the generated model: ") + joint);
  j.qpos = m->jnt_qposadr[jid];
  j.dof = m->jnt_dofadr[jid];
  j.act = mj_name2id(m, mjOBJ_ACTUATOR, actuator);
  require(j.act >= 0, std::string("SimulatedMachine: actuator missing: ") + actuator);
  return j;
}

void SimulatedMachine::Impl::load() {
  friction = config.friction == "wet" ? config.friction_wet : config.friction_dry;
  if (!world) {
    const double g = std::tan(config.slope_deg * M_PI / 180.0);
    // The plane falls towards the azimuth: height decreases along (cos a, sin a).
    slope_grad = -g * Eigen::Vector2d(std::cos(config.slope_azimuth_rad), std::sin(config.slope_azimuth_rad));
  }
  buildXml();
  char error[1024] = {0};
  mjVFS vfs;
  mj_defaultVFS(&vfs);
  const char* fname = "heap.xml";
  require(mj_makeEmptyFileVFS(&vfs, fname, static_cast<int>(xml.size())) == 0, "SimulatedMachine: MuJoCo VFS full");
  const int idx = mj_findFileVFS(&vfs, fname);
  std::memcpy(vfs.filedata[idx], xml.data(), xml.size());
  m = mj_loadXML(fname, &vfs, error, sizeof(error));
  mj_deleteVFS(&vfs);
  if (!m) throw Error(std::string("SimulatedMachine: MuJoCo rejected the generated model: ") + error);
  d = mj_makeData(m);
  substeps = static_cast<int>(std::lround(kControlPeriodS / config.timestep_s));

  // Height field samples (MuJoCo fills it with zeros when no file is given).
  const int hid = mj_name2id(m, mjOBJ_HFIELD, "terrain");
  const int gid = mj_name2id(m, mjOBJ_GEOM, "terrain");
  const double zmin = m->geom_pos[3 * gid + 2];
  fillHeightField(hid, config.start_x_m, config.start_y_m, 0.5 * config.terrain_size_m, zmin, m->hfield_size[4 * hid + 2]);

  chassis_body = mj_name2id(m, mjOBJ_BODY, "chassis");
  cabin_body = mj_name2id(m, mjOBJ_BODY, "cabin");
  imu_site = mj_name2id(m, mjOBJ_SITE, "imu");
  for (int i = 0; i < kLegCount; ++i) {
    const std::string nm = kLegNames[i];
    const auto u = static_cast<std::size_t>(i);
    abd[u] = ids(("abd_" + nm).c_str(), ("abd_" + nm).c_str());
    flex[u] = ids(("flex_" + nm).c_str(), ("flex_" + nm).c_str());
    steer[u] = ids(("steer_" + nm).c_str(), ("steer_" + nm).c_str());
    wheel[u] = ids(("wheel_" + nm).c_str(), ("wheel_" + nm).c_str());
    wheel_geom[u] = mj_name2id(m, mjOBJ_GEOM, ("tyre_" + nm).c_str());
  }
  cabin = ids("cabin", "cabin");
  boom = ids("boom", "boom");
  dipper = ids("dipper", "dipper");
  tele = ids("telescope", "telescope");
  gyaw = ids("gripper_yaw", "gripper_yaw");
  for (int i = 0; i < config.fault_obstacle_slots; ++i) {
    ObstacleSlot o;
    const std::string nm = "fault_obstacle" + std::to_string(i);
    o.geom = mj_name2id(m, mjOBJ_GEOM, nm.c_str());
    o.mocap = m->body_mocapid[mj_name2id(m, mjOBJ_BODY, nm.c_str())];
    require(o.geom >= 0 && o.mocap >= 0, "SimulatedMachine: fault obstacle slot missing in the model");
    obstacle_slots.push_back(o);
  }
  gyro_adr = m->sensor_adr[mj_name2id(m, mjOBJ_SENSOR, "gyro")];
  acc_adr = m->sensor_adr[mj_name2id(m, mjOBJ_SENSOR, "acc")];

  // Initial configuration: legs at neutral flexion, arm folded, chassis on the terrain.
  const auto& k = kin.config();
  // Start aligned with the terrain under the wheels (least-squares plane z = a + b x + c y in
  // the heading frame) so the machine does not drop onto a slope and tip.
  const Pose2 start(config.start_x_m, config.start_y_m, config.start_yaw_rad);
  Eigen::Matrix<double, kLegCount, 3> P;
  Eigen::Matrix<double, kLegCount, 1> z;
  const auto contacts0 = kin.neutralContactsXy();
  for (int i = 0; i < kLegCount; ++i) {
    const auto& c = contacts0[static_cast<std::size_t>(i)];
    const Eigen::Vector2d w = start.transform(c);
    P.row(i) << 1.0, c.x(), c.y();
    z(i) = terrain(w.x(), w.y());
  }
  const Eigen::Vector3d plane = (P.transpose() * P).ldlt().solve(P.transpose() * z);
  const double roll0 = std::atan(plane(2));
  const double pitch0 = -std::atan(plane(1));
  const Eigen::Quaterniond q0 = Pose3::fromRpy(Eigen::Vector3d::Zero(), roll0, pitch0, config.start_yaw_rad).rotation;
  double lift = 0.0;
  for (int i = 0; i < kLegCount; ++i) lift = std::max(lift, z(i) - P.row(i).dot(plane));
  d->qpos[2] = plane(0) + lift + 0.03;
  d->qpos[3] = q0.w();
  d->qpos[4] = q0.x();
  d->qpos[5] = q0.y();
  d->qpos[6] = q0.z();
  for (int i = 0; i < kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    const double f0 = kin.neutralFlexion(static_cast<Leg>(i));
    d->qpos[flex[u].qpos] = f0;
    flex_hold[u] = f0;
    steer_act[u] = machine::HydraulicActuator(k.steering_actuator, kControlPeriodS, 0.0);
  }
  machine::ArmJoints folded;  // transport pose: boom up, dipper folded
  folded.boom_rad = 0.6;
  folded.dipper_rad = -2.0;
  folded.telescope_m = 0.0;
  d->qpos[boom.qpos] = folded.boom_rad;
  d->qpos[dipper.qpos] = folded.dipper_rad;
  arm_pos_ref = {folded.boom_rad, folded.dipper_rad, 0.0};
  for (auto& a : arm_act) a = machine::HydraulicActuator(k.arm_actuator, kControlPeriodS, 0.0);
  cabin_act = machine::HydraulicActuator(k.cabin_actuator, kControlPeriodS, 0.0);
  gyaw_act = machine::HydraulicActuator(k.arm_actuator, kControlPeriodS, 0.0);
  mj_forward(m, d);

  mode = config.start_autonomous ? machine::MachineMode::Autonomous : machine::MachineMode::Manual;
  cmd = machine::MachineCommand{};
  cmd.mode_request = mode;

  // LiDARs (paper Sec. 4.1/4.2), only when there is a world to scan.
  if (world) {
    SensorMount back;
    back.id = "back";
    back.model = LidarModel::ousterOs1_64();
    back.model.horizontal_fov_rad = M_PI;  // ~180 deg effective FOV behind the cabin
    back.in_cabin = Pose3::fromRpy(Eigen::Vector3d(-1.75, -0.4, 3.45), 0.0, 0.0, M_PI);  // facing backwards, off-centre
    SensorMount left;
    left.id = "cabin_left";
    left.model = LidarModel::velodyneVlp16();
    left.in_cabin = Pose3::fromRpy(Eigen::Vector3d(0.45, 0.55, 3.35), 0.0, 0.0, 0.0);
    SensorMount right;
    right.id = "cabin_right";
    right.model = LidarModel::velodyneVlp16();
    right.in_cabin = Pose3::fromRpy(Eigen::Vector3d(0.45, -0.55, 3.35), M_PI / 2, 0.0, 0.0);  // rolled 90 deg
    sensors = {back, left, right};
  }
  settle();
}

void SimulatedMachine::Impl::settle() {
  // Let the machine come to rest on its wheels (1 s) before the first state.
  const machine::MachineCommand saved = cmd;
  cmd = machine::MachineCommand{};
  for (int c = 0; c < 100; ++c) {
    for (int s = 0; s < substeps; ++s) {
      controlSubstep();
      mj_step(m, d);
    }
  }
  d->time = 0.0;
  cmd = saved;
  history.clear();
  updateState();
}

void SimulatedMachine::Impl::controlSubstep() {
  const auto& k = kin.config();
  const double dt = config.timestep_s;
  auto q = [&](const JointIds& j) { return d->qpos[j.qpos]; };
  auto qd = [&](const JointIds& j) { return d->qvel[j.dof]; };
  auto setTorque = [&](const JointIds& j, double tau) {
    const double lo = m->actuator_ctrlrange[2 * j.act];
    const double hi = m->actuator_ctrlrange[2 * j.act + 1];
    d->ctrl[j.act] = std::isfinite(tau) ? std::clamp(tau, lo, hi) : 0.0;
  };
  const bool stopped = mode != machine::MachineMode::Autonomous;

  // ---- legs ----
  // Ground speed reference with the acceleration limit of the drive.
  const double v_target = stopped ? 0.0 : std::clamp(cmd.wheel_speed_mps, -k.max_speed_mps, k.max_speed_mps);
  const double dv = k.max_accel_mps2 * dt;
  speed_ref += std::clamp(v_target - speed_ref, -dv, dv);
  // The steering angles the actuators have reached define the instantaneous centre of
  // rotation (least squares over the wheels: tan d_i = kappa (x_i + tan d_i y_i) - m).
  const auto contacts = kin.neutralContactsXy();
  Eigen::Matrix<double, kLegCount, 2> A;
  Eigen::Matrix<double, kLegCount, 1> b;
  for (int i = 0; i < kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    const double t = std::tan(q(steer[u]));
    A(i, 0) = contacts[u].x() + t * contacts[u].y();
    A(i, 1) = -1.0;
    b(i) = t;
  }
  const Eigen::Vector2d km = (A.transpose() * A + 1e-9 * Eigen::Matrix2d::Identity()).ldlt().solve(A.transpose() * b);
  const double kappa = km(0);
  mjtNum vel6[6];
  mj_objectVelocity(m, d, mjOBJ_BODY, chassis_body, vel6, 1);
  const double speed_err = speed_ref - vel6[3];
  drive_integral = std::clamp(drive_integral + speed_err * dt, -1.0, 1.0);
  const double drive_torque = 1.2e4 * speed_err + 2.0e4 * drive_integral;
  for (int i = 0; i < kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    // Abduction held at 0 (not used, paper Sec. 7.1).
    setTorque(abd[u], -4e6 * q(abd[u]) + d->qfrc_bias[abd[u].dof]);
    // Flexion: position hold or commanded cylinder force (chassis balancing).
    if (cmd.hold_legs || stopped) {
      setTorque(flex[u], 3e6 * (flex_hold[u] - q(flex[u])) + d->qfrc_bias[flex[u].dof]);
    } else {
      const double force = std::clamp(cmd.flexion_force_n[u], -k.flexion_max_force_n, k.flexion_max_force_n);
      flex_hold[u] = q(flex[u]);
      setTorque(flex[u], force * k.flexion_lever_m);
    }
    // Steering: position servo on the hydraulic actuator output.
    setTorque(steer[u], 4e5 * (steer_act[u].output() - q(steer[u])));
    // Wheels: PI speed control per wheel, each at the speed its distance from the centre of rotation implies.
    double factor = 1.0;
    if (std::abs(kappa) > 1e-6) {
      const Eigen::Vector2d c(km(1) / kappa, 1.0 / kappa);
      const double base_r = c.norm();
      factor = (c - contacts[u]).norm() / base_r;
    }
    // The wheel also rolls with the leg's flexion so the contact stays put when the leg
    // moves the wheel fore/aft (wheel centre x = hip_x - L sin f).
    const double leg_roll = k.leg_length_m * std::cos(q(flex[u])) * qd(flex[u]) * std::cos(q(steer[u]));
    const double w_ref = (speed_ref * factor + leg_roll) / k.wheel_radius_m;
    // Hydrostatic drive: one PI loop on the chassis speed shares its torque over the wheels
    // (like an open differential, so legs can move wheels relative to each other), plus a
    // light per-wheel speed term against spinning.
    setTorque(wheel[u], factor * drive_torque + 2e3 * (w_ref - qd(wheel[u])));
  }

  // ---- cabin slew: velocity servo ----
  setTorque(cabin, 2e5 * (cabin_vel_ref - qd(cabin)));

  // ---- arm: position servo on the integrated, limited velocity references ----
  const JointIds* arm[3] = {&boom, &dipper, &tele};
  for (int i = 0; i < 3; ++i) {
    const auto u = static_cast<std::size_t>(i);
    const double kp = i == 2 ? 2e6 : 6e6;
    const double kv = i == 2 ? 1e5 : 4e5;
    setTorque(*arm[i], kp * (arm_pos_ref[u] - q(*arm[i])) + kv * (arm_vel_applied[u] - qd(*arm[i])) +
                           d->qfrc_bias[arm[i]->dof]);
  }
  setTorque(gyaw, 2e4 * (gyaw_pos_ref - q(gyaw)) - 2e3 * qd(gyaw));
}

Pose3 SimulatedMachine::Impl::basePose() const {
  Pose3 p;
  p.translation = Eigen::Vector3d(d->xpos[3 * chassis_body], d->xpos[3 * chassis_body + 1], d->xpos[3 * chassis_body + 2]);
  const mjtNum* qq = d->xquat + 4 * chassis_body;
  p.rotation = Eigen::Quaterniond(qq[0], qq[1], qq[2], qq[3]).normalized();
  return p;
}

void SimulatedMachine::Impl::updateState() {
  const auto& k = kin.config();
  machine::MachineState s;
  s.time_s = d->time;
  s.base_pose = basePose();
  mjtNum vel[6];
  mj_objectVelocity(m, d, mjOBJ_BODY, chassis_body, vel, 1);  // [angular; linear] in the body frame
  s.forward_speed_mps = vel[3];
  const Eigen::Vector3d w_local(vel[0], vel[1], vel[2]);
  s.yaw_rate_radps = (s.base_pose.rotation * w_local).z();
  // Contact loads per wheel.
  std::array<double, kLegCount> load{};
  for (int c = 0; c < d->ncon; ++c) {
    const mjContact& con = d->contact[c];
    for (int i = 0; i < kLegCount; ++i) {
      const auto u = static_cast<std::size_t>(i);
      if (con.geom1 == wheel_geom[u] || con.geom2 == wheel_geom[u]) {
        mjtNum f[6];
        mj_contactForce(m, d, c, f);
        load[u] += std::abs(f[0]) * std::abs(con.frame[2]);  // normal force projected on world z
      }
    }
  }
  const double flex_area = 0.011;  // m^2: flexion cylinder piston (400 kN at 350 bar)
  for (int i = 0; i < kLegCount; ++i) {
    const auto u = static_cast<std::size_t>(i);
    auto& leg = s.legs[u];
    leg.flexion_rad = d->qpos[flex[u].qpos];
    leg.abduction_rad = d->qpos[abd[u].qpos];
    leg.steering_rad = d->qpos[steer[u].qpos];
    leg.wheel_speed_radps = d->qvel[wheel[u].dof];
    leg.flexion_force_n = d->actuator_force[flex[u].act] / k.flexion_lever_m;
    leg.contact_force_n = load[u];
    const double p = leg.flexion_force_n / flex_area;
    leg.cylinder_pressure_pa = {std::max(0.0, p), std::max(0.0, -p)};
  }
  s.cabin_yaw_rad = wrapAngle(d->qpos[cabin.qpos]);
  s.cabin_yaw_rate_radps = d->qvel[cabin.dof];
  s.arm.boom_rad = d->qpos[boom.qpos];
  s.arm.dipper_rad = d->qpos[dipper.qpos];
  s.arm.telescope_m = d->qpos[tele.qpos];
  s.arm.gripper_yaw_rad = d->qpos[gyaw.qpos];
  s.arm.gripper_opening = gripper_opening;
  s.arm.velocity = {d->qvel[boom.dof], d->qvel[dipper.dof], d->qvel[tele.dof]};
  const double rates[3] = {k.boom_cylinder.lengthRate(s.arm.boom_rad), k.dipper_cylinder.lengthRate(s.arm.dipper_rad), 1.0};
  const JointIds* arm[3] = {&boom, &dipper, &tele};
  for (int i = 0; i < 3; ++i) s.arm.cylinder_force_n[static_cast<std::size_t>(i)] = d->actuator_force[arm[i]->act] / rates[i];
  const Eigen::Vector3d rpy = s.base_pose.rpy();
  s.imu.roll_rad = rpy.x();
  s.imu.pitch_rad = rpy.y();
  s.imu.angular_velocity_radps = {d->sensordata[gyro_adr], d->sensordata[gyro_adr + 1], d->sensordata[gyro_adr + 2]};
  s.imu.linear_acceleration_mps2 = {d->sensordata[acc_adr], d->sensordata[acc_adr + 1], d->sensordata[acc_adr + 2]};
  s.mode = mode;
  s.faults = sticky_faults | cycle_faults;
  s.valid = true;
  const Pose3 true_pose = s.base_pose;
  // Injected localization faults change the reported pose only; the LiDARs see the truth.
  if (dropout_active) {
    s.base_pose = frozen_pose;
    s.faults |= machine::kFaultLocalizationLost;
  } else if (pose_jump.squaredNorm() > 0.0) {
    const Eigen::Vector3d true_rpy = true_pose.rpy();
    s.base_pose = Pose3::fromRpy(true_pose.translation + Eigen::Vector3d(pose_jump.x(), pose_jump.y(), 0.0),
                                 true_rpy.x(), true_rpy.y(), true_rpy.z() + pose_jump.z());
  }
  {
    std::lock_guard<std::mutex> lock(mutex);
    state = s;
  }
  history.push_back({s.time_s, true_pose, d->qpos[cabin.qpos]});
  while (!history.empty() && history.front().t < s.time_s - 1.0) history.pop_front();
}

Pose3 SimulatedMachine::Impl::sensorWorldPose(const SensorMount& s, const Pose3& base, double cabin_yaw) const {
  return base * Pose3::fromRpy(Eigen::Vector3d::Zero(), 0.0, 0.0, cabin_yaw) * s.in_cabin;
}

std::vector<Primitive> SimulatedMachine::Impl::bodyPrimitives() const {
  // The machine's own body as seen by its LiDARs: MuJoCo's geoms, in world coordinates.
  std::vector<Primitive> out;
  for (int g = 0; g < m->ngeom; ++g) {
    if (m->geom_bodyid[g] == 0) continue;  // world geoms (terrain, trunks) are in the world already
    if (isFaultGeom(g)) continue;          // fault obstacles are added as world clutter by latestScan
    const Eigen::Vector3d pos(d->geom_xpos[3 * g], d->geom_xpos[3 * g + 1], d->geom_xpos[3 * g + 2]);
    Eigen::Matrix3d rot;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) rot(r, c) = d->geom_xmat[9 * g + 3 * r + c];
    const mjtNum* sz = m->geom_size + 3 * g;
    switch (m->geom_type[g]) {
      case mjGEOM_BOX:
        out.push_back(Primitive::box(pos, Eigen::Vector3d(sz[0], sz[1], sz[2]), Eigen::Quaterniond(rot)));
        break;
      case mjGEOM_SPHERE:
        out.push_back(Primitive::sphere(pos, sz[0]));
        break;
      case mjGEOM_CAPSULE:
      case mjGEOM_CYLINDER: {
        const Eigen::Vector3d axis = rot.col(2) * sz[1];
        out.push_back(Primitive::cylinder(pos - axis, pos + axis, sz[0]));
        break;
      }
      default:
        break;
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------

SimulatedMachine::SimulatedMachine(const SimulatedMachineConfig& config, const machine::HeapKinematicsConfig& machine,
                                   std::shared_ptr<const ForestWorld> world)
    : impl_(std::make_unique<Impl>(config, machine, std::move(world))) {
  config.validate();
  impl_->load();
}

SimulatedMachine::~SimulatedMachine() = default;

machine::MachineState SimulatedMachine::state() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->state;
}

machine::CommandStatus SimulatedMachine::command(const machine::MachineCommand& c) noexcept {
  Impl& s = *impl_;
  if (c.mode_request == machine::MachineMode::SafeStop) {
    s.mode = machine::MachineMode::SafeStop;
    s.cmd = machine::MachineCommand::safeStop();
    return machine::CommandStatus::Accepted;
  }
  if (s.operator_stop || s.mode == machine::MachineMode::Fault) return machine::CommandStatus::Rejected;
  if (c.mode_request == machine::MachineMode::Autonomous) s.mode = machine::MachineMode::Autonomous;
  if (c.mode_request == machine::MachineMode::Manual) s.mode = machine::MachineMode::Manual;
  if (s.mode != machine::MachineMode::Autonomous) return machine::CommandStatus::Rejected;
  const auto& k = s.kin.config();
  machine::MachineCommand clamped = c;
  bool was_clamped = false;
  auto clampTo = [&](double& v, double lo, double hi) {
    if (!std::isfinite(v)) {
      v = 0.0;
      was_clamped = true;
    } else if (v < lo || v > hi) {
      v = std::clamp(v, lo, hi);
      was_clamped = true;
    }
  };
  for (auto& a : clamped.steering_rad) clampTo(a, -k.steering_limit_rad, k.steering_limit_rad);
  clampTo(clamped.wheel_speed_mps, -k.max_speed_mps, k.max_speed_mps);
  for (auto& f : clamped.flexion_force_n) clampTo(f, -k.flexion_max_force_n, k.flexion_max_force_n);
  clampTo(clamped.cabin_yaw_rate_radps, -k.cabin_yaw_rate_radps, k.cabin_yaw_rate_radps);
  for (auto& r : clamped.gripper_rate_radps) clampTo(r, -1.0, 1.0);
  for (auto& v : clamped.arm_velocity) clampTo(v, -2.0, 2.0);
  s.cmd = clamped;
  s.cycle_faults = was_clamped ? machine::kFaultLimit : 0u;
  return was_clamped ? machine::CommandStatus::Clamped : machine::CommandStatus::Accepted;
}

bool SimulatedMachine::advance() noexcept {
  Impl& s = *impl_;
  try {
    const auto& k = s.kin.config();
    s.updateFaults(s.d->time);
    const bool stopped = s.mode != machine::MachineMode::Autonomous;
    const double dt = kControlPeriodS;
    // Hydraulic actuator models run at the control rate.
    for (int i = 0; i < kLegCount; ++i) {
      const auto u = static_cast<std::size_t>(i);
      s.steer_act[u].step(stopped ? s.steer_act[u].output() : s.cmd.steering_rad[u]);
    }
    s.cabin_vel_ref = s.cabin_act.step(stopped ? 0.0 : s.cmd.cabin_yaw_rate_radps);
    // Arm velocities: hydraulic response, then joint/cylinder position, cylinder speed and pump flow limits.
    machine::ArmJoints q;
    q.boom_rad = s.d->qpos[s.boom.qpos];
    q.dipper_rad = s.d->qpos[s.dipper.qpos];
    q.telescope_m = s.d->qpos[s.tele.qpos];
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) {
      const auto u = static_cast<std::size_t>(i);
      v[i] = s.arm_act[u].step(stopped ? 0.0 : s.cmd.arm_velocity[u]);
    }
    const machine::CylinderConfig* cyl[3] = {&k.boom_cylinder, &k.dipper_cylinder, &k.telescope_cylinder};
    const double qref[3] = {s.arm_pos_ref[0], s.arm_pos_ref[1], s.arm_pos_ref[2]};
    const double lo[3] = {k.boom_min_rad, k.dipper_min_rad, 0.0};
    const double hi[3] = {k.boom_max_rad, k.dipper_max_rad, k.telescope_max_m};
    for (int i = 0; i < 3; ++i) {
      const double rate = cyl[i]->lengthRate(qref[i]);
      const double vmax = cyl[i]->max_speed_mps / std::abs(rate);
      if (std::abs(v[i]) > vmax) {
        v[i] = std::copysign(vmax, v[i]);
        s.cycle_faults |= machine::kFaultLimit;
      }
      const double len_next = cyl[i]->length(qref[i] + v[i] * dt);
      const bool beyond = (qref[i] + v[i] * dt < lo[i] && v[i] < 0) || (qref[i] + v[i] * dt > hi[i] && v[i] > 0) ||
                          (len_next < cyl[i]->stroke_min_m && v[i] * rate < 0) ||
                          (len_next > cyl[i]->stroke_max_m && v[i] * rate > 0);
      if (beyond) v[i] = 0.0;
      // Injected stall: the joint does not move, and the machine reports that it does not follow.
      if (s.arm_stalled[static_cast<std::size_t>(i)]) {
        if (!stopped && std::abs(s.cmd.arm_velocity[static_cast<std::size_t>(i)]) > 1e-6)
          s.cycle_faults |= machine::kFaultActuatorStall;
        v[i] = 0.0;
      }
    }
    machine::ArmJoints qr;
    qr.boom_rad = qref[0];
    qr.dipper_rad = qref[1];
    qr.telescope_m = qref[2];
    const double flow = s.kin.armFlow(qr, v);
    if (flow > k.pump_flow_max_m3ps) {
      v *= k.pump_flow_max_m3ps / flow;  // the pump saturates: every cylinder slows in proportion
      s.cycle_faults |= machine::kFaultLimit;
    }
    for (int i = 0; i < 3; ++i) {
      const auto u = static_cast<std::size_t>(i);
      s.arm_vel_applied[u] = v[i];
      s.arm_pos_ref[u] = std::clamp(s.arm_pos_ref[u] + v[i] * dt, lo[i], hi[i]);
    }
    const double gyaw_rate = s.gyaw_act.step(stopped ? 0.0 : s.cmd.gripper_rate_radps[2]);
    s.gyaw_pos_ref = std::clamp(s.gyaw_pos_ref + gyaw_rate * dt, -k.gripper_yaw_limit_rad, k.gripper_yaw_limit_rad);
    if (!stopped && s.cmd.gripper == machine::GripperCommand::Open) s.gripper_opening = std::min(1.0, s.gripper_opening + 0.5 * dt);
    if (!stopped && s.cmd.gripper == machine::GripperCommand::Close) s.gripper_opening = std::max(0.0, s.gripper_opening - 0.5 * dt);

    for (int step = 0; step < s.substeps; ++step) {
      s.controlSubstep();
      mj_step(s.m, s.d);
    }
    // Diverged physics is a fault (never silently continue).
    bool finite = true;
    for (int i = 0; i < s.m->nq; ++i) finite = finite && std::isfinite(s.d->qpos[i]);
    if (!finite) {
      s.mode = machine::MachineMode::Fault;
      s.sticky_faults |= machine::kFaultActuatorStall;
      mj_resetData(s.m, s.d);
      return false;
    }
    s.updateState();
    s.cycle_faults = 0;
    return s.mode != machine::MachineMode::Fault;
  } catch (...) {
    return false;
  }
}

double SimulatedMachine::controlPeriodS() const { return kControlPeriodS; }

std::vector<std::string> SimulatedMachine::lidarIds() const {
  std::vector<std::string> ids;
  for (const auto& s : impl_->sensors) ids.push_back(s.id);
  return ids;
}

bool SimulatedMachine::latestScan(const std::string& sensor_id, double after_s, machine::LidarScan& scan) {
  Impl& s = *impl_;
  const auto it = std::find_if(s.sensors.begin(), s.sensors.end(), [&](const SensorMount& m) { return m.id == sensor_id; });
  if (it == s.sensors.end() || !s.world || s.history.empty()) return false;
  const ForestWorld& scanned = s.scan_world ? *s.scan_world : *s.world;
  const double period = 1.0 / it->model.rate_hz;
  const double now = s.history.back().t;
  // Sweeps complete on a fixed schedule: the newest one ended at floor(now / period) * period.
  const double end = std::floor(now / period + 1e-9) * period;
  const double start = end - period;
  if (start < 0.0 || start <= after_s + 1e-9) return false;
  auto poseAt = [&](double t) {
    const Impl::PoseSample* best = &s.history.front();
    for (const auto& h : s.history)
      if (std::abs(h.t - t) < std::abs(best->t - t)) best = &h;
    return *best;
  };
  const auto a = poseAt(start);
  const auto b = poseAt(end);
  ScanOptions options;
  options.frame = ScanFrame::Sensor;
  options.start_time_s = start;
  options.extra_primitives = s.bodyPrimitives();
  for (const auto& e : s.faults) {
    if (!e.active || e.fault.kind != SimFaultKind::Obstacle) continue;
    const Eigen::Vector2d p = e.fault.position_m;
    const double z0 = s.terrain(p.x(), p.y());
    options.extra_primitives.push_back(Primitive::cylinder(Eigen::Vector3d(p.x(), p.y(), z0 - 0.3),
                                                           Eigen::Vector3d(p.x(), p.y(), z0 + e.fault.height_m),
                                                           e.fault.radius_m, SurfaceClass::Stump));
  }
  LidarSimulator sim(it->model);
  const auto seed = mixSeed(static_cast<std::uint64_t>(s.config.seed),
                            static_cast<std::uint64_t>(std::llround(start * 1000.0)) * 7u + std::hash<std::string>{}(sensor_id));
  LidarScan raw = sim.scan(scanned, s.sensorWorldPose(*it, a.base, a.cabin_yaw), s.sensorWorldPose(*it, b.base, b.cabin_yaw),
                           seed, options);
  scan.sensor_id = sensor_id;
  scan.stamp_s = start;
  scan.sensor_in_base = it->in_cabin;
  scan.points = std::move(raw.cloud);
  s.last_scan_stamp[sensor_id] = start;
  return true;
}

void SimulatedMachine::operatorStop(bool engaged) noexcept {
  Impl& s = *impl_;
  s.operator_stop = engaged;
  if (engaged) {
    s.mode = machine::MachineMode::SafeStop;
    s.sticky_faults |= machine::kFaultOperatorStop;
    s.cmd = machine::MachineCommand::safeStop();
  } else {
    s.sticky_faults &= ~static_cast<std::uint32_t>(machine::kFaultOperatorStop);
  }
  std::lock_guard<std::mutex> lock(s.mutex);
  s.state.mode = s.mode;
  s.state.faults = s.sticky_faults | s.cycle_faults;
}

Pose3 SimulatedMachine::truePose() const { return impl_->basePose(); }
double SimulatedMachine::terrainHeight(double x, double y) const { return impl_->terrain(x, y); }
std::string SimulatedMachine::mjcf() const { return impl_->xml; }
const machine::HeapKinematics& SimulatedMachine::kinematics() const { return impl_->kin; }
const SimulatedMachineConfig& SimulatedMachine::config() const { return impl_->config; }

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

bool SimulatedMachine::run(int cycles) noexcept {
  for (int i = 0; i < cycles; ++i)
    if (!advance()) return false;
  return true;
}

}  // namespace sylva::sim
