#include "sylva/planning/approach_swings.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "sylva/core/error.hpp"

namespace sylva::planning {

std::vector<double> scanStationOffsets(int stations, double sweep_half_angle_rad, double interleave_rad) {
  require(stations >= 1, "scanStationOffsets: stations must be >= 1");
  require(std::isfinite(sweep_half_angle_rad) && std::isfinite(interleave_rad),
          "scanStationOffsets: the sweep's half angle and the interleave must be finite");
  std::vector<double> offsets;
  for (int k = 0; k < stations; ++k) {
    const double f = stations == 1 ? 0.0 : -1.0 + 2.0 * k / (stations - 1.0);
    offsets.push_back(f * sweep_half_angle_rad + k * interleave_rad);
  }
  return offsets;
}

ScanSwings scanStationSwings(const GrabManoeuvreChecker* checker, const machine::HeapKinematics& kinematics,
                             const Pose3& base_in_map, const machine::ArmJoints& arm, double cabin_yaw_rad,
                             const std::vector<double>& station_yaws_rad, const TargetStem& target,
                             double clearance_m) {
  require(std::isfinite(cabin_yaw_rad), "scanStationSwings: the cabin yaw must be finite");
  ScanSwings out;
  if (station_yaws_rad.empty()) return out;
  // The stations of `order` reached from the cabin yaw by a first swing of `turn`.
  const auto stationsFrom = [&](const std::vector<double>& order, double turn) {
    std::vector<double> yaws;
    for (double o : order) yaws.push_back(cabin_yaw_rad + turn + (o - order.front()));
    return yaws;
  };
  if (checker == nullptr) {
    out.yaws = stationsFrom(station_yaws_rad, wrapAngle(station_yaws_rad.front() - cabin_yaw_rad));
    return out;
  }
  const auto reachable = [&](const std::vector<double>& yaws) {
    std::vector<double> free;
    double from = cabin_yaw_rad;
    for (double to : yaws) {
      const SwingCheck c = checker->checkSwing(kinematics, base_in_map, arm, from, to - from, target, clearance_m);
      if (!c.free) {
        if (out.first_block.free) out.first_block = c;
        break;
      }
      free.push_back(to);
      from = to;
    }
    return free;
  };
  const std::vector<double> reversed(station_yaws_rad.rbegin(), station_yaws_rad.rend());
  std::vector<std::vector<double>> ways;
  for (const std::vector<double>& order : {station_yaws_rad, reversed}) {
    const double short_turn = wrapAngle(order.front() - cabin_yaw_rad);
    ways.push_back(stationsFrom(order, short_turn));
    ways.push_back(stationsFrom(order, short_turn - std::copysign(2.0 * M_PI, short_turn)));
  }
  for (const std::vector<double>& way : ways) {
    ++out.ways_tried;
    std::vector<double> free = reachable(way);
    if (free.size() > out.yaws.size()) out.yaws = std::move(free);
    if (out.yaws.size() == station_yaws_rad.size()) break;
  }
  return out;
}

Pose3 groundPose(const machine::HeapKinematics& kinematics, const mapping::GridMap& map, const std::string& layer,
                 const Pose2& pose) {
  require(map.has(layer), "groundPose: the map has no layer '" + layer + "'");
  require(std::isfinite(pose.x) && std::isfinite(pose.y) && std::isfinite(pose.yaw_rad),
          "groundPose: the pose must be finite");
  // Contacts in the heading frame (x forward, y left) and the ground under them.
  std::vector<Eigen::Vector2d> xy;
  std::vector<double> z;
  for (const Eigen::Vector2d& c : kinematics.neutralContactsXy()) {
    const Eigen::Vector2d w = pose.transform(c);
    if (!map.isInside(w)) continue;
    const float h = map.atPosition(layer, w);
    if (!std::isfinite(h)) continue;
    xy.push_back(c);
    z.push_back(static_cast<double>(h));
  }
  if (xy.size() < 3) {
    double mean = 0.0;
    for (double h : z) mean += h / static_cast<double>(z.size());
    return Pose3::fromPose2(pose, mean);
  }
  // z = a + b x + c y: roll atan(c), pitch -atan(b) (REP 103: nose up is a negative pitch).
  Eigen::MatrixXd P(static_cast<Eigen::Index>(xy.size()), 3);
  Eigen::VectorXd h(static_cast<Eigen::Index>(xy.size()));
  for (std::size_t i = 0; i < xy.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    P.row(r) << 1.0, xy[i].x(), xy[i].y();
    h(r) = z[i];
  }
  const Eigen::Vector3d plane = (P.transpose() * P).ldlt().solve(P.transpose() * h);
  double lift = 0.0;
  for (Eigen::Index r = 0; r < P.rows(); ++r) lift = std::max(lift, h(r) - P.row(r).dot(plane));
  return Pose3::fromRpy({pose.x, pose.y, plane(0) + lift}, std::atan(plane(2)), -std::atan(plane(1)), pose.yaw_rad);
}

std::vector<Pose3> restingPoses(const machine::HeapKinematics& kinematics, const mapping::GridMap& map,
                                const std::string& layer, const Pose2& pose) {
  require(map.has(layer), "restingPoses: the map has no layer '" + layer + "'");
  require(std::isfinite(pose.x) && std::isfinite(pose.y) && std::isfinite(pose.yaw_rad),
          "restingPoses: the pose must be finite");
  std::vector<Eigen::Vector3d> c;  // contacts in the heading frame with the ground's height
  for (const Eigen::Vector2d& xy : kinematics.neutralContactsXy()) {
    const Eigen::Vector2d w = pose.transform(xy);
    if (!map.isInside(w)) break;
    const float h = map.atPosition(layer, w);
    if (!std::isfinite(h)) break;
    c.emplace_back(xy.x(), xy.y(), static_cast<double>(h));
  }
  if (c.size() < 4) return {groundPose(kinematics, map, layer, pose)};
  std::vector<Pose3> out;
  for (std::size_t off = 0; off < c.size(); ++off) {
    // z = a + b x + c y through the three others; the chassis rests there when the fourth
    // wheel's ground is not above the plane.
    std::array<const Eigen::Vector3d*, 3> q{};
    int r = 0;
    for (std::size_t i = 0; i < c.size(); ++i)
      if (i != off) q[static_cast<std::size_t>(r++)] = &c[i];
    // The plane's normal n = (p1 - p0) x (p2 - p0): z = a + b x + c y with b = -n_x / n_z, c = -n_y / n_z.
    const Eigen::Vector3d n = (*q[1] - *q[0]).cross(*q[2] - *q[0]);
    if (std::abs(n.z()) < 1e-9) continue;  // three contacts in a vertical plane (never on a chassis)
    const Eigen::Vector3d plane(q[0]->z() + (n.x() * q[0]->x() + n.y() * q[0]->y()) / n.z(), -n.x() / n.z(),
                                -n.y() / n.z());
    if (c[off].z() > plane(0) + plane(1) * c[off].x() + plane(2) * c[off].y() + 1e-9) continue;
    out.push_back(Pose3::fromRpy({pose.x, pose.y, plane(0)}, std::atan(plane(2)), -std::atan(plane(1)), pose.yaw_rad));
  }
  if (out.empty()) out.push_back(groundPose(kinematics, map, layer, pose));
  return out;
}

void DriveBodyConfig::validate() const {
  require(std::isfinite(clearance_m) && clearance_m >= 0.0, "DriveBodyConfig.clearance_m must be finite and >= 0");
}

namespace {

double cross2(const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
}

// Counter-clockwise convex hull (Andrew's monotone chain) of a few points.
std::vector<Eigen::Vector2d> convexHull(std::vector<Eigen::Vector2d> p) {
  std::sort(p.begin(), p.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  std::vector<Eigen::Vector2d> h(2 * p.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross2(h[k - 2], h[k - 1], p[i]) <= 0.0) --k;
    h[k++] = p[i];
  }
  for (std::size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross2(h[k - 2], h[k - 1], p[i - 1]) <= 0.0) --k;
    h[k++] = p[i - 1];
  }
  h.resize(k > 1 ? k - 1 : k);
  return h;
}

double segmentDistance(const Eigen::Vector2d& q, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((q - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - q).norm();
}

// Signed distance from q to a counter-clockwise convex polygon: negative inside.
double hullDistance(const Eigen::Vector2d& q, const std::vector<Eigen::Vector2d>& hull) {
  double edge = std::numeric_limits<double>::infinity();
  bool inside = hull.size() >= 3;
  for (std::size_t i = 0; i < hull.size(); ++i) {
    const Eigen::Vector2d& a = hull[i];
    const Eigen::Vector2d& b = hull[(i + 1) % hull.size()];
    edge = std::min(edge, segmentDistance(q, a, b));
    if (cross2(a, b, q) < 0.0) inside = false;
  }
  return inside ? -edge : edge;
}

}  // namespace

DriveBodyCheck::DriveBodyCheck(std::vector<Trunk> trunks, const machine::HeapKinematics& kinematics,
                               const mapping::GridMap& map, const std::string& elevation_layer,
                               const machine::ArmJoints& arm, const GrabCheckConfig& links,
                               const DriveBodyConfig& config)
    : trunks_(std::move(trunks)), kinematics_(kinematics), layer_(elevation_layer), config_(config) {
  config_.validate();
  require(std::isfinite(arm.boom_rad) && std::isfinite(arm.dipper_rad) && std::isfinite(arm.telescope_m),
          "DriveBodyCheck: the arm joints must be finite");
  const machine::HeapKinematicsConfig& k = kinematics_.config();
  if (map.has(layer_)) {
    // A wheel stands on the median of the ground under its tyre, not on one cell: a map's
    // elevation holds single cells of what stands on the ground (a stone, a stem's edge,
    // brush), 0.2 m and more above it in 1 % of the cells of a simulated stand, and one such
    // cell under one wheel would tilt a plane through three. The median over the tyre's
    // diameter square (every 0.2 m), once for the map.
    elevation_ = map.emptyLike();
    const mapping::Layer& in = map.get(layer_);
    mapping::Layer& out = elevation_.add(layer_, std::numeric_limits<float>::quiet_NaN());
    const double res = map.resolution();
    const int step = std::max(1, static_cast<int>(std::lround(0.2 / res)));
    const int half = std::max(0, static_cast<int>(std::floor(k.wheel_radius_m / (step * res))));
    std::vector<float> patch;
    for (int iy = 0; iy < map.cellsY(); ++iy)
      for (int ix = 0; ix < map.cellsX(); ++ix) {
        patch.clear();
        for (int j = -half; j <= half; ++j)
          for (int i = -half; i <= half; ++i) {
            const int x = ix + i * step, y = iy + j * step;
            if (x < 0 || y < 0 || x >= map.cellsX() || y >= map.cellsY()) continue;
            const float h = in(y, x);
            if (std::isfinite(h)) patch.push_back(h);
          }
        const std::size_t samples = static_cast<std::size_t>((2 * half + 1) * (2 * half + 1));
        if (2 * patch.size() <= samples) continue;  // most of the tyre's ground unknown
        std::nth_element(patch.begin(), patch.begin() + static_cast<std::ptrdiff_t>(patch.size() / 2), patch.end());
        out(iy, ix) = patch[patch.size() / 2];
      }
    has_elevation_ = true;
  }
  // The cabin facing forward (cabin frame = base frame) and the arm in its x-z plane, as
  // GrabManoeuvreChecker::checkSwing places them.
  for (double sx : {-0.5, 0.5})
    for (double sy : {-0.5, 0.5})
      for (double z : {k.cabin_body_bottom_z_m, k.cabin_body_bottom_z_m + k.cabin_body_height_m})
        box_.emplace_back(k.cabin_body_x_m + sx * k.cabin_body_length_m, sy * k.cabin_body_width_m, z);
  const Eigen::Vector3d pivot(k.boom_pivot_x_m, 0.0, k.boom_pivot_z_m);
  const double a12 = arm.boom_rad + arm.dipper_rad;
  const Eigen::Vector3d elbow = pivot + k.boom_length_m * Eigen::Vector3d(std::cos(arm.boom_rad), 0.0, std::sin(arm.boom_rad));
  const Eigen::Vector3d tip = elbow + (k.dipper_length_m + arm.telescope_m) * Eigen::Vector3d(std::cos(a12), 0.0, std::sin(a12));
  const Eigen::Vector3d gripper = tip - Eigen::Vector3d(0.0, 0.0, k.gripper_drop_m);
  links_ = {{pivot, elbow}, {elbow, tip}, {tip, gripper}};
  link_radius_ = {links.boom_radius_m, links.dipper_radius_m, links.gripper_radius_m};
  for (const Eigen::Vector3d& p : box_) {
    reach_xy_ = std::max(reach_xy_, p.head<2>().norm());
    top_z_ = std::max(top_z_, std::abs(p.z()));
  }
  for (std::size_t i = 0; i < links_.size(); ++i)
    for (const Eigen::Vector3d& p : {links_[i].first, links_[i].second}) {
      reach_xy_ = std::max(reach_xy_, p.head<2>().norm() + link_radius_[i]);
      top_z_ = std::max(top_z_, std::abs(p.z()) + link_radius_[i]);
    }
  if (trunks_.empty()) return;
  Eigen::Vector2d lo = trunks_.front().position, hi = lo;
  for (const Trunk& t : trunks_) {
    lo = lo.cwiseMin(t.position);
    hi = hi.cwiseMax(t.position);
    max_trunk_radius_ = std::max(max_trunk_radius_, t.radius_m);
  }
  grid_min_ = lo;
  nx_ = static_cast<int>(std::floor((hi.x() - lo.x()) / cell_m_)) + 1;
  ny_ = static_cast<int>(std::floor((hi.y() - lo.y()) / cell_m_)) + 1;
  buckets_.assign(static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_), {});
  for (std::size_t i = 0; i < trunks_.size(); ++i) {
    const int ix = static_cast<int>(std::floor((trunks_[i].position.x() - lo.x()) / cell_m_));
    const int iy = static_cast<int>(std::floor((trunks_[i].position.y() - lo.y()) / cell_m_));
    buckets_[static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix)].push_back(i);
  }
}

