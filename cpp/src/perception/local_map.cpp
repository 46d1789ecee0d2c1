// LocalMapAssembler and SelfFilter (paper Sec. 6).
#include "sylva/perception/local_map.hpp"

#include <cmath>

#include "pcl_ops.hpp"
#include "sylva/perception/tree_detector.hpp"

namespace sylva::perception {

void LocalMapAssemblerConfig::validate() const {
  require(cabin_joint_xyz_m.size() == 3, "LocalMapAssemblerConfig.cabin_joint_xyz_m must have 3 values [x, y, z]");
  require(cabin_crop_box_m.empty() || cabin_crop_box_m.size() == 6,
          "LocalMapAssemblerConfig.cabin_crop_box_m must be empty or [x_min, y_min, z_min, x_max, y_max, z_max]");
  if (cabin_crop_box_m.size() == 6) {
    for (int a = 0; a < 3; ++a)
      require(cabin_crop_box_m[static_cast<std::size_t>(a)] < cabin_crop_box_m[static_cast<std::size_t>(a + 3)],
              "LocalMapAssemblerConfig.cabin_crop_box_m needs min < max on every axis");
  }
  require(voxel_size_m >= 0, "LocalMapAssemblerConfig.voxel_size_m must be >= 0");
  require(min_range_m >= 0, "LocalMapAssemblerConfig.min_range_m must be >= 0");
  require(icp_max_correspondence_m > 0, "LocalMapAssemblerConfig.icp_max_correspondence_m must be > 0");
  require(icp_max_iterations > 0, "LocalMapAssemblerConfig.icp_max_iterations must be > 0");
}

LocalMapAssembler::LocalMapAssembler(const LocalMapAssemblerConfig& config) : config_(config) { config_.validate(); }

void LocalMapAssembler::setSensorExtrinsic(const std::string& sensor, const Eigen::Isometry3d& cabin_T_sensor) {
  for (auto& e : extrinsics_) {
    if (e.first == sensor) {
      e.second = cabin_T_sensor;
      return;
    }
  }
  extrinsics_.emplace_back(sensor, cabin_T_sensor);
}

Eigen::Isometry3d LocalMapAssembler::localFromBase(double roll_rad, double pitch_rad) const {
  // Gravity-aligned frame with the base's heading: undo roll and pitch (ZYX convention, yaw 0).
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = (Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return t;
}

Eigen::Isometry3d LocalMapAssembler::sensorPose(const std::string& sensor, double roll_rad, double pitch_rad,
                                                double yaw_rad) const {
  const Eigen::Isometry3d* ext = nullptr;
  for (const auto& e : extrinsics_)
    if (e.first == sensor) ext = &e.second;
  require(ext != nullptr, "LocalMapAssembler: no extrinsic calibration for sensor '" + sensor +
                              "' (call setSensorExtrinsic)");
  Eigen::Isometry3d base_T_cabin = Eigen::Isometry3d::Identity();
  base_T_cabin.translation() =
      Eigen::Vector3d(config_.cabin_joint_xyz_m[0], config_.cabin_joint_xyz_m[1], config_.cabin_joint_xyz_m[2]);
  base_T_cabin.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return localFromBase(roll_rad, pitch_rad) * base_T_cabin * (*ext);
}

PointCloud LocalMapAssembler::assemble(const std::vector<SweepScan>& scans, LocalMapReport* report) const {
  LocalMapReport rep;
  rep.scans = scans.size();
  require(scans.empty() || scans.front().cabin_yaw_rad.has_value(),
          "LocalMapAssembler.assemble: the first scan needs a cabin yaw reading (ICP needs a map to align to)");
  PointMatrix map(0, 3);
  std::vector<Eigen::Index> dummy;
  double last_yaw = 0.0;
  const auto& box = config_.cabin_crop_box_m;
  for (std::size_t s = 0; s < scans.size(); ++s) {
    const auto& sc = scans[s];
    sc.points.validate(("LocalMapAssembler scan " + std::to_string(s)).c_str());
    rep.points_in += sc.points.size();
    // Range gate and the arm-reach crop in the cabin frame (the cabin frame is the sensor
    // frame moved by the extrinsic only, so the crop needs no joint state).
    const Eigen::Isometry3d* ext = nullptr;
    for (const auto& e : extrinsics_)
      if (e.first == sc.sensor) ext = &e.second;
    require(ext != nullptr, "LocalMapAssembler: no extrinsic calibration for sensor '" + sc.sensor + "'");
    std::vector<Eigen::Vector3d> cabin_pts;
    std::vector<double> stamps;  // kept-point timestamps when the yaw is interpolated
    const bool per_point_yaw = sc.cabin_yaw_rad && sc.cabin_yaw_rate_radps != 0.0 && sc.points.hasTimestamp();
    const double yaw_stamp = per_point_yaw && !std::isfinite(sc.cabin_yaw_stamp_s) && sc.points.size() > 0
                                 ? sc.points.timestamp.front()
                                 : sc.cabin_yaw_stamp_s;
    cabin_pts.reserve(sc.points.size());
    for (std::size_t i = 0; i < sc.points.size(); ++i) {
      Eigen::Vector3d p = sc.points.point(i) + sc.points.origin();
      if (p.norm() < config_.min_range_m) continue;
      Eigen::Vector3d c = (*ext) * p;
      if (box.size() == 6 && (c.x() < box[0] || c.y() < box[1] || c.z() < box[2] || c.x() > box[3] ||
                              c.y() > box[4] || c.z() > box[5]))
        continue;
      cabin_pts.push_back(p);
      if (per_point_yaw) stamps.push_back(sc.points.timestamp[i]);
    }
    PointMatrix sensor_pts(static_cast<Eigen::Index>(cabin_pts.size()), 3);
    for (std::size_t i = 0; i < cabin_pts.size(); ++i) sensor_pts.row(static_cast<Eigen::Index>(i)) = cabin_pts[i].transpose();
    Eigen::Isometry3d pose;
    if (sc.cabin_yaw_rad) {
      last_yaw = *sc.cabin_yaw_rad;
      pose = sensorPose(sc.sensor, sc.chassis_roll_rad, sc.chassis_pitch_rad, last_yaw);
    } else {
      Eigen::Isometry3d guess = sensorPose(sc.sensor, sc.chassis_roll_rad, sc.chassis_pitch_rad, last_yaw);
      auto r = detail::icp(sensor_pts, map, guess, config_.icp_max_correspondence_m, config_.icp_max_iterations);
      pose = r.converged ? r.transform : guess;
      ++rep.scans_by_icp;
      rep.icp_fitness.push_back(r.fitness);
      // Recover the yaw ICP found, so that the next scan without a reading starts from it.
      Eigen::Isometry3d base_T_sensor = localFromBase(sc.chassis_roll_rad, sc.chassis_pitch_rad).inverse() * pose;
      Eigen::Matrix3d yaw_rot = base_T_sensor.linear() * ext->linear().transpose();
      last_yaw = std::atan2(yaw_rot(1, 0), yaw_rot(0, 0));
    }
    PointMatrix moved(sensor_pts.rows(), 3);
    if (per_point_yaw) {
      // local_T_sensor(yaw) = L(roll, pitch) * T(joint) * Rz(yaw) * ext, per point.
      const Eigen::Isometry3d lead = sensorPose(sc.sensor, sc.chassis_roll_rad, sc.chassis_pitch_rad, 0.0) * ext->inverse();
      for (Eigen::Index i = 0; i < sensor_pts.rows(); ++i) {
        const double yaw = *sc.cabin_yaw_rad + sc.cabin_yaw_rate_radps * (stamps[static_cast<std::size_t>(i)] - yaw_stamp);
        const Eigen::Vector3d c = (*ext) * Eigen::Vector3d(sensor_pts.row(i).transpose());
        moved.row(i) = (lead * (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * c)).transpose();
      }
      last_yaw = *sc.cabin_yaw_rad + sc.cabin_yaw_rate_radps * ((stamps.empty() ? yaw_stamp : stamps.back()) - yaw_stamp);
    } else {
      for (Eigen::Index i = 0; i < sensor_pts.rows(); ++i)
        moved.row(i) = (pose * Eigen::Vector3d(sensor_pts.row(i).transpose())).transpose();
    }
    PointMatrix grown(map.rows() + moved.rows(), 3);
    grown << map, moved;
    map.swap(grown);
  }
  std::vector<std::size_t> keep = voxelDownsampleIndices(map, config_.voxel_size_m);
  PointMatrix out(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t k = 0; k < keep.size(); ++k) out.row(static_cast<Eigen::Index>(k)) = map.row(static_cast<Eigen::Index>(keep[k]));
  rep.points_out = keep.size();
  if (report) *report = rep;
  return PointCloud(std::move(out));
}

BodyShape BodyShape::box(const std::string& name, const Eigen::Isometry3d& pose, const Eigen::Vector3d& half_extents_m) {
  require((half_extents_m.array() > 0).all(), "BodyShape.box '" + name + "': half extents must be > 0");
  BodyShape s;
  s.kind = Kind::Box;
  s.name = name;
  s.pose = pose;
  s.half_extents_m = half_extents_m;
  return s;
}

BodyShape BodyShape::cylinder(const std::string& name, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                              double radius_m) {
  require(radius_m > 0, "BodyShape.cylinder '" + name + "': radius must be > 0");
  require((b - a).norm() > 0, "BodyShape.cylinder '" + name + "': the axis end points coincide");
  BodyShape s;
  s.kind = Kind::Cylinder;
  s.name = name;
  s.a = a;
  s.b = b;
  s.radius_m = radius_m;
  return s;
}

bool BodyShape::contains(const Eigen::Vector3d& p, double padding_m) const {
  if (kind == Kind::Box) {
    Eigen::Vector3d q = pose.inverse() * p;
    return (q.cwiseAbs().array() <= (half_extents_m.array() + padding_m)).all();
  }
  Eigen::Vector3d axis = b - a;
  double len = axis.norm();
  Eigen::Vector3d u = axis / len;
  double t = (p - a).dot(u);
  if (t < -padding_m || t > len + padding_m) return false;
  return (p - a - t * u).norm() <= radius_m + padding_m;
}

SelfFilter::SelfFilter(const SelfFilterConfig& config) : config_(config) { config_.validate(); }

void SelfFilter::setShapes(std::vector<BodyShape> shapes) { shapes_ = std::move(shapes); }

std::vector<bool> SelfFilter::keepMask(const PointCloud& cloud, const Eigen::Isometry3d& base_T_cloud) const {
  std::vector<bool> keep(cloud.size(), true);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    Eigen::Vector3d p = base_T_cloud * (cloud.point(i) + cloud.origin());
    for (const auto& s : shapes_) {
      if (s.contains(p, config_.padding_m)) {
        keep[i] = false;
        break;
      }
    }
  }
  return keep;
}

SelfFilterResult SelfFilter::filter(const PointCloud& cloud, const Eigen::Isometry3d& base_T_cloud) const {
  SelfFilterResult r;
  r.removed_per_shape.assign(shapes_.size(), 0);
  std::vector<bool> keep(cloud.size(), true);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    Eigen::Vector3d p = base_T_cloud * (cloud.point(i) + cloud.origin());
    for (std::size_t k = 0; k < shapes_.size(); ++k) {
      if (shapes_[k].contains(p, config_.padding_m)) {
        keep[i] = false;
        ++r.removed_per_shape[k];
        ++r.removed;
        break;
      }
    }
  }
  r.cloud = cloud.select(keep);
  return r;
}

}  // namespace sylva::perception
