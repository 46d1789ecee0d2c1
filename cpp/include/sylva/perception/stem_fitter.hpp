#pragma once
// Stem fitting: RANSAC circles (PCL SACMODEL_CIRCLE2D) on horizontal slices of a trunk,
// refined by a geometric least-squares fit on the inliers, giving the stem centre and the
// diameter at breast height (1.3 m) and at the grasp height with a fit-quality score.
// The paper gives no diameters (Sec. 6); foresters need DBH.
#include <Eigen/Core>
#include <limits>
#include <vector>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/point_cloud.hpp"

namespace sylva::perception {

/// RANSAC circle fits on stem slices; lengths in m, in the frame of the points (x-y
/// horizontal), heights above the ground.
struct StemFitterConfig {
  /// Thickness of the slice a diameter is measured on (forest inventory practice: +-5 cm).
  double slice_thickness_m = 0.10;
  /// RANSAC inlier band: about twice the range noise of a survey-grade or 16-beam scanner.
  double inlier_threshold_m = 0.015;
  /// Plausible stem radii (2.5 cm saplings up to 1.2 m diameter trunks).
  double min_radius_m = 0.025;
  double max_radius_m = 0.6;  ///< see min_radius_m
  /// RANSAC iterations (the sample is 3 points; 500 gives p > 0.999 at 20 % inliers).
  int max_iterations = 500;
  /// RANSAC scores its hypotheses on at most this many points of a slice (an even stride
  /// through it); inliers and the refinement use all of them. Keeps slices of raw, dense
  /// machine maps (thousands of points) cheap.
  int ransac_max_points = 1000;
  /// Fewest points a slice needs to be fitted.
  int min_points = 12;
  /// Breast height above the stem's ground (forestry standard, 1.3 m).
  double breast_height_m = 1.3;
  /// Grasp height above ground of the harvester head (HEAP grabs low on the stem; 1.0 m).
  double grasp_height_m = 1.0;
  /// Angular bins for the arc coverage (10 degrees each); a fit with fewer inliers uses one
  /// bin per inlier (at least 8), so that the coverage measures the arc, not the point count.
  int arc_bins = 36;
  /// Gauss-Newton refinement of centre and radius on the RANSAC inliers.
  bool refine = true;
  /// A fit with an arc coverage below this fraction of the circle is reported with ok = false
  /// (a short arc does not constrain the radius).
  double min_arc_coverage = 0.2;
  /// A fit with fewer inliers than this fraction of the slice's points is not ok.
  double min_inlier_ratio = 0.3;
  /// Elliptic cross-section for the breast- and grasp-height diameters (docs/detection.md):
  /// contiguous slices of `slice_thickness_m` in [section_min_height_m, section_max_height_m]
  /// (on a lattice through breast height) share one second-harmonic shape
  /// rho(psi) = r_k (1 + alpha cos 2 psi + beta sin 2 psi), each slice with its own centre and
  /// mean radius r_k. A circle fitted to one side of an elliptic stem (machine sweeps see ~170
  /// degrees) is off by about 1.4 D e cos 2(view - major axis); the shared shape removes that.
  bool elliptic_section = true;
  double section_min_height_m = 0.6;  ///< above the butt flare and the litter
  double section_max_height_m = 2.4;  ///< below most low branches and the machine-scan crowns
  /// Prior sd of alpha and beta (ridge penalty (inlier_threshold_m / sd)^2): stem sections are
  /// rarely more than ~8 % out of round (e = 0.08: a major/minor diameter ratio of 1.17), so
  /// the amplitude is small; on a half arc the shape trades off against the centre and radius
  /// and needs the prior to stay well conditioned (replay: 0.03 best of 0.01-0.05).
  double ellipticity_prior_sd = 0.03;
  /// A section fit with e = hypot(alpha, beta) above this is not ok (the circle is kept).
  double max_ellipticity = 0.3;
  /// Points per slice the section fit uses at most (an even stride through denser slices).
  int section_max_points = 2000;

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v) {
    v.field("slice_thickness_m", slice_thickness_m);
    v.field("inlier_threshold_m", inlier_threshold_m);
    v.field("min_radius_m", min_radius_m);
    v.field("max_radius_m", max_radius_m);
    v.field("max_iterations", max_iterations);
    v.field("ransac_max_points", ransac_max_points);
    v.field("min_points", min_points);
    v.field("breast_height_m", breast_height_m);
    v.field("grasp_height_m", grasp_height_m);
    v.field("arc_bins", arc_bins);
    v.field("refine", refine);
    v.field("min_arc_coverage", min_arc_coverage);
    v.field("min_inlier_ratio", min_inlier_ratio);
    v.field("elliptic_section", elliptic_section);
    v.field("section_min_height_m", section_min_height_m);
    v.field("section_max_height_m", section_max_height_m);
    v.field("ellipticity_prior_sd", ellipticity_prior_sd);
    v.field("max_ellipticity", max_ellipticity);
    v.field("section_max_points", section_max_points);
  }
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// One circle fit on a slice. `ok` is false when the slice had too few points, RANSAC
/// found no circle in the radius limits, or the arc coverage / inlier ratio is too low
/// (the geometric fields are then still filled where a circle was found).
struct CircleFit {
  bool ok = false;  ///< the circle passed every check
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();  ///< x-y of the centre (the points' frame, m)
  double radius_m = std::numeric_limits<double>::quiet_NaN();    ///< radius in m
  double diameter_m = std::numeric_limits<double>::quiet_NaN();  ///< 2 radius_m
  double height_m = std::numeric_limits<double>::quiet_NaN();  ///< slice centre (z or height above ground)
  int num_points = 0;         ///< points in the slice
  int num_inliers = 0;        ///< points within the inlier band of the circle
  double inlier_ratio = 0.0;  ///< num_inliers / num_points
  double arc_coverage = 0.0;   ///< fraction of the 360 degrees covered by inliers, [0, 1] (StemFitterConfig.arc_bins)
  double rms_residual_m = std::numeric_limits<double>::quiet_NaN();  ///< RMS distance of the inliers to the circle (m)
  /// Quality in [0, 1]: inlier_ratio * min(1, arc_coverage / 0.5) * max(0, 1 - rms / threshold).
  double score = 0.0;
};

/// The elliptic cross-section at one height (StemFitterConfig.elliptic_section): the mean
/// diameter 2 r of the section rho(psi) = r (1 + e cos 2 (psi - major_azimuth_rad)).
struct EllipticSection {
  bool ok = false;  ///< the section was fitted
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();  ///< x-y of the centre (the points' frame, m)
  double mean_diameter_m = std::numeric_limits<double>::quiet_NaN();  ///< 2 r in m
  double height_m = std::numeric_limits<double>::quiet_NaN();  ///< height of the section above the ground (m)
  double ellipticity = 0.0;        ///< shared by the slices of the fit
  double major_azimuth_rad = 0.0;  ///< direction of the major axis from +x, [-pi/2, pi/2]
  int num_inliers = 0;             ///< of this slice
  int num_slices = 0;              ///< slices the shared shape was fitted on
  double rms_residual_m = std::numeric_limits<double>::quiet_NaN();  ///< over all slices' inliers
};

/// Diameters of one stem.
struct StemFit {
  CircleFit breast_height;  ///< slice at ground + breast_height_m
  CircleFit grasp_height;   ///< slice at ground + grasp_height_m
  std::vector<CircleFit> slices;  ///< every slice fitted (for the axis), bottom to top
  /// Stem axis x-y at height h above ground: base_xy + lean_per_m * h (least squares through
  /// the ok slice centres, weighted by score); valid only when axis_ok.
  bool axis_ok = false;
  Eigen::Vector2d base_xy = Eigen::Vector2d::Zero();     ///< axis x-y at the ground (m)
  Eigen::Vector2d lean_per_m = Eigen::Vector2d::Zero();  ///< axis x-y offset per m of height
  /// Elliptic sections at breast and grasp height (not ok when disabled or not fitted).
  EllipticSection breast_section;
  EllipticSection grasp_section;  ///< see breast_section
  /// DBH: the elliptic section's mean diameter, else the breast-height circle, else NaN.
  double dbh_m() const {
    if (breast_section.ok) return breast_section.mean_diameter_m;
    return breast_height.ok ? breast_height.diameter_m : std::numeric_limits<double>::quiet_NaN();
  }
  /// Grasp-height diameter: the elliptic section's, else the circle's, else NaN.
  double graspDiameter() const {
    if (grasp_section.ok) return grasp_section.mean_diameter_m;
    return grasp_height.ok ? grasp_height.diameter_m : std::numeric_limits<double>::quiet_NaN();
  }
  /// Stem centre at breast height (x-y, m): the elliptic section's, else the circle's.
  Eigen::Vector2d breastHeightCentre() const { return breast_section.ok ? breast_section.centre : breast_height.centre; }
};

/// RANSAC circle and elliptic-section fits of stem slices (diameters, axis).
class StemFitter {
 public:
  /// Validates `config` (InvalidArgument).
  explicit StemFitter(const StemFitterConfig& config = {});
  /// The configuration in use.
  const StemFitterConfig& config() const { return config_; }

  /// Fits a circle to x-y points (N x 2, or the first two columns of N x 3).
  CircleFit fitCircle(const Eigen::Ref<const Eigen::MatrixXd>& xy) const;
  /// The same on a list of x-y points.
  CircleFit fitCircle(const std::vector<Eigen::Vector2d>& xy) const;

  /// Fits the slice heights[i] in [h - t/2, h + t/2] of the points (x-y of `points` rows).
  CircleFit fitSlice(const PointMatrix& points, const std::vector<double>& heights, double h) const;

  /// Fits a stem: `points` are the stem's points (with clutter), `heights` their heights
  /// above ground (same length). Slices every `slice_spacing_m` from `min_height_m` to
  /// `max_height_m` give the axis; breast and grasp height slices give the diameters.
  /// Throws InvalidArgument if the sizes differ.
  StemFit fitStem(const PointMatrix& points, const std::vector<double>& heights, double min_height_m = 0.3,
                  double max_height_m = 3.0, double slice_spacing_m = 0.25) const;

 private:
  /// Fills out.breast_section / out.grasp_section from the slices around breast height.
  void fitSections(const PointMatrix& points, const std::vector<double>& heights, StemFit& out) const;

  StemFitterConfig config_;
};

}  // namespace sylva::perception