std::vector<std::pair<std::size_t, double>> DriveBodyCheck::distances(const Pose2& pose, double within_m) const {
  std::vector<std::pair<std::size_t, double>> out;
  if (trunks_.empty()) return out;
  // The resting poses first: a body point h above the base moves at most h sin(tilt) in the
  // map's horizontal, so only the trunks within that reach of the level body are placed.
  const Eigen::Vector2d b = pose.translation();
  const std::vector<Pose3> rests =
      has_elevation_ ? restingPoses(kinematics_, elevation_, layer_, pose) : std::vector<Pose3>{Pose3::fromPose2(pose, 0.0)};
  double sin_tilt = 0.0;
  for (const Pose3& rest : rests) sin_tilt = std::max(sin_tilt, (rest.rotation * Eigen::Vector3d::UnitZ()).head<2>().norm());
  const double tilted_reach = reach_xy_ + top_z_ * sin_tilt + within_m;
  const double reach = tilted_reach + max_trunk_radius_;
  const int x0 = std::max(0, static_cast<int>(std::floor((b.x() - reach - grid_min_.x()) / cell_m_)));
  const int x1 = std::min(nx_ - 1, static_cast<int>(std::floor((b.x() + reach - grid_min_.x()) / cell_m_)));
  const int y0 = std::max(0, static_cast<int>(std::floor((b.y() - reach - grid_min_.y()) / cell_m_)));
  const int y1 = std::min(ny_ - 1, static_cast<int>(std::floor((b.y() + reach - grid_min_.y()) / cell_m_)));
  std::vector<std::size_t> candidates;
  for (int iy = y0; iy <= y1; ++iy)
    for (int ix = x0; ix <= x1; ++ix)
      for (std::size_t i : buckets_[static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix)])
        if ((trunks_[i].position - b).norm() - trunks_[i].radius_m <= tilted_reach) candidates.push_back(i);
  if (candidates.empty()) return out;
  std::vector<double> best(candidates.size(), std::numeric_limits<double>::infinity());
  for (std::size_t k = 0; k < rests.size(); ++k) {
    const Pose3& rest = rests[k];
    // Level or planar ground gives the same plane through every three contacts.
    bool seen = false;
    for (std::size_t m = 0; m < k && !seen; ++m)
      seen = rests[m].rotation.angularDistance(rest.rotation) < 1e-9 &&
             std::abs(rests[m].translation.z() - rest.translation.z()) < 1e-9;
    if (seen) continue;
    const Eigen::Isometry3d iso = rest.isometry();
    std::vector<Eigen::Vector2d> corners;
    corners.reserve(box_.size());
    for (const Eigen::Vector3d& p : box_) corners.push_back((iso * p).head<2>());
    const std::vector<Eigen::Vector2d> hull = convexHull(std::move(corners));
    std::array<std::pair<Eigen::Vector2d, Eigen::Vector2d>, 3> segs;
    for (std::size_t l = 0; l < links_.size() && l < segs.size(); ++l)
      segs[l] = {(iso * links_[l].first).head<2>(), (iso * links_[l].second).head<2>()};
    for (std::size_t j = 0; j < candidates.size(); ++j) {
      const Trunk& t = trunks_[candidates[j]];
      double d = hullDistance(t.position, hull) - t.radius_m;
      for (std::size_t l = 0; l < links_.size(); ++l)
        d = std::min(d, segmentDistance(t.position, segs[l].first, segs[l].second) - link_radius_[l] - t.radius_m);
      best[j] = std::min(best[j], d);
    }
  }
  for (std::size_t j = 0; j < candidates.size(); ++j)
    if (best[j] < within_m) out.emplace_back(candidates[j], best[j]);
  return out;
}

