#pragma once
// The stem axis of a tree whose diameter is already known (from the prior map's stand
// detection), fitted to a machine's local map: a Hough vote for the centre over circles of
// the known radius, then a robust Gauss-Newton fit of the leaning axis with that radius.
//
// Why: the machine sees a stem from one side, 4-6 m away, with a few 16-beam rings. A free
// circle fit on such an arc is poorly conditioned in its radius, and a wrong radius moves
// the centre by the radius error (measured in the mission: DBH 0.05-0.14 m fitted to stems
// of 0.35-0.50 m, grasp targets 0.12-0.25 m off the true axis). With the radius known, an
// arc of 40 degrees fixes the centre, and the vote cannot be pulled onto a sapling or a
// branch next to the stem.
#include <Eigen/Core>
#include <limits>
#include <string>

#include "sylva/core/config.hpp"
#include "sylva/core/point_cloud.hpp"

namespace sylva::perception {

/// The axis fit of a stem whose diameter is known (from the map); lengths in m, heights
/// above the ground, the frame of the points.
struct KnownDiameterStemConfig {
  double min_height_m = 0.5;        ///< band above ground the fit uses (above litter and butt flare)
  double max_height_m = 2.6;        ///< (below the crowns a machine scan reaches)
  /// The centre is searched within this distance of the seed (the prior map position seen
  /// through the localization: a few cm off; 0.5 m also covers a poor map position), plus
  /// max_lean_per_m per m of height from the seed's height (the axis of a leaning stem).
  double search_radius_m = 0.5;
  double hough_cell_m = 0.01;       ///< resolution of the centre vote
  double inlier_threshold_m = 0.04; ///< |distance to the axis - radius| of an inlier
  double lean_prior_sd_per_m = 0.05;///< ridge prior on the lean (5 cm per m: about 3 degrees)
  double max_lean_per_m = 0.45;     ///< a fitted lean above this (24 degrees) is not a stem
  int min_inliers = 30;             ///< fewest inliers of an accepted axis
  /// Angular coverage of the inliers around the axis, as a fraction of the circle; a
  /// machine sees about half of a stem, a single ring at 5 m still ~0.15.
  double min_arc_coverage = 0.12;
  double ground_cell_m = 1.0;       ///< ground model of the patch (GroundGrid)
  /// Returns the fitted cross-section would have hidden from the viewpoint (their ray passes
  /// through it, they lie beyond its near surface), as a share of its inliers, above which it
  /// is not a stem: a LiDAR sees no further than a stem's surface. Measured on true stems:
  /// at most 1 % in the simulated machine's scans, up to 13 % in one-sided views of the real
  /// labelled plots (leaning, noisy stems of a mobile scan); a circle laid over a bush or a
  /// clump of returns holds them all around its inside.
  double max_shadowed_share = 0.25;
  /// An axis (at the seed's height) farther than this from the seed is not the expected stem: the
  /// seed is the prior map's position (about 1 cm off) through the localization (0.1 m off
  /// at worst in the mission matrix). A circle of the stem's radius laid against the near
  /// surface of a thicker neighbour lies half a metre off and is refused rather than
  /// returned as the target; the vote still searches the wider disc, so a stem near the
  /// limit has all of its surface in it.
  double max_offset_m = 0.3;
  /// Vote peaks (at least a radius apart, most votes first) fitted and tested; the map
  /// position chooses among those that pass. Bounds the cost (one robust fit each).
  int max_candidates = 8;
  /// Uncertainty of the seed (the map position through the localization) with which a
  /// candidate's inliers are weighed: a Gaussian of its distance to the seed. The prior map
  /// puts stems ~1 cm off, the localization 1-2 cm on average and 0.1 m at worst in the
  /// mission matrix; 0.15 m lets centres within about 0.1 m compete on their support.
  double position_prior_sd_m = 0.15;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v) {
    v.field("min_height_m", min_height_m);
    v.field("max_height_m", max_height_m);
    v.field("search_radius_m", search_radius_m);
    v.field("hough_cell_m", hough_cell_m);
    v.field("inlier_threshold_m", inlier_threshold_m);
    v.field("lean_prior_sd_per_m", lean_prior_sd_per_m);
    v.field("max_lean_per_m", max_lean_per_m);
    v.field("min_inliers", min_inliers);
    v.field("min_arc_coverage", min_arc_coverage);
    v.field("ground_cell_m", ground_cell_m);
    v.field("max_shadowed_share", max_shadowed_share);
    v.field("max_offset_m", max_offset_m);
    v.field("max_candidates", max_candidates);
    v.field("position_prior_sd_m", position_prior_sd_m);
  }
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// The fitted axis of a stem of known diameter.
struct KnownDiameterStemFit {
  bool ok = false;  ///< an axis was found and passed the checks
  std::string why;  ///< why not ok ("" when ok)
  /// Axis centre at height h above ground: base_xy + lean_per_m * h (frame of the points).
  Eigen::Vector2d base_xy = Eigen::Vector2d::Zero();
  Eigen::Vector2d lean_per_m = Eigen::Vector2d::Zero();  ///< axis x-y offset per m of height
  double ground_z_m = std::numeric_limits<double>::quiet_NaN();  ///< ground under the axis
  int band_points = 0;       ///< points in the height band and search disc
  int inliers = 0;           ///< points within inlier_threshold_m of the stem surface
  double arc_coverage = 0.0; ///< fraction of the circle covered by inliers (36 bins)
  double rms_residual_m = std::numeric_limits<double>::quiet_NaN();  ///< RMS of the inliers' residuals (m)
  int shadowed_points = 0;   ///< returns behind the fitted cross-section, seen through it (not inliers)
  int candidates = 0;        ///< vote peaks fitted and tested
  /// Axis x-y (m) at this height above the ground.
  Eigen::Vector2d centreAt(double height_above_ground_m) const { return base_xy + lean_per_m * height_above_ground_m; }
};

/// Fits the axis of a stem of diameter `diameter_m` near `seed_xy` in `points` (N x 3,
/// gravity-aligned: z up). `seed_xy` is the axis' x-y at `seed_height_m` above the ground:
/// the stand detection's tree positions (TreeDetection::position, the tree list of
/// `sylva detect` and of the mission) are the axis at the ground (0); a field inventory
/// measures stem positions at breast height (1.3). The distance to the seed (max_offset_m,
/// position_prior_sd_m) is taken at that height, so a leaning stem's axis is compared with
/// its own point, and the band of heights the fit uses reaches out from the seed by
/// max_lean_per_m per m of height from it. `viewpoint_xy` is where the sensors looked from:
/// the centre lies behind the seen surface. Not ok (with `why`) when the patch has too few
/// points on such a stem. InvalidArgument for a non-finite or non-positive diameter,
/// non-finite seed, seed height or viewpoint, or a bad config.
KnownDiameterStemFit fitStemWithKnownDiameter(const PointMatrix& points, const Eigen::Vector2d& seed_xy,
                                              double seed_height_m, const Eigen::Vector2d& viewpoint_xy,
                                              double diameter_m, const KnownDiameterStemConfig& config = {});

}  // namespace sylva::perception
