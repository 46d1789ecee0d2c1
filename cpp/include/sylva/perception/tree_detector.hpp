#pragma once
// Tree (trunk) detection in a local map or a tile of a stand (paper Sec. 6 and 9.3).
//
// Paper pipeline: crop, gravity-aligned frame, density cap, ground and crown crop,
// Euclidean clusters, size filters (points, width), PCA gravity-alignment score,
// minimum height, an x-y bounding ellipse; the detection closest to the expected tree
// is the grasp target. Beyond the paper (its failure analysis, App. "Tree Detection from
// Local Maps"): stems are also found as circles in horizontal slices grown vertically,
// which survives clusters merged by branches, touching crowns and vegetation; duplicate
// detections of one stem are merged; every stem gets a RANSAC diameter (StemFitter).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/point_cloud.hpp"
#include "sylva/perception/ground_grid.hpp"
#include "sylva/perception/stem_fitter.hpp"

namespace sylva::perception {

/// Thresholds of the tree detector; lengths in m, heights above the ground, the frame the
/// points are given in (gravity-aligned, z up).
struct TreeDetectorConfig {
  // --- crop (paper Sec. 6: box to the arm's reach) ---
  /// [x_min, y_min, x_max, y_max] in the gravity-aligned frame, or empty for no x-y crop.
  std::vector<double> crop_box_xy_m;

  // --- ground and crown crop ---
  /// "grid": a coarse ground grid from the lowest points (uneven terrain, stands);
  /// "flat": the plane z = ground_z_m (the paper's crop below the highest wheel centre).
  std::string ground_mode = "grid";
  double ground_z_m = 0.0;          ///< flat ground height in the gravity frame
  double ground_cell_m = 1.0;       ///< ground grid cell (coarser than a stem, finer than relief)
  /// Points below this height above ground are ground (paper: below the highest wheel centre,
  /// about 0.5 m on the M545).
  double min_height_above_ground_m = 0.5;
  /// Points above are crown (paper crops the crowns; 6 m keeps the stem section of interest).
  double max_height_above_ground_m = 6.0;

  // --- density cap (paper: maximal density of the concatenated cloud) ---
  /// One point kept per voxel of this size (the first in input order); 0 disables.
  double voxel_size_m = 0.02;

  // --- paper cluster pipeline (Sec. 6, values of Sec. 9.3) ---
  double cluster_tolerance_m = 0.10;   ///< App.: <= 0.1 m works for dense clouds
  int min_cluster_points = 1000;       ///< Sec. 9.3
  int max_cluster_points = 5000000;    ///< no limit in practice
  double max_cluster_width_m = 2.5;    ///< Sec. 9.3 ("diameter bigger than 2.5 m")
  double min_gravity_alignment = 0.8;  ///< Sec. 9.3 (|largest principal axis . z|)
  double min_cluster_height_m = 1.5;   ///< Sec. 6 "minimum height" (value not given; a grasp needs 1.5 m)
  double ellipse_sigmas = 2.0;         ///< ellipse semi-axes = sigmas * sqrt(x-y eigenvalues)
  /// Run the paper's cluster pipeline (3D Euclidean clusters of the band). The stem search
  /// finds stems in merged clutter as well; stand mode turns the clusters off (their cost is
  /// most of a dense tile's, and without keep_unfitted_clusters they add no detection the
  /// stem search misses).
  bool use_cluster_pipeline = true;
  /// Keep cluster detections that have no stem circle (the paper's behaviour). When false,
  /// only clusters confirmed by a stem fit count (fewer bush false positives).
  bool keep_unfitted_clusters = true;

