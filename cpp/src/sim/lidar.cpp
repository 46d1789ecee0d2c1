// Spinning LiDAR simulation: one ray per (beam, column), cast in parallel with TBB; every
// ray's randomness (foliage, noise, dropout) comes from a hash of (seed, column, beam),
// so the scan is identical for any number of threads.
#include "sylva/sim/lidar.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>

#include "scene_index.hpp"
#include "sylva/core/error.hpp"

namespace sylva::sim {

LidarModel LidarModel::ousterOs1_64() { return LidarModel(); }

LidarModel LidarModel::velodyneVlp16() {
  LidarModel m;
  m.name = "velodyne_vlp16";
  m.beams = 16;                        // VLP-16 datasheet: 16 channels
  m.vertical_fov_min_rad = -15.0 * M_PI / 180.0;  // +-15 deg, 2 deg spacing
  m.vertical_fov_max_rad = 15.0 * M_PI / 180.0;
  m.horizontal_samples = 1800;         // 0.2 deg at 10 Hz
  m.min_range_m = 0.5;
  m.max_range_m = 100.0;               // datasheet: up to 100 m
  m.range_noise_sigma_m = 0.015;       // datasheet: +-3 cm accuracy (~2 sigma)
  m.dropout_probability = 0.01;
  m.rate_hz = 10.0;
  return m;
}

std::size_t LidarModel::raysPerScan() const {
  const double cols = std::round(horizontal_samples * horizontal_fov_rad / (2.0 * M_PI));
  return static_cast<std::size_t>(beams) * static_cast<std::size_t>(std::max(1.0, cols));
}

void LidarModel::visitFields(FieldVisitor& v) {
  v.field("name", name);
  v.field("beams", beams);
  v.field("vertical_fov_min_rad", vertical_fov_min_rad);
  v.field("vertical_fov_max_rad", vertical_fov_max_rad);
  v.field("horizontal_samples", horizontal_samples);
  v.field("horizontal_fov_rad", horizontal_fov_rad);
  v.field("min_range_m", min_range_m);
  v.field("max_range_m", max_range_m);
  v.field("range_noise_sigma_m", range_noise_sigma_m);
  v.field("dropout_probability", dropout_probability);
  v.field("rate_hz", rate_hz);
}

void LidarModel::validate() const {
  require(beams >= 1 && beams <= 512, "LidarModel.beams must be in [1, 512], got " + std::to_string(beams));
  require(std::isfinite(vertical_fov_min_rad) && std::isfinite(vertical_fov_max_rad) &&
              vertical_fov_min_rad >= -M_PI / 2 && vertical_fov_max_rad <= M_PI / 2 &&
              vertical_fov_min_rad <= vertical_fov_max_rad,
          "LidarModel.vertical_fov_min_rad/max_rad must satisfy -pi/2 <= min <= max <= pi/2");
  require(beams == 1 || vertical_fov_max_rad > vertical_fov_min_rad,
          "LidarModel: several beams need vertical_fov_max_rad > vertical_fov_min_rad");
  require(horizontal_samples >= 1 && horizontal_samples <= 100000,
          "LidarModel.horizontal_samples must be in [1, 100000], got " + std::to_string(horizontal_samples));
  require(std::isfinite(horizontal_fov_rad) && horizontal_fov_rad > 0.0 && horizontal_fov_rad <= 2.0 * M_PI + 1e-9,
          "LidarModel.horizontal_fov_rad must be in (0, 2 pi], got " + std::to_string(horizontal_fov_rad));
  require(std::isfinite(min_range_m) && min_range_m >= 0.0, "LidarModel.min_range_m must be >= 0");
  require(std::isfinite(max_range_m) && max_range_m > min_range_m, "LidarModel.max_range_m must be > min_range_m");
  require(std::isfinite(range_noise_sigma_m) && range_noise_sigma_m >= 0.0,
          "LidarModel.range_noise_sigma_m must be >= 0");
  require(std::isfinite(dropout_probability) && dropout_probability >= 0.0 && dropout_probability < 1.0,
          "LidarModel.dropout_probability must be in [0, 1)");
  require(std::isfinite(rate_hz) && rate_hz > 0.0, "LidarModel.rate_hz must be > 0");
}

Pose3 interpolatePose(const Pose3& a, const Pose3& b, double s) {
  return Pose3(a.translation + s * (b.translation - a.translation), a.rotation.slerp(s, b.rotation));
}

LidarSimulator::LidarSimulator(LidarModel model) : model_(std::move(model)) {
  model_.validate();
  elevations_.resize(static_cast<std::size_t>(model_.beams));
  for (int b = 0; b < model_.beams; ++b) {
    elevations_[static_cast<std::size_t>(b)] =
        model_.beams == 1 ? 0.5 * (model_.vertical_fov_min_rad + model_.vertical_fov_max_rad)
                          : model_.vertical_fov_min_rad +
                                (model_.vertical_fov_max_rad - model_.vertical_fov_min_rad) * b / (model_.beams - 1);
  }
}

namespace {
int columnsInFov(const LidarModel& m) {
  return std::max(1, static_cast<int>(std::round(m.horizontal_samples * m.horizontal_fov_rad / (2.0 * M_PI))));
}
double columnAzimuth(const LidarModel& m, int column, int columns) {
  // Columns spaced 2 pi / horizontal_samples, centred on +x.
  const double step = 2.0 * M_PI / m.horizontal_samples;
  return -0.5 * step * (columns - 1) + step * column;
}
}  // namespace

Eigen::Vector3d LidarSimulator::rayDirection(int beam, int column) const {
  require(beam >= 0 && beam < model_.beams, "LidarSimulator.rayDirection: beam out of range");
  const int cols = columnsInFov(model_);
  require(column >= 0 && column < cols, "LidarSimulator.rayDirection: column out of range");
  const double el = elevations_[static_cast<std::size_t>(beam)];
  const double az = columnAzimuth(model_, column, cols);
  return {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
}

LidarScan LidarSimulator::scan(const ForestWorld& world, const Pose3& sensor_pose_start, const Pose3& sensor_pose_end,
                               std::uint64_t seed, const ScanOptions& options) const {
  if (!world.index_) throw InvalidArgument("LidarSimulator.scan: the world is empty (use ForestWorld::generate)");
  require(sensor_pose_start.translation.allFinite() && sensor_pose_end.translation.allFinite(),
          "LidarSimulator.scan: sensor poses must be finite");
  std::vector<CompiledPrimitive> extra;
  extra.reserve(options.extra_primitives.size());
  for (std::size_t i = 0; i < options.extra_primitives.size(); ++i) {
    options.extra_primitives[i].validate("ScanOptions.extra_primitives[" + std::to_string(i) + "]");
    extra.push_back(CompiledPrimitive::compile(options.extra_primitives[i], splitmix64(0xE0000000ull + i)));
  }
  const int cols = columnsInFov(model_);
  const int beams = model_.beams;
  const std::size_t n = static_cast<std::size_t>(cols) * static_cast<std::size_t>(beams);
  struct RayResult {
    Eigen::Vector3d p;
    float intensity;
    std::uint8_t cls;
    bool valid;
    int object;
  };
  std::vector<RayResult> results(n);
  const double period = 1.0 / model_.rate_hz;
  const SceneIndex& index = *world.index_;
  const Terrain& terrain = world.terrain();
  tbb::parallel_for(tbb::blocked_range<int>(0, cols, 8), [&](const tbb::blocked_range<int>& range) {
    for (int c = range.begin(); c < range.end(); ++c) {
      const double s = cols > 1 ? static_cast<double>(c) / (cols - 1) : 0.0;
      const Pose3 pose = interpolatePose(sensor_pose_start, sensor_pose_end, s);
      const Eigen::Matrix3d rot = pose.rotation.toRotationMatrix();
      const double az = columnAzimuth(model_, c, cols);
      const double ca = std::cos(az), sa = std::sin(az);
      const std::uint64_t col_seed = mixSeed(seed, static_cast<std::uint64_t>(c) + 1);
      for (int b = 0; b < beams; ++b) {
        RayResult& out = results[static_cast<std::size_t>(c) * static_cast<std::size_t>(beams) + static_cast<std::size_t>(b)];
        out.valid = false;
        const double el = elevations_[static_cast<std::size_t>(b)];
        const Eigen::Vector3d d_sensor(std::cos(el) * ca, std::cos(el) * sa, std::sin(el));
        const Eigen::Vector3d d = rot * d_sensor;
        const std::uint64_t ray_seed = splitmix64(col_seed ^ (static_cast<std::uint64_t>(b) * UINT64_C(0x9E3779B97F4A7C15)));
        RayHit hit;
        if (!index.raycast(pose.translation, d, model_.max_range_m, ray_seed, extra, hit, terrain)) continue;
        if (hit.range_m < model_.min_range_m) continue;
        if (model_.dropout_probability > 0.0 && hashUniform(splitmix64(ray_seed + 11)) < model_.dropout_probability) {
          continue;
        }
        double measured = hit.range_m;
        if (model_.range_noise_sigma_m > 0.0) {
          const double u1 = hashUniform(splitmix64(ray_seed + 21)), u2 = hashUniform(splitmix64(ray_seed + 31));
          measured += model_.range_noise_sigma_m * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
        }
        if (measured <= 0.0) continue;
        const double cos_inc = std::abs(hit.normal.dot(d));
        out.intensity = hit.reflectivity * static_cast<float>(cos_inc);
        out.cls = static_cast<std::uint8_t>(hit.surface_class);
        out.object = hit.object_id;
        out.p = options.frame == ScanFrame::World ? Eigen::Vector3d(pose.translation + measured * d) : Eigen::Vector3d(measured * d_sensor);
        out.valid = true;
      }
    }
  });
  LidarScan scan;
  scan.rays_cast = n;
  std::size_t count = 0;
  for (const RayResult& r : results) count += r.valid ? 1 : 0;
  scan.cloud.xyz().resize(static_cast<Eigen::Index>(count), 3);
  scan.cloud.intensity.resize(count);
  scan.cloud.timestamp.resize(count);
  scan.surface_class.resize(count);
  scan.object_id.resize(count);
  scan.beam.resize(count);
  scan.column.resize(count);
  std::size_t k = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const RayResult& r = results[i];
    if (!r.valid) continue;
    const int c = static_cast<int>(i / static_cast<std::size_t>(beams));
    scan.cloud.xyz().row(static_cast<Eigen::Index>(k)) = r.p.transpose();
    scan.cloud.intensity[k] = r.intensity;
    scan.cloud.timestamp[k] = options.start_time_s + period * c / model_.horizontal_samples;
    scan.surface_class[k] = r.cls;
    scan.object_id[k] = r.object;
    scan.beam[k] = static_cast<int>(i % static_cast<std::size_t>(beams));
    scan.column[k] = c;
    ++k;
  }
  return scan;
}

}  // namespace sylva::sim
