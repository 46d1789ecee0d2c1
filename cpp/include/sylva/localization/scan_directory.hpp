#pragma once
// The scans directory: a recorded (or simulated) LiDAR sequence on disk, the input of
// `sylva build-map` and `sylva localize` (format in docs/map_building.md):
//
//   DIR/scan_000000.las, scan_000001.las, ...  one revolution each, LAS 1.4 point format 6,
//       points in the sensor frame, gps_time = the point's measurement time (s), intensity;
//   DIR/trajectory.csv  (optional) ground-truth sensor poses, one row per scan;
//   DIR/odometry.csv    (optional) the motion prior (wheel / IMU odometry), one row per scan;
//   DIR/gyro.csv        (optional) a gyro mounted with the LiDAR: header `time_s,wx,wy,wz`,
//       one sample per row (the scans' clock; rad/s in the sensor frame; see GyroStream).
//
// Pose CSV: header `index,time_s,x,y,z,qx,qy,qz,qw`; `index` is the scan number (the digits of
// its file name), time the scan's start time, (x, y, z, q) the sensor pose in the map/odom
// frame. Rows need not cover every scan; readers look poses up by index.
#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "sylva/core/point_cloud.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/localization/gyro_stream.hpp"

namespace sylva::localization {

/// One row of a pose CSV: a scan's sensor pose at its time.
struct StampedPose {
  std::size_t index = 0;  ///< scan number
  double time_s = 0.0;  ///< the scan's time
  Pose3 pose;  ///< sensor pose (map frame for the trajectory, odom frame for odometry)
};

/// Reads a pose CSV (see the file comment). IoError naming the file and line on bad input
/// (missing/extra columns, non-finite numbers, a zero quaternion, duplicate index).
std::vector<StampedPose> readPoseCsv(const std::string& path);
/// Writes a pose CSV (17 significant digits, so a round trip is exact). IoError on failure.
void writePoseCsv(const std::string& path, const std::vector<StampedPose>& poses);

/// Reads a gyro CSV (header `time_s,wx,wy,wz`); the stream is named by the path. IoError
/// naming the file and line on bad input (columns, non-finite numbers, and every check of
/// GyroStream: times not increasing, a dropout, a rate beyond the gyro's range).
GyroStream readGyroCsv(const std::string& path);
/// Writes a gyro CSV (17 significant digits). IoError on failure.
void writeGyroCsv(const std::string& path, const GyroStream& gyro);

/// File name of scan `index`: "scan_000042.las".
std::string scanFileName(std::size_t index);

/// What a scans directory holds (the scans themselves are read on demand).
class ScanDirectory {
 public:
  /// Lists DIR/scan_*.las (sorted by index) and reads trajectory.csv / odometry.csv /
  /// gyro.csv when present. IoError if DIR is not a directory, has no scans, or a CSV is malformed;
  /// a CSV row whose index has no scan file is an error too (a mixed-up directory).
  static ScanDirectory open(const std::string& directory);

  /// The directory.
  const std::string& directory() const { return directory_; }
  /// Number of scans.
  std::size_t size() const { return indices_.size(); }
  /// Whether there is no scan.
  bool empty() const { return indices_.empty(); }
  /// Scan numbers in increasing order (usually 0..N-1, gaps allowed).
  const std::vector<std::size_t>& indices() const { return indices_; }
  std::string scanPath(std::size_t i) const;  ///< path of the i-th scan (i < size())
  /// Reads the i-th scan: sensor-frame points with timestamps (not re-centred). IoError on a
  /// bad file; InvalidArgument if i >= size().
  PointCloud readScan(std::size_t i) const;

  /// Whether trajectory.csv (the reference trajectory, e.g. ground truth) was read.
  bool hasTrajectory() const { return !trajectory_.empty(); }
  /// Whether odometry.csv (a motion prior) was read.
  bool hasOdometry() const { return !odometry_.empty(); }
  /// Whether gyro.csv (a gyro stream) was read.
  bool hasGyro() const { return !gyro_.empty(); }
  /// The stream of gyro.csv (empty without one).
  const GyroStream& gyro() const { return gyro_; }
  /// The rows of trajectory.csv.
  const std::vector<StampedPose>& trajectory() const { return trajectory_; }
  /// The rows of odometry.csv.
  const std::vector<StampedPose>& odometry() const { return odometry_; }
  /// Pose of scan number `index` in trajectory/odometry; false if that row is absent.
  bool trajectoryPose(std::size_t index, StampedPose& out) const;
  /// As trajectoryPose, from odometry.csv.
  bool odometryPose(std::size_t index, StampedPose& out) const;

 private:
  std::string directory_;
  std::vector<std::size_t> indices_;
  std::vector<std::string> files_;  // file name of each scan, same order as indices_
  std::vector<StampedPose> trajectory_, odometry_;
  std::map<std::size_t, std::size_t> trajectory_row_, odometry_row_;
  GyroStream gyro_;
};

/// Writes a scans directory (creates DIR; existing scan_*.las and CSVs in it are replaced).
/// `trajectory` / `odometry` may be empty (not written) or hold one pose per scan; `gyro`
/// is written to gyro.csv unless empty. Scans
/// need timestamps (InvalidArgument otherwise, naming the scan); IoError on write failure.
void writeScanDirectory(const std::string& directory, const std::vector<PointCloud>& scans,
                        const std::vector<double>& time_s, const std::vector<Pose3>& trajectory,
                        const std::vector<Pose3>& odometry, const GyroStream& gyro = GyroStream());

}  // namespace sylva::localization
