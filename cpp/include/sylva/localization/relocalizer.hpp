#pragma once
// Re-localization from a coarse initial pose (several metres off, any heading): a search
// over candidate poses on a grid of x, y and yaw around the guess, each scored by the
// fraction of (coarsely voxelized) scan points that land near the (coarse) map; the best
// candidates are refined by coarse ICP and then by fine ICP against the full map, and the
// best refined result that passes the health checks wins. Used at start-up and when the
// IcpLocalizer reports Lost.
#include <Eigen/Core>
#include <cstdint>
#include <memory>

#include "sylva/core/config.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/core/pose.hpp"
#include "sylva/localization/point_to_plane_icp.hpp"
#include "sylva/localization/voxel_map.hpp"

namespace sylva::localization {

/// Parameters of the global re-localization search.
struct RelocalizerConfig {
  /// Search disc around the guess (m) and its grid step (m): covers a 5 m error (the
  /// re-localization target) with margin; the step is below the coarse ICP's basin (~1.5 m).
  double search_radius_m = 7.0;
  double grid_step_m = 1.0;  ///< see search_radius_m
  /// Headings tried (evenly over 360 deg): 16 -> 22.5 deg apart, inside the coarse ICP's
  /// rotational basin.
  int yaw_steps = 16;
  /// Coarse level: map and scan voxel (m), scan points used for scoring.
  double coarse_voxel_size_m = 0.8;
  int max_scan_points = 400;  ///< see coarse_voxel_size_m
  /// A scan point "hits" the map within this distance (m) when scoring.
  double score_distance_m = 0.6;
  /// Candidates refined by coarse ICP, and of those, by fine ICP.
  int coarse_candidates = 12;
  int fine_candidates = 3;  ///< see coarse_candidates
  /// Fine level: scan voxel (m) and scan points.
  double fine_voxel_size_m = 0.4;
  int fine_max_scan_points = 3000;  ///< see fine_voxel_size_m
  /// Range crop of the scan (m), as in IcpLocalizer.
  double min_range_m = 2.0;
  double max_range_m = 40.0;  ///< see min_range_m
  /// Success needs a fine ICP result with status Ok (or NotConverged) and at least this
  /// inlier ratio. Measured on simulated stands: the right place gives ~1.0 for a full
  /// view but 0.85-0.89 for 5 % of the machine's rear 180 deg scans (the 102 m quick drive),
  /// a scan from a different stand still ~0.81 (the ground fits almost anywhere). 0.9
  /// failed 6 of 60 trials at the right place; 0.85 fails 2 of 60 (sylva eval localization
  /// --quick) and still rejects the other stand (test_relocalizer).
  double min_inlier_ratio = 0.85;
  /// ... and at least this fraction of the scan matched to map structure (map normals
  /// within 53 deg of horizontal: trunks, logs, rocks, but also foliage). A weak check: a
  /// wrong stand still scored 0.52 against 0.49-0.61 at the right place (crowns match
  /// crowns); it only rejects scans with no upright structure matched at all.
  double min_structure_ratio = 0.05;
  /// The winner must beat the best fine result at a clearly different pose (> 1 m or
  /// > 10 deg away) by this inlier-ratio margin, else the result is Ambiguous.
  double min_ambiguity_margin = 0.05;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Outcome of a re-localization.
enum class RelocalizationStatus : std::uint8_t {
  Ok = 0,         ///< a candidate was refined to a healthy fine ICP result
  Ambiguous = 1,  ///< two different poses fit about equally well (repetitive stand)
  Failed = 2,     ///< no candidate passed the fine checks
  InvalidInput = 3,  ///< empty scan or map
};
/// The status as a lower-case name ("ok", "ambiguous", ...).
const char* relocalizationStatusName(RelocalizationStatus status);

/// The outcome of a re-localization.
struct RelocalizationResult {
  RelocalizationStatus status = RelocalizationStatus::InvalidInput;  ///< whether `pose` can be used
  Pose3 pose;       ///< the refined sensor pose (map frame)
  IcpResult icp;    ///< the fine ICP of the winner
  int candidates_scored = 0;  ///< grid candidates scored on the coarse map
  double best_score = 0.0;        ///< coarse hit fraction of the best candidate
  double runner_up_inlier_ratio = 0.0;  ///< best fine inlier ratio at a different pose
  double structure_ratio = 0.0;  ///< fraction of the scan matched to non-ground map structure
  double time_ms = 0.0;  ///< wall time of relocalize()
  /// Whether status is Ok.
  bool ok() const { return status == RelocalizationStatus::Ok; }
};

/// Re-localization when the localizer is lost or has no initial pose: a grid of positions
/// and headings around a coarse guess is scored against a coarse map, the best candidates
/// are refined by coarse then fine ICP, and the result is checked for ambiguity.
class Relocalizer {
 public:
  /// `map` is the fine map (as used by IcpLocalizer); the coarse map is derived from it.
  explicit Relocalizer(std::shared_ptr<const VoxelMap> map, RelocalizerConfig config = RelocalizerConfig());
  /// The parameters.
  const RelocalizerConfig& config() const { return config_; }
  /// The coarse map derived from the fine one.
  const VoxelMap& coarseMap() const { return coarse_map_; }

  /// Searches around `coarse_guess` (sensor pose, map frame; its roll, pitch and z are
  /// kept as the starting values). The scan is in the sensor frame (already deskewed, or
  /// taken standing still). Candidate scoring is parallel (TBB); the result does not
  /// depend on the thread count.
  RelocalizationResult relocalize(const PointCloud& scan, const Pose3& coarse_guess) const;

 private:
  std::shared_ptr<const VoxelMap> map_;
  RelocalizerConfig config_;
  VoxelMap coarse_map_;
};

}  // namespace sylva::localization