std::vector<std::pair<std::size_t, double>> DriveBodyCheck::near(const Pose2& pose) const {
  return distances(pose, config_.clearance_m);
}

bool DriveBodyCheck::isFree(const Pose2& pose, const Start* start) const {
  constexpr double kNoiseM = 1e-6;  // the start pose itself passes its own allowance
  for (const auto& [i, d] : distances(pose, config_.clearance_m)) {
    double need = config_.clearance_m;
    if (start != nullptr)
      for (const auto& [j, d0] : start->near)
        if (j == i) need = std::min(need, d0 - kNoiseM);
    if (d < need) return false;
  }
  return true;
}

double DriveBodyCheck::clearance(const Pose2& pose) const {
  double least = std::numeric_limits<double>::infinity();
  for (const auto& [i, d] : distances(pose, 1e3)) least = std::min(least, d);
  return least;
}

machine::ArmJoints ApproachSwingConfig::arm() const {
  machine::ArmJoints q;
  q.boom_rad = arm_boom_rad;
  q.dipper_rad = arm_dipper_rad;
  q.telescope_m = arm_telescope_m;
  return q;
}

void ApproachSwingConfig::validate() const {
  require(!station_offsets_rad.empty(), "ApproachSwingConfig.station_offsets_rad must hold at least one station");
  for (double o : station_offsets_rad)
    require(std::isfinite(o), "ApproachSwingConfig.station_offsets_rad must hold finite angles");
  require(std::isfinite(arm_boom_rad) && std::isfinite(arm_dipper_rad) && std::isfinite(arm_telescope_m),
          "ApproachSwingConfig.arm_* must be finite");
  require(std::isfinite(clearance_m) && clearance_m >= 0.0, "ApproachSwingConfig.clearance_m must be >= 0");
  require(std::isfinite(stop_position_tolerance_m) && stop_position_tolerance_m >= 0.0,
          "ApproachSwingConfig.stop_position_tolerance_m must be >= 0 (0 = the planned pose only)");
}

