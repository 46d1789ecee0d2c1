// Validation and exact integration of a gyroscope's angular-rate stream.
#include "sylva/localization/gyro_stream.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "rotation_vector.hpp"
#include "sylva/core/error.hpp"

namespace sylva::localization {

namespace {

std::string num(double x) {
  std::ostringstream s;
  s.precision(10);
  s << x;
  return s.str();
}
}  // namespace

GyroStream::GyroStream(Eigen::VectorXd time_s, Eigen::MatrixX3d rate_radps, std::string name, double max_gap_s)
    : time_s_(std::move(time_s)), rate_radps_(std::move(rate_radps)), name_(std::move(name)) {
  const std::string who = "GyroStream '" + name_ + "': ";
  require(std::isfinite(max_gap_s) && max_gap_s > 0.0, who + "max_gap_s must be > 0");
  require(time_s_.size() == rate_radps_.rows(), who + std::to_string(time_s_.size()) + " times for " +
                                                    std::to_string(rate_radps_.rows()) + " rate rows");
  require(time_s_.size() >= 2, who + "needs at least 2 samples (got " + std::to_string(time_s_.size()) + ")");
  for (Eigen::Index i = 0; i < time_s_.size(); ++i) {
    const std::string at = who + "sample " + std::to_string(i);
    require(std::isfinite(time_s_[i]), at + ": time_s is not finite");
    require(rate_radps_.row(i).allFinite(), at + ": the rate is not finite");
    require(rate_radps_.row(i).norm() <= kMaxRateRadps,
            at + ": rate " + num(rate_radps_.row(i).norm()) + " rad/s exceeds " + num(kMaxRateRadps) +
                " rad/s (rates must be in rad/s)");
    if (i == 0) continue;
    require(time_s_[i] > time_s_[i - 1],
            at + ": time_s " + num(time_s_[i]) + " is not after the previous sample's " + num(time_s_[i - 1]));
    require(time_s_[i] - time_s_[i - 1] <= max_gap_s, at + ": a gap of " + num(time_s_[i] - time_s_[i - 1]) +
                                                          " s after the previous sample (at most " + num(max_gap_s) +
                                                          " s; the stream has a dropout there)");
  }
  attitude_.resize(static_cast<std::size_t>(time_s_.size()));
  attitude_[0] = Eigen::Quaterniond::Identity();
  for (Eigen::Index i = 1; i < time_s_.size(); ++i) {
    const Eigen::Vector3d w = rate_radps_.row(i - 1).transpose();
    attitude_[static_cast<std::size_t>(i)] =
        (attitude_[static_cast<std::size_t>(i - 1)] * expRotation(w * (time_s_[i] - time_s_[i - 1]))).normalized();
  }
}

double GyroStream::startTime() const {
  require(!empty(), "GyroStream '" + name_ + "': the stream is empty");
  return time_s_[0];
}

double GyroStream::endTime() const {
  require(!empty(), "GyroStream '" + name_ + "': the stream is empty");
  return time_s_[time_s_.size() - 1];
}

bool GyroStream::covers(double from_s, double to_s) const {
  return !empty() && std::isfinite(from_s) && std::isfinite(to_s) && from_s >= startTime() && to_s <= endTime();
}

Eigen::Quaterniond GyroStream::attitude(double time_s) const {
  require(covers(time_s, time_s), "GyroStream '" + name_ + "': time " + num(time_s) + " s is outside the stream" +
                                      (empty() ? std::string(" (empty)")
                                               : " [" + num(startTime()) + ", " + num(endTime()) + "] s"));
  const double* begin = time_s_.data();
  const double* end = begin + time_s_.size();
  // The last sample at or before time_s.
  const auto i = static_cast<Eigen::Index>(std::upper_bound(begin, end, time_s) - begin) - 1;
  const Eigen::Vector3d w = rate_radps_.row(i).transpose();
  return attitude_[static_cast<std::size_t>(i)] * expRotation(w * (time_s - time_s_[i]));
}

Eigen::Quaterniond GyroStream::rotation(double from_s, double to_s) const {
  return (attitude(from_s).conjugate() * attitude(to_s)).normalized();
}

}  // namespace sylva::localization
