#pragma once
// A gyroscope's angular-rate stream (the IMU of a handheld mapping module or of the LiDAR
// itself): what a real system deskews each sweep's rotation with. A swaying hand or a
// turning machine rotates the sensor by up to ~0.3 rad within one 0.1 s sweep, which the
// LiDAR alone can only estimate from the sweep's own points; integrating the gyro measures it.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <string>
#include <vector>

namespace sylva::localization {

/// Angular-rate samples of a gyroscope rigidly mounted with the LiDAR, in the sensor frame
/// (x forward, y left, z up; rad/s, body-frame rates). Sample i holds the mean rate over
/// [time_s[i], time_s[i+1]) (an IMU's delta-angle output divided by its interval), so the
/// attitude integrates exactly as R(t) = R(t_i) exp((t - t_i) w_i) between samples. The
/// stream covers [time_s.front(), time_s.back()].
class GyroStream {
 public:
  /// An empty stream (no gyro).
  GyroStream() = default;
  /// A stream of `time_s` (N, strictly increasing, finite) and `rate_radps` (N x 3, finite,
  /// each |w| <= kMaxRateRadps) with at least 2 samples and no interval longer than
  /// `max_gap_s` (a dropout the rate held over it would not describe). InvalidArgument
  /// naming `name` and the first bad sample otherwise.
  GyroStream(Eigen::VectorXd time_s, Eigen::MatrixX3d rate_radps, std::string name = "gyro stream",
             double max_gap_s = kDefaultMaxGapS);

  /// Largest rate accepted (rad/s): the 2000 deg/s full scale of common MEMS gyros.
  static constexpr double kMaxRateRadps = 35.0;
  /// Default longest interval between samples (s): 5x the period of a 100 Hz IMU.
  static constexpr double kDefaultMaxGapS = 0.05;

  /// Whether there are no samples.
  bool empty() const { return time_s_.size() == 0; }
  /// Number of samples.
  std::size_t size() const { return static_cast<std::size_t>(time_s_.size()); }
  /// The name used in error messages (e.g. the file it came from).
  const std::string& name() const { return name_; }
  /// Sample times (s).
  const Eigen::VectorXd& times() const { return time_s_; }
  /// Sample rates (rad/s, N x 3).
  const Eigen::MatrixX3d& rates() const { return rate_radps_; }
  /// First sample time (s); InvalidArgument when empty.
  double startTime() const;
  /// Last sample time (s); InvalidArgument when empty.
  double endTime() const;
  /// Whether [from_s, to_s] lies within the stream.
  bool covers(double from_s, double to_s) const;
  /// The integrated attitude at `time_s` relative to the first sample's. InvalidArgument
  /// naming the stream when time_s is outside it.
  Eigen::Quaterniond attitude(double time_s) const;
  /// The sensor frame at `to_s` expressed in the sensor frame at `from_s`: R(from)^T R(to),
  /// integrated from the rates. InvalidArgument naming the stream outside it.
  Eigen::Quaterniond rotation(double from_s, double to_s) const;

 private:
  Eigen::VectorXd time_s_;
  Eigen::MatrixX3d rate_radps_;
  std::vector<Eigen::Quaterniond> attitude_;  // at each sample time, relative to the first
  std::string name_ = "gyro stream";
};

}  // namespace sylva::localization