std::string ApproachSwingVerdict::describe() const {
  if (free) return "free";
  std::ostringstream os;
  os << "the " << (swing == "scan" ? "scan's swing" : "grab's turn to the tree") << " is blocked ("
     << stations_reached << " scan stations reached";
  if (stop_offset_m.norm() > 0.0) {
    os.setf(std::ios::fixed);
    os.precision(2);
    os << ", at a stop " << stop_offset_m.norm() << " m off the planned pose (" << stop_offset_m.x() << ", "
       << stop_offset_m.y() << ")";
    os.unsetf(std::ios::fixed);
    os.precision(6);
  }
  os << "): " << block.describe();
  return os.str();
}

ApproachSwingCheck::ApproachSwingCheck(std::shared_ptr<const GrabManoeuvreChecker> checker,
                                       const machine::HeapKinematics& kinematics, const mapping::GridMap& map,
                                       const ApproachSwingConfig& config)
    : checker_(std::move(checker)), kinematics_(kinematics), config_(config) {
  require(checker_ != nullptr, "ApproachSwingCheck: the grab checker must not be null");
  config_.validate();
  if (map.has(config_.elevation_layer)) {
    elevation_ = map.emptyLike();
    elevation_.add(config_.elevation_layer, map.get(config_.elevation_layer));
    has_elevation_ = true;
  }
}

