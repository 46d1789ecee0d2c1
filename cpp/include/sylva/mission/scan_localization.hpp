#pragma once
// Scan-to-map localization in the control loop (paper Sec. 5 and Sec. 4 "State
// Estimation"): the sensor module's LiDAR scans registered against the prior map
// (localization::IcpLocalizer) become the StateEstimator's localization fixes, in place of
// a pose the machine reports itself. EstimatingMachine runs it after every control cycle.
#include <memory>
#include <string>

#include "sylva/core/config.hpp"
#include "sylva/localization/icp_localizer.hpp"
#include "sylva/localization/relocalizer.hpp"
#include "sylva/localization/voxel_map.hpp"
#include "sylva/machine/machine.hpp"

namespace sylva::mission {

class StateEstimator;

/// Parameters of the mission's localization by scans against a prior map.
struct ScanLocalizationConfig {
  /// The sensor module's LiDAR (the simulator's "back" Ouster, behind the cabin; its pose in
  /// the cabin is StateEstimatorConfig.sensor_in_cabin).
  std::string sensor = "back";
  /// A scan is localized at most this often (s). The estimator dead-reckons in between; its
  /// degraded_after_s must be longer.
  double period_s = 0.5;
  localization::IcpLocalizerConfig icp;  ///< the scan-to-map ICP of every period
  /// The first fix comes from re-localizing the first scans in the prior map around the
  /// operator's initial pose (localization::Relocalizer: a search over x, y and yaw, then
  /// ICP), so the machine localizes wherever it stands, even when the operator's pose is a
  /// few metres or tens of degrees off. Until then the machine reports no localization
  /// (kFaultLocalizationLost) and the mission does not move. False: the operator's pose
  /// is taken as exact.
  bool relocalize_at_start = true;
  /// Scans re-localized before giving up (the mission then says why it cannot start).
  int start_attempts = 3;
  localization::RelocalizerConfig relocalizer;  ///< the search of the start (relocalize_at_start)

  /// The fields for YAML and the CLI, by their C++ names (icp and relocalizer nested).
  void visitFields(FieldVisitor& v) {
    v.field("sensor", sensor);
    v.field("period_s", period_s);
    v.nested("icp", icp);
    v.field("relocalize_at_start", relocalize_at_start);
    v.field("start_attempts", start_attempts);
    v.nested("relocalizer", relocalizer);
  }
  /// Throws InvalidArgument, naming the field, for an empty sensor, a negative period, fewer
  /// than one start attempt or an invalid icp or relocalizer config.
  void validate() const;
};

/// The counts and cost of the scan localization so far.
struct ScanLocalizationStats {
  int scans = 0;            ///< scans registered (after the first, which initializes)
  int fixes_accepted = 0;   ///< fixes the estimator took
  int fixes_rejected = 0;   ///< fixes the estimator's gate refused
  /// Of fixes_accepted, those of scans that left one direction unconstrained
  /// (localization::LocalizationStatus::Partial: the estimate dead-reckons along it).
  int partial_fixes = 0;
  int icp_not_ok = 0;       ///< scans the localizer flagged (low confidence / lost): no fix
  double cpu_s = 0.0;       ///< CPU time of the registrations (this thread)
};

/// How the first fix was found (relocalize_at_start).
struct StartLocalization {
  bool localized = false;   ///< the first fix is in (or the operator's pose was taken as exact)
  bool failed = false;      ///< start_attempts re-localizations failed: the machine must not move
  int attempts = 0;         ///< re-localizations run
  /// Distance and heading difference of the re-localized base pose from the operator's.
  double offset_m = 0.0;
  double offset_yaw_rad = 0.0;  ///< heading difference (rad), as offset_m
  double time_s = 0.0;      ///< wall time of the re-localizations
  std::string message;      ///< what happened, for the operator (the last failure's reason)
};

/// Localizes the machine by registering the sensor module's scans to a prior map and feeds
/// the fixes to a StateEstimator (map frame).
class ScanLocalization {
 public:
  /// InvalidArgument for a null or empty map or a bad config.
  ScanLocalization(std::shared_ptr<const localization::VoxelMap> map, ScanLocalizationConfig config = {});
  /// After a control cycle: every period_s, the newest scan of the sensor is registered,
  /// predicted from the estimate's sensor pose, and an accepted registration is a fix (a
  /// partial one, LocalizationFix::unconstrained_direction, for a Partial registration).
  void step(machine::Machine& machine, StateEstimator& estimator, double now_s);
  /// The configuration (validated).
  const ScanLocalizationConfig& config() const { return config_; }
  /// The counts and cost so far.
  const ScanLocalizationStats& stats() const { return stats_; }
  /// The localizer's last result (status, ICP figures, pose).
  const localization::LocalizationResult& lastResult() const { return last_; }
  /// How the first fix was found.
  const StartLocalization& start() const { return start_; }
  /// True once the first fix is in: the machine may move.
  bool localized() const { return start_.localized; }

 private:
  void localizeAtStart(const machine::LidarScan& scan, StateEstimator& estimator, const Pose3& predicted);

  ScanLocalizationConfig config_;
  std::shared_ptr<const localization::VoxelMap> map_;
  localization::IcpLocalizer localizer_;
  std::unique_ptr<localization::Relocalizer> relocalizer_;  // built at the first start scan
  StartLocalization start_;
  ScanLocalizationStats stats_;
  localization::LocalizationResult last_;
  double last_try_s_ = -1e9;
  double last_stamp_s_ = -1e9;
};

}  // namespace sylva::mission
