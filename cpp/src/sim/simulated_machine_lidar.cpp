// The simulated machine's LiDARs: sensor poses on the cabin, the machine's own body as
// primitives, motion-skewed scans of the world.
#include "simulated_machine_impl.hpp"

#include <algorithm>
#include <cmath>

namespace sylva::sim {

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

}  // namespace sylva::sim