Pose3 ApproachSwingCheck::basePose(const Pose2& pose) const {
  if (!has_elevation_) return Pose3::fromPose2(pose, 0.0);
  return groundPose(kinematics_, elevation_, config_.elevation_layer, pose);
}

std::vector<Pose2> ApproachSwingCheck::stopPoses(const Pose2& pose) const {
  std::vector<Pose2> out{pose};
  const double t = config_.stop_position_tolerance_m;
  if (t <= 0.0) return out;
  for (int k = 0; k < 8; ++k) {
    const double a = pose.yaw_rad + k * M_PI / 4.0;
    out.emplace_back(pose.x + t * std::cos(a), pose.y + t * std::sin(a), pose.yaw_rad);
  }
  return out;
}

ApproachSwingVerdict ApproachSwingCheck::check(const Pose2& pose, const Eigen::Vector2d& target) const {
  const std::vector<Pose2> stops = stopPoses(pose);
  ApproachSwingVerdict v = checkAt(pose, target);
  v.stops_tested = 1;
  bool part_seen = !v.full_scan;
  for (std::size_t i = 1; i < stops.size() && v.free; ++i) {
    ApproachSwingVerdict w = checkAt(stops[i], target);
    ++v.stops_tested;
    const Eigen::Vector2d offset = stops[i].translation() - pose.translation();
    v.stations_reached = std::min(v.stations_reached, w.stations_reached);
    if (!w.free) {
      v.free = false;
      v.full_scan = v.full_scan && w.full_scan;
      v.swing = w.swing;
      v.block = w.block;
      v.stop_offset_m = offset;
    } else if (!w.full_scan) {
      v.full_scan = false;
      if (!part_seen) {
        v.block = w.block;
        v.stop_offset_m = offset;
        part_seen = true;
      }
    }
  }
  return v;
}

