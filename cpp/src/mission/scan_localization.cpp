// Scan-to-map localization fixes for the StateEstimator (scan_localization.hpp).
#include "sylva/mission/scan_localization.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "sylva/core/cpu_clock.hpp"
#include "sylva/core/error.hpp"
#include "sylva/mission/state_estimator.hpp"

namespace sylva::mission {

void ScanLocalizationConfig::validate() const {
  require(!sensor.empty(), "ScanLocalizationConfig.sensor must name a LiDAR of the machine");
  require(std::isfinite(period_s) && period_s >= 0.0, "ScanLocalizationConfig.period_s must be >= 0");
  require(start_attempts >= 1, "ScanLocalizationConfig.start_attempts must be >= 1");
  icp.validate();
  relocalizer.validate();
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
    : config_(checkedConfig(std::move(config))), map_(checkedMap(std::move(map))), localizer_(map_, config_.icp) {
  start_.localized = !config_.relocalize_at_start;
  if (start_.localized) start_.message = "the operator's initial pose taken as exact";
}

void ScanLocalization::localizeAtStart(const machine::LidarScan& scan, StateEstimator& estimator,
                                       const Pose3& predicted) {
  if (!relocalizer_) relocalizer_ = std::make_unique<localization::Relocalizer>(map_, config_.relocalizer);
  ++start_.attempts;
  const localization::RelocalizationResult r = relocalizer_->relocalize(scan.points, predicted);
  start_.time_s += r.time_ms / 1000.0;
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  if (!r.ok()) {
    os << "re-localization " << start_.attempts << " of " << config_.start_attempts << " around the operator's pose ("
       << predicted.translation.x() << ", " << predicted.translation.y() << ") failed: "
       << localization::relocalizationStatusName(r.status) << " (best coarse score " << r.best_score
       << ", fine inlier ratio " << r.icp.inlier_ratio << ", runner-up " << r.runner_up_inlier_ratio << ")";
    start_.message = os.str();
    start_.failed = start_.attempts >= config_.start_attempts;
    return;
  }
  // The operator's pose may be metres off: the estimate restarts at the re-localized pose
  // (a fix through the filter would only move it part of the way). The machine stands
  // still, so the sensor-to-base relation of now holds at the scan.
  const EstimatedState& before = estimator.estimate();
  const Pose3 base_before = before.base_pose;
  estimator.reset(r.pose * (before.sensor_pose.inverse() * before.base_pose), before.time_s);
  ++stats_.fixes_accepted;
  const EstimatedState& e = estimator.estimate();
  start_.offset_m = (e.base_pose.translation.head<2>() - base_before.translation.head<2>()).norm();
  start_.offset_yaw_rad = std::abs(wrapAngle(e.base_pose.toPose2().yaw_rad - base_before.toPose2().yaw_rad));
  // The localizer tracks from here, its odometry reference the corrected estimate.
  localizer_.initialize(r.pose, scan.stamp_s, e.sensor_pose);
  start_.localized = true;
  os << "re-localized in the prior map (attempt " << start_.attempts << ", inlier ratio " << r.icp.inlier_ratio
     << "): " << start_.offset_m << " m and " << start_.offset_yaw_rad * 180.0 / M_PI
     << " deg from the operator's pose";
  start_.message = os.str();
}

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
  if (!start_.localized) {
    if (!start_.failed) localizeAtStart(scan, estimator, predicted);
    stats_.cpu_s += cpu.elapsedSeconds();
    return;
  }
  if (!localizer_.initialized()) {
    localizer_.initialize(predicted, scan.stamp_s, predicted);
    stats_.cpu_s += cpu.elapsedSeconds();
    return;
  }
  last_ = localizer_.update(scan.points, scan.stamp_s, predicted);
  ++stats_.scans;
  const bool partial = last_.status == localization::LocalizationStatus::Partial;
  if (last_.ok() || partial) {
    LocalizationFix fix;
    fix.stamp_s = scan.stamp_s;
    fix.pose = last_.pose;
    fix.frame = FixFrame::SensorModule;
    fix.unconstrained_direction = last_.unconstrained_direction;
    const FixResult r = estimator.addFix(fix);
    if (r.status == FixStatus::Accepted || r.status == FixStatus::Initialized) {
      ++stats_.fixes_accepted;
      if (partial) ++stats_.partial_fixes;
    } else {
      ++stats_.fixes_rejected;
    }
  } else {
    ++stats_.icp_not_ok;
  }
  stats_.cpu_s += cpu.elapsedSeconds();
}

}  // namespace sylva::mission
