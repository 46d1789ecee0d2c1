#include "sylva/planning/approach_swings.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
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
