#pragma once
// Simulated LiDAR scan sequences for LiDAR odometry, map building and localization
// (paper Sec. 5 and 9.4): a sensor moves along a trajectory through a ForestWorld and
// records one revolution every `scan_spacing_m`, each point in the sensor frame at its own
// measurement time (the sensor moves during the sweep, so clouds are skewed as a real
// driver's are). Two platforms:
//  - "handheld": the mapping walk of paper Sec. 3.1 (the path of handheldWalkPath(), with
//    gait bob and hand sway), a full 360 deg OS-1 64;
//  - "machine": HEAP driving (out along the forest alley and back on the other side of it;
//    the walk's lanes for other layouts), the OS-1 64 on the machine's back facing
//    rearwards with ~180 deg of view (paper Sec. 3.1 / Fig. heap_back), roll and pitch
//    following the terrain.
// Besides the ground-truth sensor poses the sequence carries a noisy odometry (the motion
// prior a real system gets from wheel odometry / IMU integration): its relative motions
// have random and systematic (bias) errors, so it drifts without bound in x, y, yaw, while
// roll and pitch stay close to the truth (gravity makes them observable for an IMU).
// It also carries the stream of a gyro mounted with the sensor (white noise and a bias
// that random-walks), the measurement a real system deskews each sweep's rotation with.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/logging.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/sim/forest_world.hpp"
#include "sylva/sim/handheld_walk.hpp"
#include "sylva/sim/lidar.hpp"

namespace sylva::sim {

/// A simulated LiDAR sequence: platform, path, scan spacing and odometry noise.
struct ScanSequenceConfig {
  /// "handheld" or "machine" (see the file comment).
  std::string platform = "handheld";
  /// Path, gait and sensor of the handheld walk (its keyframe/voxel fields are unused here).
  HandheldWalkConfig walk;
  /// One scan every this distance along the path (m). The OS-1 at 10 Hz gives one every
  /// 0.1 m at walking speed; odometry and map building need far fewer (keyframes every
  /// ~1 m as Cartographer-style pipelines insert), which keeps the simulation fast.
  double scan_spacing_m = 1.0;
  /// Stop after this path length (m); 0 = the whole path.
  double max_length_m = 0.0;
  /// Machine platform: driving speed (HEAP drives 0.5-1 m/s in a stand, paper Sec. 9.1).
  double machine_speed_mps = 0.8;
  /// Machine platform: sensor position in the base frame (on the cabin's back, ~3 m up).
  double machine_sensor_x_m = -1.2;
  double machine_sensor_z_m = 3.0;  ///< see machine_sensor_x_m
  /// Machine platform: the sensor's horizontal FOV, centred on the rear (paper: ~180 deg
  /// visible, the cabin blocks the rest).
  double machine_fov_rad = 3.14159;
  /// Machine platform: lateral offset of the out and back lanes from the alley centre (m).
  double machine_lane_offset_m = 0.8;
  /// Odometry noise: random translation error per metre travelled (fraction, 1 sigma);
  /// wheel odometry on forest ground slips a few per cent.
  double odometry_translation_noise = 0.02;
  /// Random yaw error per metre travelled (rad/m, 1 sigma); IMU gyro + wheel heading.
  double odometry_yaw_noise_rad_per_m = 0.003;
  /// Systematic yaw drift per metre (rad/m): gyro bias / wheel radius mismatch.
  double odometry_yaw_bias_rad_per_m = 0.002;
  /// Systematic scale error of the travelled distance (fraction): wheel slip.
  double odometry_scale_error = 0.01;
  /// Roll/pitch error of the IMU's gravity reference (rad, 1 sigma, independent per scan).
  double odometry_roll_pitch_noise_rad = 0.003;
  /// Gyro stream rate (Hz); 0 = no gyro. The OS-1's own IMU gives 100 Hz, the IMUs of
  /// handheld mapping modules 200-400 Hz.
  double gyro_rate_hz = 200.0;
  /// Gyro white noise density (rad/s/sqrt(Hz), per axis): 0.015 deg/s/sqrt(Hz) of the
  /// ICM-20948 class of MEMS IMU (the OS-1's own).
  double gyro_noise_density_radps_per_sqrt_hz = 2.6e-4;
  /// Gyro bias random walk (rad/s/sqrt(s), per axis): the upper end of the 1e-5 to 4e-5
  /// that Kalibr-style calibrations report for consumer MEMS IMUs.
  double gyro_bias_random_walk_radps_per_sqrt_s = 4e-5;
  /// Gyro bias at the start (rad/s, 1 sigma per axis): what a start-up calibration at
  /// rest leaves of a MEMS gyro's turn-on bias and its temperature drift (~0.3 deg/s).
  double gyro_initial_bias_radps = 0.005;
  /// Points in the world frame instead (each at its true pose): the same rays as the sensor-
  /// frame sequence with the same seed, i.e. the exact ground-truth map of the sequence.
  bool world_frame = false;
  /// Seed of the scans and of the odometry noise (the world has its own).
  std::int64_t seed = 1;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// A simulated LiDAR sequence with its ground truth and noisy odometry.
struct ScanSequence {
  /// One revolution per entry, in the sensor frame, with intensity and per-point timestamp (s).
  std::vector<PointCloud> scans;
  std::vector<double> time_s;           ///< time of the first column of each scan
  std::vector<Pose3> ground_truth;      ///< sensor pose (world) at time_s
  /// Sensor pose at the scan's last column (the simulator interpolates start -> end per
  /// column: linear translation, slerp rotation), for checking deskewing against the truth.
  std::vector<Pose3> ground_truth_end;
  std::vector<Pose3> odometry;          ///< noisy sensor pose estimate at time_s (starts at the truth)
  /// Gyro sample times (s, the scans' clock; every 1 / gyro_rate_hz from 0 to past the last
  /// sweep's end); empty when gyro_rate_hz is 0.
  Eigen::VectorXd gyro_time_s;
  /// Gyro samples (rad/s, sensor frame, N x 3): row i is the mean angular rate over
  /// [gyro_time_s[i], gyro_time_s[i+1]) of the motion the scans were simulated with (each
  /// sweep's start-to-end interpolation; from a sweep's end to the next sweep's start a
  /// constant rate), plus white noise and the random-walk bias.
  Eigen::MatrixX3d gyro_rate_radps;
  double sweep_duration_s = 0.1;        ///< one revolution (1 / lidar rate)
  double path_length_m = 0.0;           ///< length of the scanned path
  std::size_t rays_cast = 0;  ///< rays cast over the sequence
};

/// The platform's path (x, y) through the stand (before the max_length_m cut).
std::vector<Eigen::Vector2d> scanSequencePath(const ForestWorld& world, const ScanSequenceConfig& config);

/// Simulates the sequence. Same (world, config) -> identical sequence, for any thread count.
ScanSequence simulateScanSequence(const ForestWorld& world, const ScanSequenceConfig& config,
                                  const ProgressCallback& progress = {});

}  // namespace sylva::sim