ApproachSwingVerdict ApproachSwingCheck::checkAt(const Pose2& pose, const Eigen::Vector2d& target) const {
  ApproachSwingVerdict v;
  v.base = basePose(pose);
  const Eigen::Vector2d rel = pose.inverse().transform(target);
  const double bearing = std::atan2(rel.y(), rel.x());
  std::vector<double> stations;
  for (double o : config_.station_offsets_rad) stations.push_back(bearing + o);
  const machine::ArmJoints arm = config_.arm();
  // The machine arrives with the cabin facing the driving direction.
  const ScanSwings scan =
      scanStationSwings(checker_.get(), kinematics_, v.base, arm, 0.0, stations, target, config_.clearance_m);
  v.stations_reached = static_cast<int>(scan.yaws.size());
  v.full_scan = scan.yaws.size() == stations.size();
  v.block = scan.first_block;
  if (scan.yaws.empty()) {  // the mission refuses to scan from here
    v.free = false;
    v.swing = "scan";
    return v;
  }
  // The grab's turn (ArmPlanner: the short way from the cabin's yaw to the tree).
  const double last = scan.yaws.back();
  const SwingCheck turn = checker_->checkSwing(kinematics_, v.base, arm, last, wrapAngle(bearing - last), target,
                                               config_.clearance_m);
  if (!turn.free) {
    v.free = false;
    v.swing = "grab_turn";
    v.block = turn;
  }
  return v;
}

}  // namespace sylva::planning
