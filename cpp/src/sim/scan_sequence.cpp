// Scan sequences along a handheld walk or a machine drive, with ground truth and a
// drifting odometry prior.
#include "sylva/sim/scan_sequence.hpp"

#include <algorithm>
#include <cmath>

#include "sim_util.hpp"
#include "sylva/core/error.hpp"

namespace sylva::sim {

void ScanSequenceConfig::visitFields(FieldVisitor& v) {
  v.field("platform", platform);
  v.nested("walk", walk);
  v.field("scan_spacing_m", scan_spacing_m);
  v.field("max_length_m", max_length_m);
  v.field("machine_speed_mps", machine_speed_mps);
  v.field("machine_sensor_x_m", machine_sensor_x_m);
  v.field("machine_sensor_z_m", machine_sensor_z_m);
  v.field("machine_fov_rad", machine_fov_rad);
  v.field("machine_lane_offset_m", machine_lane_offset_m);
  v.field("odometry_translation_noise", odometry_translation_noise);
  v.field("odometry_yaw_noise_rad_per_m", odometry_yaw_noise_rad_per_m);
  v.field("odometry_yaw_bias_rad_per_m", odometry_yaw_bias_rad_per_m);
  v.field("odometry_scale_error", odometry_scale_error);
  v.field("odometry_roll_pitch_noise_rad", odometry_roll_pitch_noise_rad);
  v.field("gyro_rate_hz", gyro_rate_hz);
  v.field("gyro_noise_density_radps_per_sqrt_hz", gyro_noise_density_radps_per_sqrt_hz);
  v.field("gyro_bias_random_walk_radps_per_sqrt_s", gyro_bias_random_walk_radps_per_sqrt_s);
  v.field("gyro_initial_bias_radps", gyro_initial_bias_radps);
  v.field("world_frame", world_frame);
  v.field("seed", seed);
}

void ScanSequenceConfig::validate() const {
  require(platform == "handheld" || platform == "machine",
          "ScanSequenceConfig.platform must be 'handheld' or 'machine', got '" + platform + "'");
  walk.validate();
  require(std::isfinite(scan_spacing_m) && scan_spacing_m >= 0.02 && scan_spacing_m <= 20.0,
          "ScanSequenceConfig.scan_spacing_m must be in [0.02, 20]");
  require(std::isfinite(max_length_m) && max_length_m >= 0.0, "ScanSequenceConfig.max_length_m must be >= 0 (0 = whole path)");
  require(std::isfinite(machine_speed_mps) && machine_speed_mps > 0.0 && machine_speed_mps <= 5.0,
          "ScanSequenceConfig.machine_speed_mps must be in (0, 5]");
  require(std::isfinite(machine_sensor_x_m) && std::abs(machine_sensor_x_m) < 10.0,
          "ScanSequenceConfig.machine_sensor_x_m must be in (-10, 10)");
  require(std::isfinite(machine_sensor_z_m) && machine_sensor_z_m > 0.2 && machine_sensor_z_m < 10.0,
          "ScanSequenceConfig.machine_sensor_z_m must be in (0.2, 10)");
  require(std::isfinite(machine_fov_rad) && machine_fov_rad > 0.1 && machine_fov_rad <= 2.0 * M_PI,
          "ScanSequenceConfig.machine_fov_rad must be in (0.1, 2 pi]");
  require(std::isfinite(machine_lane_offset_m) && machine_lane_offset_m >= 0.0,
          "ScanSequenceConfig.machine_lane_offset_m must be >= 0");
  const auto nonneg = [](double x, const char* name) {
    require(std::isfinite(x) && x >= 0.0 && x < 1.0, std::string("ScanSequenceConfig.") + name + " must be in [0, 1)");
  };
  nonneg(odometry_translation_noise, "odometry_translation_noise");
  nonneg(odometry_yaw_noise_rad_per_m, "odometry_yaw_noise_rad_per_m");
  require(std::isfinite(odometry_yaw_bias_rad_per_m) && std::abs(odometry_yaw_bias_rad_per_m) < 1.0,
          "ScanSequenceConfig.odometry_yaw_bias_rad_per_m must be in (-1, 1)");
  require(std::isfinite(odometry_scale_error) && std::abs(odometry_scale_error) < 0.5,
          "ScanSequenceConfig.odometry_scale_error must be in (-0.5, 0.5)");
  nonneg(odometry_roll_pitch_noise_rad, "odometry_roll_pitch_noise_rad");
  require(std::isfinite(gyro_rate_hz) && (gyro_rate_hz == 0.0 || (gyro_rate_hz >= 20.0 && gyro_rate_hz <= 10000.0)),
          "ScanSequenceConfig.gyro_rate_hz must be 0 (no gyro) or in [20, 10000]");
  nonneg(gyro_noise_density_radps_per_sqrt_hz, "gyro_noise_density_radps_per_sqrt_hz");
  nonneg(gyro_bias_random_walk_radps_per_sqrt_s, "gyro_bias_random_walk_radps_per_sqrt_s");
  nonneg(gyro_initial_bias_radps, "gyro_initial_bias_radps");
  require(seed >= 0, "ScanSequenceConfig.seed must be >= 0");
}

namespace {

std::vector<Eigen::Vector2d> densify(const std::vector<Eigen::Vector2d>& corners, double step) {
  std::vector<Eigen::Vector2d> path;
  for (std::size_t i = 0; i + 1 < corners.size(); ++i) {
    const Eigen::Vector2d a = corners[i], b = corners[i + 1];
    const int steps = std::max(1, static_cast<int>(std::ceil((b - a).norm() / step)));
    for (int k = 0; k < steps; ++k) path.push_back(a + (b - a) * (static_cast<double>(k) / steps));
  }
  path.push_back(corners.back());
  return path;
}

}  // namespace

std::vector<Eigen::Vector2d> scanSequencePath(const ForestWorld& world, const ScanSequenceConfig& config) {
  config.validate();
  if (config.platform == "handheld" || world.config().layout != "alley") return handheldWalkPath(world, config.walk);
  // Machine in an alley: out along one side of the centre line, a wide turn at the far
  // end, back along the other side (the return lane re-observes what the way out saw, the
  // loop closures of a real drive). The line is clipped to the stand minus the margin.
  const Eigen::Vector2d c = world.alleyPoint(), d = world.alleyDirection().normalized();
  const Eigen::Vector2d n(-d.y(), d.x());
  const double sx = world.config().size_x_m, sy = world.config().size_y_m;
  const double m = std::min({config.walk.border_margin_m + 2.0, 0.3 * sx, 0.3 * sy});
  // Largest |t| so that c + t d stays inside [m, size - m]^2.
  double t_max = 1e9;
  for (int ax = 0; ax < 2; ++ax) {
    const double lo = m, hi = (ax == 0 ? sx : sy) - m;
    if (std::abs(d[ax]) > 1e-9) t_max = std::min(t_max, std::max((lo - c[ax]) / d[ax], (hi - c[ax]) / d[ax]));
  }
  t_max = std::max(t_max, 1.0);
  const double o = config.machine_lane_offset_m;
  std::vector<Eigen::Vector2d> corners;
  corners.push_back(c - t_max * d - o * n);
  corners.push_back(c + t_max * d - o * n);
  // The turn: a half circle of radius o at the far end (HEAP turns on the spot-ish).
  for (int k = 1; k < 8; ++k) {
    const double a = M_PI * k / 8.0;
    corners.push_back(c + t_max * d + o * (-std::cos(a) * n + std::sin(a) * d * 0.5));
  }
  corners.push_back(c + t_max * d + o * n);
  corners.push_back(c - t_max * d + o * n);
  return densify(corners, 0.25);
}

ScanSequence simulateScanSequence(const ForestWorld& world, const ScanSequenceConfig& config,
                                  const ProgressCallback& progress) {
  config.validate();
  const bool machine = config.platform == "machine";
  const std::vector<Eigen::Vector2d> path = scanSequencePath(world, config);
  std::vector<double> s_acc(path.size(), 0.0);
  for (std::size_t i = 1; i < path.size(); ++i) s_acc[i] = s_acc[i - 1] + (path[i] - path[i - 1]).norm();
  const double total_length = s_acc.back();
  const double length = config.max_length_m > 0.0 ? std::min(config.max_length_m, total_length) : total_length;
  const double speed = machine ? config.machine_speed_mps : config.walk.walking_speed_mps;
  LidarModel lidar_model = config.walk.lidar;
  if (machine) lidar_model.horizontal_fov_rad = config.machine_fov_rad;
  const LidarSimulator lidar(lidar_model);
  const double sweep_s = 1.0 / lidar_model.rate_hz;
  const HandheldWalkConfig& wc = config.walk;
  // The sensor on the machine: behind the cabin, facing rearwards (yaw pi in the base frame).
  const Pose3 base_to_sensor =
      Pose3::fromRpy({config.machine_sensor_x_m, 0.0, config.machine_sensor_z_m}, 0.0, 0.0, M_PI);

  // Sensor pose at arc length s (heading from the smoothed path tangent).
  const auto poseAt = [&](double s) {
    s = std::clamp(s, 0.0, total_length);
    const std::size_t i = std::min<std::size_t>(
        static_cast<std::size_t>(std::upper_bound(s_acc.begin(), s_acc.end(), s) - s_acc.begin()), path.size() - 1);
    const std::size_t i0 = i == 0 ? 0 : i - 1;
    const double seg = s_acc[i] - s_acc[i0];
    const double f = seg > 1e-9 ? (s - s_acc[i0]) / seg : 0.0;
    const Eigen::Vector2d p = path[i0] + f * (path[i] - path[i0]);
    const Eigen::Vector2d tan = path[std::min(i + 2, path.size() - 1)] - path[i0 > 0 ? i0 - 1 : 0];
    const double yaw = std::atan2(tan.y(), tan.x());
    if (machine) {
      // Roll and pitch follow the terrain slope under the machine (REP 103: climbing = nose up = negative pitch).
      const Eigen::Vector2d g = world.terrain().gradient(p.x(), p.y());
      const Eigen::Vector2d h(std::cos(yaw), std::sin(yaw)), l(-std::sin(yaw), std::cos(yaw));
      const double pitch = -std::atan(g.dot(h));
      const double roll = std::atan(g.dot(l));
      const Pose3 base = Pose3::fromRpy({p.x(), p.y(), world.terrainHeight(p.x(), p.y())}, roll, pitch, yaw);
      return base * base_to_sensor;
    }
    const double t = s / wc.walking_speed_mps;
    const double w = 2.0 * M_PI * wc.gait_frequency_hz * t;
    const double z = world.terrainHeight(p.x(), p.y()) + wc.sensor_height_m + wc.gait_bob_amplitude_m * std::sin(w);
    const double roll = wc.sway_amplitude_rad * std::sin(0.5 * w);
    const double pitch = wc.sensor_pitch_rad + 0.5 * wc.sway_amplitude_rad * std::sin(w + 1.0);
    return Pose3::fromRpy({p.x(), p.y(), z}, roll, pitch, yaw);
  };

  const int n_scans = std::max(1, static_cast<int>(std::floor(length / config.scan_spacing_m + 1e-9)) + 1);
  ScanSequence seq;
  seq.sweep_duration_s = sweep_s;
  seq.path_length_m = std::min(length, (n_scans - 1) * config.scan_spacing_m + speed * sweep_s);
  seq.scans.resize(static_cast<std::size_t>(n_scans));
  seq.time_s.resize(static_cast<std::size_t>(n_scans));
  seq.ground_truth.resize(static_cast<std::size_t>(n_scans));
  seq.ground_truth_end.resize(static_cast<std::size_t>(n_scans));
  const std::uint64_t seed = static_cast<std::uint64_t>(config.seed);
  for (int k = 0; k < n_scans; ++k) {
    const double s = k * config.scan_spacing_m;
    const double t = s / speed;
    const Pose3 start = poseAt(s);
    const Pose3 end = poseAt(s + speed * sweep_s);
    ScanOptions opt;
    opt.frame = config.world_frame ? ScanFrame::World : ScanFrame::Sensor;
    opt.start_time_s = t;
    // The scan itself runs its rays in parallel with per-ray seeds (thread-count independent).
    LidarScan scan = lidar.scan(world, start, end, mixSeed(seed, static_cast<std::uint64_t>(k) + 5000), opt);
    const std::size_t idx = static_cast<std::size_t>(k);
    seq.rays_cast += scan.rays_cast;
    seq.scans[idx] = std::move(scan.cloud);
    seq.time_s[idx] = t;
    seq.ground_truth[idx] = start;
    seq.ground_truth_end[idx] = end;
    if (progress) progress("scan sequence: scanning", static_cast<double>(k + 1) / n_scans);
  }

  if (config.gyro_rate_hz > 0.0) {
    // The attitude the scans were simulated with: over a sweep's period the LiDAR's
    // interpolation from the start pose (first column) to the end pose (last column, one
    // column period before the sweep's end: continued to it at the same rate); from there to
    // the next scan's start a constant rate (the path's heading steps at its vertices, so its
    // own rotation there is not a body's). Integrated, the stream gives each sweep's rotation
    // and the rotation between scans.
    const int cols = std::max(1, static_cast<int>(std::round(lidar_model.horizontal_samples * lidar_model.horizontal_fov_rad /
                                                             (2.0 * M_PI))));
    const double span_s = sweep_s * (cols - 1) / lidar_model.horizontal_samples;
    const auto inSweep = [&](std::size_t k, double t) -> Eigen::Quaterniond {
      if (span_s <= 0.0) return seq.ground_truth[k].rotation;
      return seq.ground_truth[k].rotation.slerp((t - seq.time_s[k]) / span_s, seq.ground_truth_end[k].rotation).normalized();
    };
    const auto attitudeAt = [&](double t) -> Eigen::Quaterniond {
      const auto after = std::upper_bound(seq.time_s.begin(), seq.time_s.end(), t);
      if (after == seq.time_s.begin()) return seq.ground_truth.front().rotation;
      const std::size_t k = static_cast<std::size_t>(after - seq.time_s.begin()) - 1;
      const bool last = k + 1 == seq.time_s.size();
      const double t_window = last ? seq.time_s[k] + sweep_s : std::min(seq.time_s[k] + sweep_s, seq.time_s[k + 1]);
      if (t <= t_window) return inSweep(k, t);
      if (last) return inSweep(k, t_window);
      const double f = (t - t_window) / (seq.time_s[k + 1] - t_window);
      return inSweep(k, t_window).slerp(f, seq.ground_truth[k + 1].rotation);
    };
    const double dt = 1.0 / config.gyro_rate_hz;
    const Eigen::Index samples = static_cast<Eigen::Index>(std::ceil((seq.time_s.back() + sweep_s) / dt)) + 2;
    seq.gyro_time_s.resize(samples);
    seq.gyro_rate_radps.resize(samples, 3);
    // Its own random stream: the scans and the odometry prior do not change with the gyro.
    Rng gyro_rng(mixSeed(seed, 1777));
    Eigen::Vector3d bias;
    for (int a = 0; a < 3; ++a) bias[a] = config.gyro_initial_bias_radps * gyro_rng.normal();
    const double white_sigma = config.gyro_noise_density_radps_per_sqrt_hz * std::sqrt(config.gyro_rate_hz);
    const double walk_sigma = config.gyro_bias_random_walk_radps_per_sqrt_s * std::sqrt(dt);
    Eigen::Quaterniond q0 = attitudeAt(0.0);
    for (Eigen::Index i = 0; i < samples; ++i) {
      const double t0 = static_cast<double>(i) * dt;
      const Eigen::Quaterniond q1 = attitudeAt(static_cast<double>(i + 1) * dt);
      Eigen::Quaterniond d = (q0.conjugate() * q1).normalized();
      if (d.w() < 0.0) d.coeffs() *= -1.0;
      const double vn = d.vec().norm();
      const Eigen::Vector3d angle = vn > 1e-15 ? Eigen::Vector3d(d.vec() * (2.0 * std::atan2(vn, d.w()) / vn))
                                               : Eigen::Vector3d(2.0 * d.vec());
      Eigen::Vector3d w = angle / dt + bias;
      for (int a = 0; a < 3; ++a) w[a] += white_sigma * gyro_rng.normal();
      for (int a = 0; a < 3; ++a) bias[a] += walk_sigma * gyro_rng.normal();
      seq.gyro_time_s[i] = t0;
      seq.gyro_rate_radps.row(i) = w.transpose();
      q0 = q1;
    }
  }

  // Odometry: the true relative motions with random and systematic errors, integrated.
  Rng rng(mixSeed(seed, 991));
  seq.odometry.resize(seq.ground_truth.size());
  seq.odometry[0] = seq.ground_truth[0];
  for (std::size_t k = 1; k < seq.ground_truth.size(); ++k) {
    const Pose3 delta = seq.ground_truth[k - 1].inverse() * seq.ground_truth[k];
    const double d = delta.translation.norm();
    Eigen::Vector3d t = delta.translation * (1.0 + config.odometry_scale_error);
    for (int a = 0; a < 3; ++a) t[a] += config.odometry_translation_noise * d * rng.normal();
    const double yaw_err = config.odometry_yaw_bias_rad_per_m * d + config.odometry_yaw_noise_rad_per_m * d * rng.normal();
    // The yaw error is about the world vertical (what a gyro integrates), applied at the sensor.
    const Eigen::Quaterniond q_world_err(Eigen::AngleAxisd(yaw_err, Eigen::Vector3d::UnitZ()));
    Pose3 next = seq.odometry[k - 1] * Pose3(t, delta.rotation);
    next.rotation = (q_world_err * next.rotation).normalized();
    // Gravity keeps roll and pitch observable: replace them by the truth plus IMU noise.
    const Eigen::Vector3d rpy_odo = next.rpy(), rpy_gt = seq.ground_truth[k].rpy();
    const double roll = rpy_gt.x() + config.odometry_roll_pitch_noise_rad * rng.normal();
    const double pitch = rpy_gt.y() + config.odometry_roll_pitch_noise_rad * rng.normal();
    seq.odometry[k] = Pose3::fromRpy(next.translation, roll, pitch, rpy_odo.z());
  }
  return seq;
}

}  // namespace sylva::sim