  // --- stem search in slices (clutter robustness) ---
  bool use_stem_search = true;          ///< run the stem search in slices (the clusters miss merged stems)
  double stem_min_height_m = 0.4;       ///< lowest slice above ground (below: stumps, litter)
  double stem_max_height_m = 3.0;       ///< highest slice (below most crowns)
  double stem_slice_spacing_m = 0.2;    ///< vertical step between the fine search slices
  double slice_cluster_tolerance_m = 0.05;  ///< 2D clusters inside a slice
  int max_circles_per_cluster = 3;      ///< circles extracted one after the other from a slice cluster
  double min_slice_score = 0.15;        ///< CircleFit.score a slice circle needs to seed or grow a stem
  int stem_min_slices = 5;              ///< slices a stem must span (5 x 0.2 m = 0.8 m of stem)
  double stem_link_distance_m = 0.08;   ///< centre jump allowed between consecutive slices
  double stem_max_lean_deg = 25.0;      ///< axis lean from vertical
  double stem_point_margin_m = 0.08;    ///< points within radius + margin of the axis belong to the stem
  /// A stem rises above the slices that measure its DBH: a stem-search chain needs at least
  /// coarse_min_points returns within radius + stem_point_margin_m of its axis this high or
  /// higher above the ground at its base (bark, branches or foliage; any tree of the band
  /// has them). 1.9 m = breast height 1.3 m + the thickest fit slice 0.6 m. Below it a chain
  /// is a stump, a snag broken off near breast height or an upright log end, whose circles
  /// give a DBH from a slice that holds its top; the coarse slabs overlap, so such an object
  /// only 0.2 m tall can still span the 5 slabs of a chain.
  double stem_min_top_height_m = 1.9;
  /// Slab thicknesses of the coarser stem-search scales, beside the finest one
  /// (stem.slice_thickness_m). A slab of thickness t through a stem of diameter D seen on a
  /// fraction f of its circumference holds pi D f t rho points at a surface sampling density
  /// rho (points per m^2 of bark): a 10 cm slice of a 0.15 m stem holds 2-3 points at 40 /m^2
  /// (uniformly sampled synthetic stands, the far stems of a TLS plot, a sparse MLS), too few
  /// for a circle; a 0.6 m slab holds 6-12. Every scale runs the same search; where several
  /// find one stem, the finest wins. Empty: the fine scale only.
  std::vector<double> coarse_slice_thicknesses_m = {0.25, 0.6};
  /// Density cap of a coarse scale: one point per voxel of (thickness / this) (a dense cloud
  /// would give a coarse slab of one stem thousands of points the circle does not need).
  double coarse_voxel_ratio = 6.0;
  /// Fewest circle inliers on a coarse slab (the fine slices need stem.min_points). Few: a
  /// coarse slab is for bark sampled at tens of points per m^2; the arc coverage, the empty
  /// interior and a chain of slabs over most of the stem band carry the evidence.
  int coarse_min_points = 5;
  /// The stem fits (axis, DBH) use slices of the thickness that gives each about
  /// `fit_points_per_slice` points of the stem, between stem.slice_thickness_m and
  /// max_fit_slice_thickness_m (a sparse stem gets thick slices, a dense one thin ones).
  int fit_points_per_slice = 24;
  double max_fit_slice_thickness_m = 0.6;  ///< thickest fit slice (the coarsest search slab)
  /// Stem fits (axis, DBH) use every point of the ground/crown band, not only the density-
  /// capped ones: the cap's first-point-per-voxel turns the range noise of repeated scans
  /// into a uniform shell and biases one-sided radii low (measured, docs/detection.md).
  bool fit_on_all_points = true;

  // --- results ---
  double merge_distance_m = 0.3;        ///< detections closer in x-y are one tree (App.)
  double height_search_radius_m = 1.0;  ///< tree height = highest point within this radius

  // --- stem top and snags (dead stems broken off, no crown) ---
  /// A stem is followed up from the band along its own returns (within radius +
  /// stem_point_margin_m of its axis, extended upward); a gap longer than this ends it: a
  /// broken top, or the stem lost from view in its crown. 1 m: five times the fine slice, more
  /// than the gaps between the bark returns of a sparse scan's upper stem.
  double stem_top_gap_m = 1.0;
  /// Returns between radius + 2 stem_point_margin_m and radius + this of the axis are
  /// branches and foliage (a crown around the stem), not bark: 1 m holds the inner crown of a
  /// young conifer and the limbs of a broadleaf where they leave the stem.
  double crown_reach_m = 1.0;
  /// A snag's top is bare bark: over its last snag_top_window_m (2 m, the length of a broken
  /// top above which nothing of the tree stands) it has at most half as many crown as bark
  /// returns (half: a live tree losing sight of its stem has its branches around it), and it
  /// ends at least snag_below_canopy_m (2 m: more than the gap that ends a stem) below the
  /// highest return over it (the tip of a live tree is that highest return), or the
  /// snag_bare_stem_m (4 m) below the window, from stem_min_height_m up (lower down the
  /// ground around the base), are bare too (at most half as many crown as bark returns: a
  /// snag in the open; a live tree has its crown below its tip).
  double snag_top_window_m = 2.0;
  double snag_below_canopy_m = 2.0;  ///< see snag_top_window_m
  double snag_bare_stem_m = 4.0;     ///< see snag_top_window_m
  /// No returns over a stem's top shows no crown only where the scan sees the top: a snag's
  /// top window holds at least this share of the bark voxels per metre of the snag_bare_stem_m
  /// of stem below it (down to stem_min_height_m), and the snag_top_window_m over its top (from
  /// half a stem_top_gap_m up, within crown_reach_m of the axis) at most half as many returns as
  /// its top's bark. A stem fading out of view (above a ground scanner's vertical field of
  /// view, behind other stems and crowns) thins out toward its last returns and its crown is
  /// not sampled either: sylva::sim's handheld walk sees 10-14 m of stem and nothing above on
  /// 1 in 8 of its trees, at 0.06-0.38 of the density below; the broken tops of sylva.standgen's
  /// snags and of the labelled real plots are seen at 0.57-1.0 (docs/detection.md). Half.
  double snag_seen_to_top_fraction = 0.5;
  /// The grasp target must be within this x-y distance of the expected position
  /// (else status NoTargetNearExpected: the machine falls back to blind grabbing, Sec. 9.3).
  double max_target_distance_m = 2.0;

