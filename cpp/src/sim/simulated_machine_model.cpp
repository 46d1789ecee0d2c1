// The MuJoCo model of HEAP: the MJCF generated from the kinematics and the world, its
// terrain height field, and loading it with the actuator models and the LiDAR mounts.
#include "simulated_machine_impl.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "sylva/core/error.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/core/text_format.hpp"

namespace sylva::sim {

namespace {

const char* kLegNames[kLegCount] = {"lf", "rf", "lr", "rr"};

std::string num(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}
std::string vec3(double a, double b, double c) { return num(a) + " " + num(b) + " " + num(c); }

}  // namespace

void SimulatedMachine::Impl::buildXml() {
  const auto& k = kin.config();
  const double cx = config.start_x_m;
  const double cy = config.start_y_m;
  const double half = 0.5 * config.terrain_size_m;
  trunk_tree_ids.clear();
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
  if (world && config.trunk_obstacles && world->terrain().grid()) {
    // A described stand's stems lean, sweep and fork: each trunk is its stem's segments up to
    // the first node at or above kTrunkTopM, where the physics meets it where the LiDARs see
    // it. Stumps and logs stay out of the physics as in a generated world: the maps let the
    // machine drive over low deadwood, and a wheel the model put on a log refused a start
    // the map's start search had found (standgen seed 3).
    constexpr double kTrunkTopM = 6.0;  // above the machine's chassis and the folded arm
    int trunk = 0;
    for (const auto& t : world->trees()) {
      if (std::abs(t.position.x() - cx) > half || std::abs(t.position.y() - cy) > half) continue;
      for (std::size_t seg = 0; seg + 1 < t.stem_axis.size(); ++seg) {
        const Eigen::Vector3d& a = t.stem_axis[seg];
        const Eigen::Vector3d& b = t.stem_axis[seg + 1];
        trunk_tree_ids.push_back(t.id);
        x << "    <geom name=\"trunk" << trunk++ << "\" type=\"cylinder\" size=\""
          << num(std::max(t.stem_radius_m[seg], t.stem_radius_m[seg + 1])) << "\" fromto=\"" << vec3(a.x(), a.y(), a.z())
          << " " << vec3(b.x(), b.y(), b.z()) << "\" contype=\"2\" conaffinity=\"0\"/>\n";
        if (b.z() - t.base_z >= kTrunkTopM) break;
      }
    }
  } else if (world && config.trunk_obstacles) {
    for (const auto& t : world->trees()) {
      const double r = 0.5 * t.dbh_m;
      if (std::abs(t.position.x() - cx) > half || std::abs(t.position.y() - cy) > half) continue;
      trunk_tree_ids.push_back(t.id);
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
      // The tyre is two geoms. On the ground a sphere of the tyre's radius: a point contact,
      // robust on the height field, rolling only about the axle, and under the tread for any
      // tilt of the ground against the wheel up to asin(half width / radius) (27 deg for
      // HEAP). It touches the terrain and the test obstacles (conaffinity 1), not trunks: a
      // sphere reaches its radius sideways, 0.3 m past the 0.5 m wide tyre and so past the
      // path footprint, which is as wide as the tyres (machine::requireFootprintsHoldTyres):
      // a rear tyre of a sphere that met trunks hit one at 114 kN on the mission's planned
      // path in `sylva eval mission --quick` (uniform stand). Trunks meet the tyre's own
      // shape, a cylinder of its radius and width about the axle (conaffinity 2; massless,
      // so the wheel's dynamics are the sphere's).
      << "            <geom name=\"tyre_" << nm << "\" type=\"sphere\" size=\"" << num(k.wheel_radius_m) << "\" mass=\""
      << num(k.wheel_mass_kg) << "\" friction=\"" << num(friction) << " 0.01 0.001\" conaffinity=\"1\"/>\n"
      << "            <geom name=\"tyre_side_" << nm << "\" type=\"cylinder\" size=\"" << num(k.wheel_radius_m)
      << "\" fromto=\"0 " << num(-0.5 * k.wheel_width_m) << " 0 0 " << num(0.5 * k.wheel_width_m)
      << " 0\" mass=\"0\" conaffinity=\"2\"/>\n"
      << "          </body>\n        </body>\n      </body>\n";
  }
  // ---- cabin, arm ----
  // The arm's last gripper_jaw_zone_m before the tip (the gripper's link and the open jaws,
  // which close around a trunk) does not collide with trunks (conaffinity 1); the telescope
  // slides inside the dipper from 0.5 m on (less on a dipper whose jaw zone leaves less).
  const double jaw_zone = k.gripper_jaw_zone_m;
  const double telescope_start = std::min(0.5, 0.5 * (k.dipper_length_m - jaw_zone));
  x << "      <body name=\"cabin\" pos=\"0 0 0\">\n"
    << "        <joint name=\"cabin\" type=\"hinge\" axis=\"0 0 1\" damping=\"2e4\" armature=\"2000\"/>\n"
    << "        <geom name=\"cabin\" type=\"box\" size=\""
    << vec3(0.5 * k.cabin_body_length_m, 0.5 * k.cabin_body_width_m, 0.5 * k.cabin_body_height_m) << "\" pos=\""
    << vec3(k.cabin_body_x_m, 0.0, k.cabin_body_bottom_z_m + 0.5 * k.cabin_body_height_m) << "\" mass=\""
    << num(k.cabin_mass_kg) << "\"/>\n"
    << "        <body name=\"boom\" pos=\"" << vec3(k.boom_pivot_x_m, 0.0, k.boom_pivot_z_m) << "\">\n"
    << "          <joint name=\"boom\" type=\"hinge\" axis=\"0 -1 0\" range=\"" << num(k.boom_min_rad) << " "
    << num(k.boom_max_rad) << "\" damping=\"5e4\" armature=\"2000\"/>\n"
    << "          <geom type=\"capsule\" fromto=\"0 0 0 " << num(k.boom_length_m) << " 0 0\" size=\"" << num(k.boom_radius_m) << "\" mass=\""
    << num(0.5 * k.arm_mass_kg) << "\"/>\n"
    << "          <body name=\"dipper\" pos=\"" << num(k.boom_length_m) << " 0 0\">\n"
    << "            <joint name=\"dipper\" type=\"hinge\" axis=\"0 -1 0\" range=\"" << num(k.dipper_min_rad) << " "
    << num(k.dipper_max_rad) << "\" damping=\"3e4\" armature=\"1000\"/>\n"
    << "            <geom type=\"capsule\" fromto=\"0 0 0 " << num(k.dipper_length_m - jaw_zone) << " 0 0\" size=\"" << num(k.dipper_radius_m) << "\" mass=\""
    << num(0.2 * k.arm_mass_kg) << "\"/>\n"
    << "            <geom type=\"capsule\" fromto=\"" << num(k.dipper_length_m - jaw_zone) << " 0 0 " << num(k.dipper_length_m)
    << " 0 0\" size=\"" << num(k.dipper_radius_m) << "\" conaffinity=\"1\" mass=\"" << num(0.05 * k.arm_mass_kg) << "\"/>\n"
    << "            <body name=\"telescope\" pos=\"0 0 0\">\n"
    << "              <joint name=\"telescope\" type=\"slide\" axis=\"1 0 0\" range=\"0 " << num(k.telescope_max_m)
    << "\" damping=\"2e4\" armature=\"500\"/>\n"
    << "              <geom type=\"capsule\" fromto=\"" << num(telescope_start) << " 0 0 " << num(k.dipper_length_m - jaw_zone) << " 0 0\" size=\"" << num(k.telescope_radius_m) << "\" mass=\""
    << num(0.08 * k.arm_mass_kg) << "\"/>\n"
    << "              <geom type=\"capsule\" fromto=\"" << num(k.dipper_length_m - jaw_zone) << " 0 0 " << num(k.dipper_length_m)
    << " 0 0\" size=\"" << num(k.telescope_radius_m) << "\" conaffinity=\"1\" mass=\"" << num(0.02 * k.arm_mass_kg) << "\"/>\n"
    // The gripper hangs vertically below the tip (roll/pitch fixed, paper Sec. 8.3): a body
    // counter-rotating the arm angles is not modelled, its hanging point is what the kinematics use.
    << "              <body name=\"gripper\" pos=\"" << num(k.dipper_length_m) << " 0 0\">\n"
    << "                <joint name=\"gripper_yaw\" type=\"hinge\" axis=\"0 0 1\" damping=\"2e3\" armature=\"50\"/>\n"
    << "                <geom type=\"sphere\" size=\"" << num(k.gripper_radius_m) << "\" pos=\"0 0 0\" conaffinity=\"1\" mass=\"" << num(0.15 * k.arm_mass_kg) << "\"/>\n"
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
  geom_tree.assign(static_cast<std::size_t>(m->ngeom), -1);
  for (std::size_t i = 0; i < trunk_tree_ids.size(); ++i) {
    const int g = mj_name2id(m, mjOBJ_GEOM, ("trunk" + std::to_string(i)).c_str());
    require(g >= 0, "SimulatedMachine: trunk geom missing in the generated model: trunk" + std::to_string(i));
    geom_tree[static_cast<std::size_t>(g)] = trunk_tree_ids[i];
  }
  trunk_contacts.clear();
  trunk_touching.clear();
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

  // Initial configuration: legs at neutral flexion, arm retracted, chassis on the terrain.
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
  // The arm starts retracted, in the pose the mission drives in (kin.retractPose(), the
  // machine file's one retracted arm): the machine file loaders refuse one that leaves the
  // path footprint, so a start whose footprint the planner found free holds the arm too. (A
  // transport pose of its own, boom 0.6 rad and dipper -2.0 rad, puts the dipper 3.9 m ahead,
  // past the footprint's 3.1 m, where trunks the start search leaves there refuse the start.)
  const machine::ArmJoints retracted = kin.retractPose();
  d->qpos[boom.qpos] = retracted.boom_rad;
  d->qpos[dipper.qpos] = retracted.dipper_rad;
  d->qpos[tele.qpos] = retracted.telescope_m;
  arm_pos_ref = {retracted.boom_rad, retracted.dipper_rad, retracted.telescope_m};
  for (auto& a : arm_act) a = machine::HydraulicActuator(k.arm_actuator, kControlPeriodS, 0.0);
  cabin_act = machine::HydraulicActuator(k.cabin_actuator, kControlPeriodS, 0.0);
  gyaw_act = machine::HydraulicActuator(k.arm_actuator, kControlPeriodS, 0.0);
  mj_forward(m, d);
  checkStartClear();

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

void SimulatedMachine::Impl::noteTrunkContacts() {
  std::map<std::pair<int, int>, std::pair<double, Eigen::Vector2d>> now;  // (body, tree) -> force (N), where
  for (int c = 0; c < d->ncon; ++c) {
    const mjContact& con = d->contact[c];
    for (int side = 0; side < 2; ++side) {
      const int trunk = side == 0 ? con.geom1 : con.geom2;
      const int mine = side == 0 ? con.geom2 : con.geom1;
      const int tree = geom_tree[static_cast<std::size_t>(trunk)];
      if (tree < 0 || m->body_rootid[m->geom_bodyid[mine]] != chassis_body) continue;
      mjtNum f[6];
      mj_contactForce(m, d, c, f);
      auto& entry = now[{m->geom_bodyid[mine], tree}];
      if (std::abs(f[0]) >= entry.first) entry = {std::abs(f[0]), Eigen::Vector2d(con.pos[0], con.pos[1])};
    }
  }
  if (now.empty() && trunk_touching.empty()) return;
  std::lock_guard<std::mutex> lock(mutex);
  // A touch ends when the part has not touched the tree for kTouchGapS: a wheel pressed
  // against a trunk bounces on and off it every few cycles, and that is one touch.
  constexpr double kTouchGapS = 0.5;
  for (auto it = trunk_touching.begin(); it != trunk_touching.end();) {
    if (now.count(it->first) || d->time - trunk_contacts[it->second].end_s < kTouchGapS) {
      ++it;
      continue;
    }
    const TrunkContact& t = trunk_contacts[it->second];
    logWarning(format("SimulatedMachine: t = %.2f s: the machine's %s left the trunk of tree %d after %.2f s, peak "
                      "%.1f kN at (%.2f, %.2f)",
                      d->time, t.part.c_str(), t.tree_id, t.end_s - t.start_s, 1e-3 * t.peak_force_n, t.where.x(),
                      t.where.y()));
    it = trunk_touching.erase(it);
  }
  for (const auto& [key, force] : now) {
    auto it = trunk_touching.find(key);
    if (it == trunk_touching.end()) {
      TrunkContact t;
      const char* part = mj_id2name(m, mjOBJ_BODY, key.first);
      t.part = part ? part : "machine";
      t.tree_id = key.second;
      t.start_s = d->time;
      trunk_contacts.push_back(t);
      it = trunk_touching.emplace(key, trunk_contacts.size() - 1).first;
      logWarning(format("SimulatedMachine: t = %.2f s: the machine's %s touches the trunk of tree %d at (%.2f, %.2f)",
                        d->time, t.part.c_str(), t.tree_id, force.second.x(), force.second.y()));
    }
    TrunkContact& t = trunk_contacts[it->second];
    t.end_s = d->time;
    if (force.first >= t.peak_force_n) {
      t.peak_force_n = force.first;
      t.where = force.second;
    }
  }
}

std::vector<TrunkContact> SimulatedMachine::trunkContacts() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->trunk_contacts;
}

}  // namespace sylva::sim
