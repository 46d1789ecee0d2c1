// Scan-to-map localization fixes for the StateEstimator (scan_localization.hpp).
#include "sylva/mission/scan_localization.hpp"

#include <algorithm>
#include <cmath>

#include "sylva/core/cpu_clock.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mission/state_estimator.hpp"

namespace sylva::mission {

void ScanLocalizationConfig::validate() const {
  require(!sensor.empty(), "ScanLocalizationConfig.sensor must name a LiDAR of the machine");
  require(std::isfinite(period_s) && period_s >= 0.0, "ScanLocalizationConfig.period_s must be >= 0");
  icp.validate();
}

namespace {
// Checked before the members are built from them (the localizer needs a valid map and config).
std::shared_ptr<const localization::VoxelMap> checkedMap(std::shared_ptr<const localization::VoxelMap> map) {
  require(map != nullptr && map->size() > 0, "ScanLocalization: the prior map (VoxelMap) must not be empty");
  return map;
}
ScanLocalizationConfig checkedConfig(ScanLocalizationConfig config) {
  config.validate();
  return config;
}
}  // namespace

ScanLocalization::ScanLocalization(std::shared_ptr<const localization::VoxelMap> map, ScanLocalizationConfig config)
    : config_(checkedConfig(std::move(config))), localizer_(checkedMap(std::move(map)), config_.icp) {}

void ScanLocalization::step(machine::Machine& machine, StateEstimator& estimator, double now_s) {
  if (now_s - last_try_s_ < config_.period_s) return;
  machine::LidarScan scan;
  if (!machine.latestScan(config_.sensor, last_stamp_s_, scan)) return;
  last_try_s_ = now_s;
  last_stamp_s_ = scan.stamp_s;
  const ThreadCpuStopwatch cpu;
  // The estimate's sensor pose stands in for odometry (the localizer uses its increments
  // between scans), taken back from now to the sweep's start with the current speed and
  // yaw rate: the sweep started up to 0.1 s ago, 10 cm of travel at 1 m/s.
  const EstimatedState& e = estimator.estimate();
  const double back_s = std::max(0.0, now_s - scan.stamp_s);
  const Pose3 motion_back = Pose3::fromRpy(Eigen::Vector3d(-e.forward_speed_mps * back_s, 0.0, 0.0), 0.0, 0.0,
                                           -e.yaw_rate_radps * back_s);
  const Pose3 predicted = e.base_pose * motion_back * e.base_pose.inverse() * e.sensor_pose;
  if (!localizer_.initialized()) {
    localizer_.initialize(predicted, scan.stamp_s, predicted);
    stats_.cpu_s += cpu.elapsedSeconds();
    return;
  }
  last_ = localizer_.update(scan.points, scan.stamp_s, predicted);
  ++stats_.scans;
  if (last_.ok()) {
    LocalizationFix fix;
    fix.stamp_s = scan.stamp_s;
    fix.pose = last_.pose;
    fix.frame = FixFrame::SensorModule;
    const FixResult r = estimator.addFix(fix);
    if (r.status == FixStatus::Accepted || r.status == FixStatus::Initialized) {
      ++stats_.fixes_accepted;
    } else {
      ++stats_.fixes_rejected;
    }
  } else {
    ++stats_.icp_not_ok;
  }
  stats_.cpu_s += cpu.elapsedSeconds();
}

}  // namespace sylva::mission
