// The simulated gripper's jaws: closing stops at the stems (and stumps, test cylinders)
// between them, as a real grapple's does, and the jaw sensor (ArmState::gripper_opening,
// gripper_holding) reports where they stopped.
//
// The gripper and the last part of the arm do not collide with trunks in the MuJoCo model
// (simulated_machine_model.cpp: the open jaws must close AROUND a trunk without the trunk
// pushing the gripper off its axis), so the jaws are modelled here on the world's true stem
// cross-sections at the jaw height. The gripper hangs free in roll and pitch: jaws closing
// on a stem whose centre lies between them pull the hanging gripper onto it, so they stop at
// the stem's diameter wherever between the jaws it stood. A stem whose centre lies outside
// the jaws' span is pushed aside by a jaw tip (the gripper swings off it), so it does not
// stop them. Cross-sections are circles of the stem's mean radius (TreeTruth::stem_radius_m).
#include "simulated_machine_impl.hpp"

#include <algorithm>
#include <cmath>

namespace sylva::sim {

namespace {

/// The stem's centre and radius at height `z` (false: the stem does not reach `z`).
bool stemAt(const TreeTruth& t, double z, Eigen::Vector2d& centre, double& radius) {
  if (t.stem_axis.size() < 2 || t.stem_radius_m.size() != t.stem_axis.size()) {
    // Without an axis the stem is the straight cylinder the MJCF has.
    if (z < t.base_z || z > t.base_z + t.height_m) return false;
    centre = t.position;
    radius = 0.5 * t.dbh_m;
    return true;
  }
  for (std::size_t i = 0; i + 1 < t.stem_axis.size(); ++i) {
    const Eigen::Vector3d& a = t.stem_axis[i];
    const Eigen::Vector3d& b = t.stem_axis[i + 1];
    if (z < a.z() || z > b.z()) continue;
    const double f = b.z() > a.z() ? (z - a.z()) / (b.z() - a.z()) : 0.0;
    centre = (a + f * (b - a)).head<2>();
    radius = t.stem_radius_m[i] + f * (t.stem_radius_m[i + 1] - t.stem_radius_m[i]);
    return true;
  }
  return false;
}

}  // namespace

void SimulatedMachine::Impl::stepGripper(double dt, bool stopped) {
  const auto& k = kin.config();
  const double rate = dt / k.gripper_close_time_s;  // fraction of the span per cycle
  if (stopped || cmd.gripper == machine::GripperCommand::Hold) return;  // the jaws stay (and keep their grip)
  if (cmd.gripper == machine::GripperCommand::Open) {
    gripper_opening = std::min(1.0, gripper_opening + rate);
    gripper_holding = false;
    jaw_sections.clear();
    std::lock_guard<std::mutex> lock(mutex);
    held_tree_ids.clear();
    return;
  }
  // Close: the jaw point is where the kinematics put the gripper on the true base pose.
  machine::ArmJoints q;
  q.boom_rad = d->qpos[boom.qpos];
  q.dipper_rad = d->qpos[dipper.qpos];
  q.telescope_m = d->qpos[tele.qpos];
  q.gripper_yaw_rad = d->qpos[gyaw.qpos];
  const Eigen::Vector3d jaw = basePose().transform(kin.gripperInBase(d->qpos[cabin.qpos], q).translation);
  const Eigen::Vector2d g = jaw.head<2>();
  const double width = gripper_opening * k.gripper_jaw_span_m;
  const double half = 0.5 * width;
  // Sections whose centre comes between the jaws are caught (the first cycle catches what
  // stood between the open jaws); once caught they stay until the jaws open. A tree's stem is
  // one section: as the jaws' height moves with the machine, its section at the new height
  // replaces the one caught before, so a leaning stem does not hold the jaws open by the
  // spread of the heights it was caught at, nor count as several stems.
  const auto consider = [&](const Eigen::Vector2d& c, double r, int id) {
    for (auto& s : jaw_sections) {
      if (id >= 0 && s.tree_id == id) {
        s.centre = c;
        s.radius_m = r;
        return;
      }
      if ((s.centre - c).squaredNorm() < 1e-12) return;
    }
    if ((c - g).norm() > half) return;
    jaw_sections.push_back({c, r, id});
  };
  if (world) {
    for (const auto& t : world->trees()) {
      if ((t.position - g).squaredNorm() > 25.0) continue;  // no stem leans 5 m at grasp height
      Eigen::Vector2d c;
      double r = 0.0;
      if (stemAt(t, jaw.z(), c, r)) consider(c, r, t.id);
    }
    for (const auto& s : world->stumps())
      if (jaw.z() >= s.base.z() && jaw.z() <= s.base.z() + s.height_m) consider(s.base.head<2>(), s.radius_m, -1);
  }
  for (std::size_t i = 0; i + 3 < config.extra_cylinders.size(); i += 4) {
    const Eigen::Vector2d c(config.extra_cylinders[i], config.extra_cylinders[i + 1]);
    const double base = terrain(c.x(), c.y());
    if (jaw.z() <= base + config.extra_cylinders[i + 3]) consider(c, config.extra_cylinders[i + 2], -1);
  }
  // The jaws stop where they meet the outermost of what they hold: one stem's diameter, or
  // the extent of two side by side.
  double stop = 0.0;
  const auto& in = jaw_sections;
  for (std::size_t i = 0; i < in.size(); ++i) {
    stop = std::max(stop, 2.0 * in[i].radius_m);
    for (std::size_t j = i + 1; j < in.size(); ++j)
      stop = std::max(stop, (in[i].centre - in[j].centre).norm() + in[i].radius_m + in[j].radius_m);
  }
  stop = std::min(stop, width);  // what is already pressed stays pressed
  const double next = std::max(stop, width - rate * k.gripper_jaw_span_m);
  gripper_opening = next / k.gripper_jaw_span_m;
  gripper_holding = !in.empty() && next <= stop;
  std::lock_guard<std::mutex> lock(mutex);
  held_tree_ids.clear();
  if (gripper_holding)
    for (const auto& s : in)
      if (s.tree_id >= 0) held_tree_ids.push_back(s.tree_id);
}

std::vector<int> SimulatedMachine::heldTreeIds() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->held_tree_ids;
}

}  // namespace sylva::sim
