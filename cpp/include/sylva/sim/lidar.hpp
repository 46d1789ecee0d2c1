#pragma once
// A spinning multi-beam LiDAR simulator: ray casts a sensor model against a ForestWorld
// (plus optional extra primitives such as the machine's own body) with Gaussian range
// noise, dropouts, foliage partially hiding what is behind it, and motion during the
// sweep (the sensor pose is interpolated from start to end per column, so a moving
// sensor gives a skewed cloud as a real one does). Every ray has its own seeded random
// stream, so a scan does not depend on the number of threads.
#include <cstdint>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/sim/forest_world.hpp"

namespace sylva::sim {

/// Sensor frame: x forward (azimuth 0), y left, z up (the spin axis).
struct LidarModel {
  std::string name = "ouster_os1_64";  ///< model name (reports)
  int beams = 64;                     ///< vertical channels (paper Sec. 3.1: Ouster OS-1 64)
  double vertical_fov_min_rad = -0.2897;  ///< OS-1-64 (gen 1): 33.2 deg vertical FOV
  double vertical_fov_max_rad = 0.2897;  ///< see vertical_fov_min_rad
  int horizontal_samples = 1024;      ///< columns per revolution (OS-1 modes 512/1024/2048)
  /// Horizontal field of view, centred on +x; 2 pi for a full spin. Restrict (e.g. ~pi)
  /// for a sensor whose view is partly blocked (paper: ~180 deg on HEAP's back).
  double horizontal_fov_rad = 6.283185307179586;
  double min_range_m = 0.5;           ///< OS-1 minimum range (gen 1: ~0.8 m; we use 0.5 m)
  double max_range_m = 100.0;         ///< OS-1-64: 120 m at 80 % reflectivity; foliage returns less
  double range_noise_sigma_m = 0.02;  ///< OS-1 precision 1.5-5 cm (datasheet)
  double dropout_probability = 0.01;  ///< fraction of returns lost (edges, low reflectivity)
  double rate_hz = 10.0;              ///< revolutions per second (OS-1: 10 or 20 Hz)

  /// The Ouster OS-1 64 of the handheld sensor module (the defaults above).
  static LidarModel ousterOs1_64();
  /// A Velodyne VLP-16 (16 beams, 30 deg vertical FOV, 1800 columns at 10 Hz), as on HEAP's cabin.
  static LidarModel velodyneVlp16();
  /// Rays per revolution (beams x columns inside the FOV).
  std::size_t raysPerScan() const;
  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// The frame returned points are expressed in.
enum class ScanFrame : std::uint8_t {
  /// Each point in the sensor frame at its own measurement time (what a driver gives;
  /// moving the sensor during the sweep skews the cloud, deskewing needs the timestamps).
  Sensor = 0,
  /// The world frame (ground truth pose applied per point).
  World = 1,
};

/// One simulated revolution with its ground truth per point.
struct LidarScan {
  PointCloud cloud;  ///< points, intensity (reflectivity * |cos incidence|), timestamp (s)
  std::vector<std::uint8_t> surface_class;  ///< SurfaceClass code of each point (ground truth)
  std::vector<int> object_id;               ///< object id of each point (-1 for terrain)
  std::vector<int> beam;                    ///< channel of each point (0 = lowest)
  std::vector<int> column;                  ///< column of each point
  std::size_t rays_cast = 0;  ///< rays cast for the scan (with and without a return)
};

/// Options of one simulated scan.
struct ScanOptions {
  ScanFrame frame = ScanFrame::Sensor;  ///< the frame of the returned points
  double start_time_s = 0.0;  ///< timestamp of the first column
  /// Primitives added to the world for this scan only (in world coordinates), e.g. the
  /// machine's body so the simulated scan sees it (and a self filter has work to do).
  std::vector<Primitive> extra_primitives;
};

/// Ray-casting LiDAR simulator against a ForestWorld (terrain, stems, crowns, clutter),
/// with range noise, dropouts and foliage sampling; parallel over columns (TBB) with a
/// result independent of the thread count. Immutable; share by const reference.
class LidarSimulator {
 public:
  /// A simulator of `model`; InvalidArgument if it is invalid.
  explicit LidarSimulator(LidarModel model = LidarModel::ousterOs1_64());
  /// The sensor model.
  const LidarModel& model() const { return model_; }

  /// One revolution. The sensor moves from `sensor_pose_start` (first column) to
  /// `sensor_pose_end` (last column), both in the world frame (pass the same pose for a
  /// static sensor). Points are ordered by column, then beam; rays without a return are
  /// omitted. Same (world, poses, seed, options) -> identical scan.
  LidarScan scan(const ForestWorld& world, const Pose3& sensor_pose_start, const Pose3& sensor_pose_end,
                 std::uint64_t seed, const ScanOptions& options = ScanOptions()) const;

  /// Unit direction (sensor frame) of a beam/column.
  Eigen::Vector3d rayDirection(int beam, int column) const;

 private:
  LidarModel model_;
  std::vector<double> elevations_;
};

/// Interpolates between two poses (linear translation, slerp rotation), s in [0, 1].
Pose3 interpolatePose(const Pose3& a, const Pose3& b, double s);

/// A 64-bit mix (splitmix64) used for all per-ray / per-object random streams.
std::uint64_t mixSeed(std::uint64_t a, std::uint64_t b);

}  // namespace sylva::sim
