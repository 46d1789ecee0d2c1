#pragma once
// Scan-to-map localization in the control loop (paper Sec. 5 and Sec. 4 "State
// Estimation"): the sensor module's LiDAR scans registered against the prior map
// (localization::IcpLocalizer) become the StateEstimator's localization fixes, in place of
// a pose the machine reports itself. EstimatingMachine runs it after every control cycle.
#include <memory>
#include <string>

#include "sylva/core/config.hpp"
#include "sylva/localization/icp_localizer.hpp"
#include "sylva/localization/voxel_map.hpp"
#include "sylva/machine/machine.hpp"

namespace sylva::mission {

class StateEstimator;

struct ScanLocalizationConfig {
  /// The sensor module's LiDAR (the simulator's "back" Ouster, behind the cabin; its pose in
  /// the cabin is StateEstimatorConfig.sensor_in_cabin).
  std::string sensor = "back";
  /// A scan is localized at most this often (s). The estimator dead-reckons in between; its
  /// degraded_after_s must be longer.
  double period_s = 0.5;
  localization::IcpLocalizerConfig icp;

  void visitFields(FieldVisitor& v) {
    v.field("sensor", sensor);
    v.field("period_s", period_s);
    v.nested("icp", icp);
  }
  void validate() const;
};

struct ScanLocalizationStats {
  int scans = 0;            ///< scans registered (after the first, which initializes)
  int fixes_accepted = 0;   ///< fixes the estimator took
  int fixes_rejected = 0;   ///< fixes the estimator's gate refused
  int icp_not_ok = 0;       ///< scans the localizer flagged (low confidence / lost): no fix
  double cpu_s = 0.0;       ///< CPU time of the registrations (this thread)
};

class ScanLocalization {
 public:
  /// InvalidArgument for a null or empty map or a bad config.
  ScanLocalization(std::shared_ptr<const localization::VoxelMap> map, ScanLocalizationConfig config = {});
  /// After a control cycle: every period_s, the newest scan of the sensor is registered,
  /// predicted from the estimate's sensor pose, and an accepted registration is a fix.
  void step(machine::Machine& machine, StateEstimator& estimator, double now_s);
  const ScanLocalizationConfig& config() const { return config_; }
  const ScanLocalizationStats& stats() const { return stats_; }
  /// The localizer's last result (status, ICP figures, pose).
  const localization::LocalizationResult& lastResult() const { return last_; }

 private:
  ScanLocalizationConfig config_;
  localization::IcpLocalizer localizer_;
  ScanLocalizationStats stats_;
  localization::LocalizationResult last_;
  double last_try_s_ = -1e9;
  double last_stamp_s_ = -1e9;
};

}  // namespace sylva::mission
