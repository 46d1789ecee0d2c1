// The handheld mapping walk (paper Sec. 3.1): boustrophedon lanes bent around trunks,
// LiDAR keyframes along the walk, world-frame accumulation, voxel downsampling.
#include "sylva/sim/handheld_walk.hpp"

#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>

#include "sim_util.hpp"
#include "sylva/core/error.hpp"

namespace sylva::sim {

void HandheldWalkConfig::visitFields(FieldVisitor& v) {
  v.field("lane_spacing_m", lane_spacing_m);
  v.field("border_margin_m", border_margin_m);
  v.field("walking_speed_mps", walking_speed_mps);
  v.field("sensor_height_m", sensor_height_m);
  v.field("gait_bob_amplitude_m", gait_bob_amplitude_m);
  v.field("gait_frequency_hz", gait_frequency_hz);
  v.field("sway_amplitude_rad", sway_amplitude_rad);
  v.field("sensor_pitch_rad", sensor_pitch_rad);
  v.field("keyframe_spacing_m", keyframe_spacing_m);
  v.field("trunk_clearance_m", trunk_clearance_m);
  v.field("voxel_size_m", voxel_size_m);
  v.field("drift_m_per_sqrt_m", drift_m_per_sqrt_m);
  v.nested("lidar", lidar);
  v.field("seed", seed);
}

void HandheldWalkConfig::validate() const {
  require(std::isfinite(lane_spacing_m) && lane_spacing_m > 0.5, "HandheldWalkConfig.lane_spacing_m must be > 0.5");
  require(std::isfinite(border_margin_m) && border_margin_m >= 0.0, "HandheldWalkConfig.border_margin_m must be >= 0");
  require(std::isfinite(walking_speed_mps) && walking_speed_mps > 0.0 && walking_speed_mps <= 5.0,
          "HandheldWalkConfig.walking_speed_mps must be in (0, 5]");
  require(std::isfinite(sensor_height_m) && sensor_height_m > 0.2 && sensor_height_m < 5.0,
          "HandheldWalkConfig.sensor_height_m must be in (0.2, 5)");
  require(std::isfinite(gait_bob_amplitude_m) && gait_bob_amplitude_m >= 0.0 && gait_bob_amplitude_m < 0.5,
          "HandheldWalkConfig.gait_bob_amplitude_m must be in [0, 0.5)");
  require(std::isfinite(gait_frequency_hz) && gait_frequency_hz >= 0.0, "HandheldWalkConfig.gait_frequency_hz must be >= 0");
  require(std::isfinite(sway_amplitude_rad) && sway_amplitude_rad >= 0.0 && sway_amplitude_rad < 0.5,
          "HandheldWalkConfig.sway_amplitude_rad must be in [0, 0.5)");
  require(std::isfinite(sensor_pitch_rad) && std::abs(sensor_pitch_rad) < 1.2,
          "HandheldWalkConfig.sensor_pitch_rad must be in (-1.2, 1.2)");
  require(std::isfinite(keyframe_spacing_m) && keyframe_spacing_m > 0.05,
          "HandheldWalkConfig.keyframe_spacing_m must be > 0.05");
  require(std::isfinite(trunk_clearance_m) && trunk_clearance_m >= 0.0, "HandheldWalkConfig.trunk_clearance_m must be >= 0");
  require(std::isfinite(voxel_size_m) && voxel_size_m >= 0.0, "HandheldWalkConfig.voxel_size_m must be >= 0 (0 = keep all)");
  require(std::isfinite(drift_m_per_sqrt_m) && drift_m_per_sqrt_m >= 0.0,
          "HandheldWalkConfig.drift_m_per_sqrt_m must be >= 0");
  require(seed >= 0, "HandheldWalkConfig.seed must be >= 0");
  lidar.validate();
}

std::vector<Eigen::Vector2d> handheldWalkPath(const ForestWorld& world, const HandheldWalkConfig& config) {
  config.validate();
  const double sx = world.config().size_x_m, sy = world.config().size_y_m;
  const double m = std::min({config.border_margin_m, 0.45 * sx, 0.45 * sy});
  // Lanes along x at y = m, m + spacing, ..., walked alternately forth and back.
  std::vector<double> lanes;
  const int n_lanes = std::max(1, static_cast<int>(std::floor((sy - 2.0 * m) / config.lane_spacing_m)) + 1);
  const double spacing = n_lanes > 1 ? (sy - 2.0 * m) / (n_lanes - 1) : 0.0;
  for (int i = 0; i < n_lanes; ++i) lanes.push_back(n_lanes > 1 ? m + spacing * i : 0.5 * sy);
  std::vector<Eigen::Vector2d> corners;
  const Eigen::Vector2d& o = world.standMin();  // (0, 0) unless the stand was described elsewhere
  for (int i = 0; i < n_lanes; ++i) {
    const bool fwd = (i % 2) == 0;
    corners.emplace_back(o.x() + (fwd ? m : sx - m), o.y() + lanes[static_cast<std::size_t>(i)]);
    corners.emplace_back(o.x() + (fwd ? sx - m : m), o.y() + lanes[static_cast<std::size_t>(i)]);
  }
  // Densify to 0.25 m.
  std::vector<Eigen::Vector2d> path;
  for (std::size_t i = 0; i + 1 < corners.size(); ++i) {
    const Eigen::Vector2d a = corners[i], b = corners[i + 1];
    const int steps = std::max(1, static_cast<int>(std::ceil((b - a).norm() / 0.25)));
    for (int k = 0; k < steps; ++k) path.push_back(a + (b - a) * (static_cast<double>(k) / steps));
  }
  path.push_back(corners.back());
  // Step around trunks (and stumps): push path points out of each clearance disc, then smooth.
  for (int iter = 0; iter < 4; ++iter) {
    for (Eigen::Vector2d& p : path) {
      for (const TreeTruth& t : world.trees()) {
        const double need = 0.5 * t.dbh_m * 1.2 + config.trunk_clearance_m;
        const Eigen::Vector2d d = p - t.position;
        const double dist = d.norm();
        if (dist < need) p = t.position + (dist > 1e-6 ? d / dist : Eigen::Vector2d(0.0, 1.0)) * need;
      }
      for (const StumpTruth& s : world.stumps()) {
        const double need = s.radius_m + 0.3;
        const Eigen::Vector2d d = p - s.base.head<2>();
        const double dist = d.norm();
        if (dist < need) p = s.base.head<2>() + (dist > 1e-6 ? d / dist : Eigen::Vector2d(0.0, 1.0)) * need;
      }
    }
    std::vector<Eigen::Vector2d> smooth = path;
    for (std::size_t i = 1; i + 1 < path.size(); ++i) smooth[i] = 0.25 * path[i - 1] + 0.5 * path[i] + 0.25 * path[i + 1];
    path.swap(smooth);
  }
  return path;
}

std::vector<std::size_t> voxelDownsampleIndices(const PointMatrix& xyz, double voxel_size_m) {
  require(std::isfinite(voxel_size_m) && voxel_size_m > 0.0, "voxelDownsampleIndices: voxel_size_m must be > 0");
  const std::size_t n = static_cast<std::size_t>(xyz.rows());
  if (n == 0) return {};
  const Eigen::RowVector3d lo = xyz.colwise().minCoeff();
  const double inv = 1.0 / voxel_size_m;
  std::vector<std::pair<std::uint64_t, std::size_t>> keys(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Index r = static_cast<Eigen::Index>(i);
    const auto q = [&](int c) {
      return static_cast<std::uint64_t>(std::floor((xyz(r, c) - lo[c]) * inv)) & 0x1FFFFFull;  // 21 bits per axis
    };
    keys[i] = {(q(0) << 42) | (q(1) << 21) | q(2), i};
  }
  // Pairs are unique (index), so the parallel sort's result is deterministic.
  tbb::parallel_sort(keys.begin(), keys.end());
  std::vector<std::size_t> keep;
  for (std::size_t i = 0; i < n; ++i)
    if (i == 0 || keys[i].first != keys[i - 1].first) keep.push_back(keys[i].second);  // first point of the voxel
  std::sort(keep.begin(), keep.end());
  return keep;
}

MappingRun simulateHandheldWalk(const ForestWorld& world, const HandheldWalkConfig& config,
                                const ProgressCallback& progress) {
  config.validate();
  const std::vector<Eigen::Vector2d> path = handheldWalkPath(world, config);
  std::vector<double> s_acc(path.size(), 0.0);
  for (std::size_t i = 1; i < path.size(); ++i) s_acc[i] = s_acc[i - 1] + (path[i] - path[i - 1]).norm();
  MappingRun run;
  run.walk_length_m = s_acc.back();
  const LidarSimulator lidar(config.lidar);
  const double sweep_s = 1.0 / config.lidar.rate_hz;
  Rng drift_rng(mixSeed(static_cast<std::uint64_t>(config.seed), 77));
  Eigen::Vector3d drift = Eigen::Vector3d::Zero();

  // Pose along the walk at arc length s (heading from the path tangent).
  const auto poseAt = [&](double s) {
    s = std::clamp(s, 0.0, run.walk_length_m);
    const std::size_t i = std::min<std::size_t>(
        static_cast<std::size_t>(std::upper_bound(s_acc.begin(), s_acc.end(), s) - s_acc.begin()), path.size() - 1);
    const std::size_t i0 = i == 0 ? 0 : i - 1;
    const double seg = s_acc[i] - s_acc[i0];
    const double f = seg > 1e-9 ? (s - s_acc[i0]) / seg : 0.0;
    const Eigen::Vector2d p = path[i0] + f * (path[i] - path[i0]);
    const Eigen::Vector2d tan = (path[std::min(i + 2, path.size() - 1)] - path[i0 > 0 ? i0 - 1 : 0]);
    const double yaw = std::atan2(tan.y(), tan.x());
    const double t = s / config.walking_speed_mps;
    const double w = 2.0 * M_PI * config.gait_frequency_hz * t;
    const double z = world.terrainHeight(p.x(), p.y()) + config.sensor_height_m + config.gait_bob_amplitude_m * std::sin(w);
    const double roll = config.sway_amplitude_rad * std::sin(0.5 * w);
    const double pitch = config.sensor_pitch_rad + 0.5 * config.sway_amplitude_rad * std::sin(w + 1.0);
    return Pose3::fromRpy({p.x(), p.y(), z}, roll, pitch, yaw);
  };

  const int n_key = std::max(1, static_cast<int>(std::floor(run.walk_length_m / config.keyframe_spacing_m)) + 1);
  std::vector<LidarScan> scans(static_cast<std::size_t>(n_key));
  for (int k = 0; k < n_key; ++k) {
    const double s = std::min(k * config.keyframe_spacing_m, run.walk_length_m);
    const double t = s / config.walking_speed_mps;
    const Pose3 start = poseAt(s);
    const Pose3 end = poseAt(s + config.walking_speed_mps * sweep_s);
    ScanOptions opt;
    opt.frame = ScanFrame::World;
    opt.start_time_s = t;
    scans[static_cast<std::size_t>(k)] =
        lidar.scan(world, start, end, mixSeed(static_cast<std::uint64_t>(config.seed), static_cast<std::uint64_t>(k) + 1000), opt);
    if (config.drift_m_per_sqrt_m > 0.0 && k > 0) {
      const double sd = config.drift_m_per_sqrt_m * std::sqrt(config.keyframe_spacing_m);
      drift += sd * Eigen::Vector3d(drift_rng.normal(), drift_rng.normal(), 0.3 * drift_rng.normal());
    }
    // The recorded map (and trajectory) carry the accumulated drift of the SLAM estimate.
    if (config.drift_m_per_sqrt_m > 0.0) scans[static_cast<std::size_t>(k)].cloud.xyz().rowwise() += drift.transpose();
    run.trajectory.emplace_back(start.translation + drift, start.rotation);
    run.trajectory_time_s.push_back(t);
    run.rays_cast += scans[static_cast<std::size_t>(k)].rays_cast;
    if (progress) progress("handheld walk: scanning", static_cast<double>(k + 1) / n_key);
  }
  std::size_t total = 0;
  for (const LidarScan& sc : scans) total += sc.cloud.size();
  run.raw_points = total;
  PointCloud all;
  all.xyz().resize(static_cast<Eigen::Index>(total), 3);
  all.intensity.resize(total);
  all.timestamp.resize(total);
  std::vector<std::uint8_t> cls(total);
  std::size_t o = 0;
  for (LidarScan& sc : scans) {
    const std::size_t m = sc.cloud.size();
    all.xyz().block(static_cast<Eigen::Index>(o), 0, static_cast<Eigen::Index>(m), 3) = sc.cloud.xyz();
    std::copy(sc.cloud.intensity.begin(), sc.cloud.intensity.end(), all.intensity.begin() + static_cast<std::ptrdiff_t>(o));
    std::copy(sc.cloud.timestamp.begin(), sc.cloud.timestamp.end(), all.timestamp.begin() + static_cast<std::ptrdiff_t>(o));
    std::copy(sc.surface_class.begin(), sc.surface_class.end(), cls.begin() + static_cast<std::ptrdiff_t>(o));
    o += m;
    sc = LidarScan();  // free as we go
  }
  if (progress) progress("handheld walk: voxel downsampling", 0.0);
  if (config.voxel_size_m > 0.0) {
    const std::vector<std::size_t> keep = voxelDownsampleIndices(all.xyz(), config.voxel_size_m);
    run.cloud = all.select(keep);
    run.surface_class.resize(keep.size());
    for (std::size_t i = 0; i < keep.size(); ++i) run.surface_class[i] = cls[keep[i]];
  } else {
    run.cloud = std::move(all);
    run.surface_class = std::move(cls);
  }
  if (progress) progress("handheld walk: done", 1.0);
  return run;
}

}  // namespace sylva::sim
