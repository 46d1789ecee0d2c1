#pragma once
// The handheld mapping walk of paper Sec. 3.1: a person carries the sensor module on a
// stick through the stand along parallel lanes and records the map. We simulate the
// walk (path around trunks, gait bob, hand sway), cast LiDAR keyframes along it, put the
// points in the world frame (the ideal SLAM map; optional slow pose drift) and voxel-
// downsample the accumulated cloud.
#include <cstdint>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/lidar.hpp"

namespace sylva::sim {

/// The handheld mapping walk: path, gait, sensor and the accumulated map.
struct HandheldWalkConfig {
  /// Distance between the parallel walking lanes (m); ~8 m gives each spot a view from
  /// two lanes in a 0.14 trees/m^2 stand.
  double lane_spacing_m = 8.0;
  /// Lanes keep this distance from the stand border (m).
  double border_margin_m = 2.0;
  double walking_speed_mps = 1.0;       ///< slow walk in a stand
  double sensor_height_m = 1.6;         ///< module on a stick, held at chest/head height
  double gait_bob_amplitude_m = 0.03;   ///< vertical bob of the hand
  double gait_frequency_hz = 1.8;       ///< step frequency of a walk
  double sway_amplitude_rad = 0.05;     ///< roll/pitch sway of the stick
  double sensor_pitch_rad = 0.0;        ///< tilt of the sensor about its y axis (REP 103: positive = nose down)
  /// One LiDAR keyframe per this walked distance (m): the full sensor rate over a 40 x 40 m
  /// stand is ~2000 scans, most of them redundant after voxel downsampling.
  double keyframe_spacing_m = 2.0;
  /// Keep trunks at least this far from the walking line (m).
  double trunk_clearance_m = 0.6;
  /// Voxel size of the accumulated map (m); 0 keeps every point.
  double voxel_size_m = 0.03;
  /// Slow random-walk drift of the recorded trajectory (m per sqrt(m) walked); 0 = ideal SLAM.
  double drift_m_per_sqrt_m = 0.0;
  LidarModel lidar;                     ///< the module's sensor (default Ouster OS-1 64)
  std::int64_t seed = 1;  ///< seed of the gait, sway, noise and drift (the world has its own)

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// The outcome of a simulated mapping walk.
struct MappingRun {
  PointCloud cloud;                       ///< world frame, intensity + timestamp per point
  std::vector<std::uint8_t> surface_class;  ///< ground-truth SurfaceClass code per point
  std::vector<Pose3> trajectory;           ///< sensor pose (world) of each keyframe
  std::vector<double> trajectory_time_s;   ///< time of each keyframe
  std::size_t rays_cast = 0;  ///< rays cast over the walk
  std::size_t raw_points = 0;              ///< before voxel downsampling
  double walk_length_m = 0.0;  ///< length of the walked path
};

/// The walking path (x, y) through the stand: boustrophedon lanes, bent around trunks.
std::vector<Eigen::Vector2d> handheldWalkPath(const ForestWorld& world, const HandheldWalkConfig& config);

/// Simulates the walk through `world`: the map cloud (world frame, voxel-downsampled) with
/// its ground truth per point and the sensor trajectory. Same (world, config) -> identical
/// run, for any thread count. InvalidArgument for a bad config.
MappingRun simulateHandheldWalk(const ForestWorld& world, const HandheldWalkConfig& config,
                                const ProgressCallback& progress = {});

/// Keeps the first point of every occupied voxel (deterministic, order-preserving).
std::vector<std::size_t> voxelDownsampleIndices(const PointMatrix& xyz, double voxel_size_m);

}  // namespace sylva::sim