  StemFitterConfig stem;  ///< the circle fits of slices and stems (breast and grasp height)

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v) {
    v.field("crop_box_xy_m", crop_box_xy_m);
    v.field("ground_mode", ground_mode);
    v.field("ground_z_m", ground_z_m);
    v.field("ground_cell_m", ground_cell_m);
    v.field("min_height_above_ground_m", min_height_above_ground_m);
    v.field("max_height_above_ground_m", max_height_above_ground_m);
    v.field("voxel_size_m", voxel_size_m);
    v.field("cluster_tolerance_m", cluster_tolerance_m);
    v.field("min_cluster_points", min_cluster_points);
    v.field("max_cluster_points", max_cluster_points);
    v.field("max_cluster_width_m", max_cluster_width_m);
    v.field("min_gravity_alignment", min_gravity_alignment);
    v.field("min_cluster_height_m", min_cluster_height_m);
    v.field("ellipse_sigmas", ellipse_sigmas);
    v.field("use_cluster_pipeline", use_cluster_pipeline);
    v.field("keep_unfitted_clusters", keep_unfitted_clusters);
    v.field("use_stem_search", use_stem_search);
    v.field("stem_min_height_m", stem_min_height_m);
    v.field("stem_max_height_m", stem_max_height_m);
    v.field("stem_slice_spacing_m", stem_slice_spacing_m);
    v.field("slice_cluster_tolerance_m", slice_cluster_tolerance_m);
    v.field("max_circles_per_cluster", max_circles_per_cluster);
    v.field("min_slice_score", min_slice_score);
    v.field("stem_min_slices", stem_min_slices);
    v.field("stem_link_distance_m", stem_link_distance_m);
    v.field("stem_max_lean_deg", stem_max_lean_deg);
    v.field("stem_point_margin_m", stem_point_margin_m);
    v.field("stem_min_top_height_m", stem_min_top_height_m);
    v.field("coarse_slice_thicknesses_m", coarse_slice_thicknesses_m);
    v.field("coarse_voxel_ratio", coarse_voxel_ratio);
    v.field("coarse_min_points", coarse_min_points);
    v.field("fit_points_per_slice", fit_points_per_slice);
    v.field("max_fit_slice_thickness_m", max_fit_slice_thickness_m);
    v.field("fit_on_all_points", fit_on_all_points);
    v.field("merge_distance_m", merge_distance_m);
    v.field("height_search_radius_m", height_search_radius_m);
    v.field("stem_top_gap_m", stem_top_gap_m);
    v.field("crown_reach_m", crown_reach_m);
    v.field("snag_top_window_m", snag_top_window_m);
    v.field("snag_below_canopy_m", snag_below_canopy_m);
    v.field("snag_bare_stem_m", snag_bare_stem_m);
    v.field("snag_seen_to_top_fraction", snag_seen_to_top_fraction);
    v.field("max_target_distance_m", max_target_distance_m);
    v.nested("stem", stem);
  }
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// Which step found a detection: the paper's cluster pipeline or the stem search.
enum class DetectionSource { Cluster = 0, Stem = 1 };
/// "cluster" or "stem" (the CSV's source column).
const char* detectionSourceName(DetectionSource s);

/// One detected tree.
struct TreeDetection {
  /// x, y of the stem axis at the ground and z of the ground there, in the frame the cloud's
  /// stored coordinates use (add PointCloud::origin() for the source frame).
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  /// Stem centre at breast height (x-y), or the base position without a fit.
  Eigen::Vector2d breast_height_xy = Eigen::Vector2d::Zero();
  double dbh_m = std::numeric_limits<double>::quiet_NaN();             ///< NaN when not fitted
  double grasp_diameter_m = std::numeric_limits<double>::quiet_NaN();  ///< at stem.grasp_height_m
  /// Height above the ground: the highest point within height_search_radius_m of the base,
  /// or stem_top_m for a snag (the crowns above a snag are its neighbours').
  double height_m = 0.0;
  /// Height above the ground at the base of the stem's highest own return, followed up from
  /// the band (TreeDetectorConfig::stem_top_gap_m); NaN when not measured.
  double stem_top_m = std::numeric_limits<double>::quiet_NaN();
  /// A standing dead stem broken off with no crown (TreeDetectorConfig, snag_*): an
  /// inventory stem with its DBH, not a harvest target like a live tree.
  bool snag = false;
  double score = 0.0;           ///< confidence in [0, 1]
  double gravity_alignment = 0.0;  ///< PCA score of the cluster or the stem axis
  Eigen::Vector2d ellipse_semi_axes_m = Eigen::Vector2d::Zero();  ///< x-y bounding ellipse (major, minor)
  double ellipse_angle_rad = 0.0;  ///< major axis direction from +x
  int num_points = 0;           ///< points of the cluster / stem
  int num_slices = 0;           ///< slices with a circle (stem search)
  double search_slice_m = 0.0;  ///< slab thickness of the stem-search scale that found it (0: cluster)
  double fit_slice_m = 0.0;     ///< slice thickness of the stem fit (DBH)
  DetectionSource source = DetectionSource::Cluster;  ///< the step that found it
  CircleFit dbh_fit;    ///< the breast-height circle
  CircleFit grasp_fit;  ///< the circle at stem.grasp_height_m
  EllipticSection dbh_section;  ///< the elliptic section dbh_m comes from when ok
};

/// Outcome of a detection: trees found, none, none near the expected tree, or no input points.
enum class DetectionStatus { Ok = 0, NoTrees = 1, NoTargetNearExpected = 2, EmptyInput = 3 };
/// The status's name ("ok", "no_trees", ...).
const char* detectionStatusName(DetectionStatus s);

/// What each stage of a detection kept and dropped.
struct DetectionStats {
  std::size_t input_points = 0;     ///< points given
  std::size_t cropped_points = 0;   ///< after the x-y crop
  std::size_t band_points = 0;      ///< after ground/crown crop and the density cap
  std::size_t clusters = 0;        ///< Euclidean clusters of the band
  std::size_t rejected_size = 0;    ///< too few points
  std::size_t rejected_width = 0;      ///< clusters wider than max_cluster_width_m
  std::size_t rejected_alignment = 0;  ///< clusters below min_gravity_alignment
  std::size_t rejected_height = 0;     ///< clusters lower than min_cluster_height_m
  std::size_t slice_circles = 0;       ///< circles accepted in the search slices
  std::size_t stems = 0;               ///< stem-search chains accepted as stems
  std::size_t rejected_short_stems = 0;  ///< stem-search chains with nothing above stem_min_top_height_m
  std::size_t merged_duplicates = 0;  ///< detections merged into another one of the same tree
  double time_s = 0.0;                ///< wall time in s
};

/// The trees of a detection, the grasp target and the statistics.
struct DetectionResult {
  DetectionStatus status = DetectionStatus::EmptyInput;  ///< outcome
  std::vector<TreeDetection> trees;  ///< sorted by x, then y
  int target_index = -1;             ///< index in trees of the grasp target, -1 if none
  DetectionStats stats;              ///< per-stage counts
  /// The grasp target, or nullptr when there is none.
  const TreeDetection* target() const {
    return target_index >= 0 ? &trees[static_cast<std::size_t>(target_index)] : nullptr;
  }
};

/// Tree detection in a local map or a stand tile (see the file's comment).
class TreeDetector {
 public:
  /// Validates `config` (InvalidArgument).
  explicit TreeDetector(const TreeDetectorConfig& config = {});
  /// The configuration in use.
  const TreeDetectorConfig& config() const { return config_; }

  /// Detects trees in `cloud` (stored coordinates). `cloud_to_gravity` maps them to a
  /// gravity-aligned frame (z up; identity when the cloud already is); detections are in
  /// that frame. With `expected_xy` the closest detection becomes the grasp target.
  /// InvalidArgument for non-finite points.
  DetectionResult detect(const PointCloud& cloud, const std::optional<Eigen::Vector2d>& expected_xy = std::nullopt,
                         const Eigen::Isometry3d& cloud_to_gravity = Eigen::Isometry3d::Identity()) const;

  /// The same on raw points with a ground model given by the caller (stand mode builds it
  /// per tile); `points` are gravity-aligned.
  DetectionResult detectPoints(const PointMatrix& points, const GroundGrid& ground,
                               const std::optional<Eigen::Vector2d>& expected_xy = std::nullopt) const;

 private:
  TreeDetectorConfig config_;
  StemFitter fitter_;
};

/// Keeps one point per voxel (the first in input order): a deterministic density cap that,
/// unlike a centroid voxel filter, keeps measured points (for circle fits). Returns row indices.
std::vector<std::size_t> voxelDownsampleIndices(const PointMatrix& points, double voxel_m);

}  // namespace sylva::perception
