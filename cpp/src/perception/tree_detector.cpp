// Tree detection: the paper's cluster pipeline plus a slice-based stem search (docs/perception.md).
#include "sylva/perception/tree_detector.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <unordered_set>

#include "pcl_ops.hpp"
#include "planar_clusters.hpp"
#include "stem_top.hpp"
#include "sylva/core/logging.hpp"

namespace sylva::perception {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

const char* detectionSourceName(DetectionSource s) {
  switch (s) {
    case DetectionSource::Cluster: return "cluster";
    case DetectionSource::Stem: return "stem";
  }
  return "unknown";
}

const char* detectionStatusName(DetectionStatus s) {
  switch (s) {
    case DetectionStatus::Ok: return "ok";
    case DetectionStatus::NoTrees: return "no_trees";
    case DetectionStatus::NoTargetNearExpected: return "no_target_near_expected";
    case DetectionStatus::EmptyInput: return "empty_input";
  }
  return "unknown";
}

void TreeDetectorConfig::validate() const {
  const std::string p = "TreeDetectorConfig.";
  require(crop_box_xy_m.empty() || crop_box_xy_m.size() == 4,
          p + "crop_box_xy_m must be empty or [x_min, y_min, x_max, y_max], got " +
              std::to_string(crop_box_xy_m.size()) + " values");
  if (crop_box_xy_m.size() == 4) {
    require(crop_box_xy_m[0] < crop_box_xy_m[2] && crop_box_xy_m[1] < crop_box_xy_m[3],
            p + "crop_box_xy_m needs x_min < x_max and y_min < y_max");
  }
  require(ground_mode == "grid" || ground_mode == "flat",
          p + "ground_mode must be 'grid' or 'flat', got '" + ground_mode + "'");
  require(std::isfinite(ground_z_m), p + "ground_z_m must be finite");
  require(ground_cell_m > 0, p + "ground_cell_m must be > 0");
  require(max_height_above_ground_m > min_height_above_ground_m,
          p + "max_height_above_ground_m must be > min_height_above_ground_m");
  require(voxel_size_m >= 0, p + "voxel_size_m must be >= 0");
  require(cluster_tolerance_m > 0, p + "cluster_tolerance_m must be > 0");
  require(min_cluster_points >= 1, p + "min_cluster_points must be >= 1");
  require(max_cluster_points >= min_cluster_points, p + "max_cluster_points must be >= min_cluster_points");
  require(max_cluster_width_m > 0, p + "max_cluster_width_m must be > 0");
  require(min_gravity_alignment >= 0 && min_gravity_alignment <= 1, p + "min_gravity_alignment must be in [0, 1]");
  require(min_cluster_height_m >= 0, p + "min_cluster_height_m must be >= 0");
  require(ellipse_sigmas > 0, p + "ellipse_sigmas must be > 0");
  require(stem_max_height_m > stem_min_height_m, p + "stem_max_height_m must be > stem_min_height_m");
  require(stem_min_height_m >= 0, p + "stem_min_height_m must be >= 0");
  require(stem_slice_spacing_m > 0, p + "stem_slice_spacing_m must be > 0");
  require(slice_cluster_tolerance_m > 0, p + "slice_cluster_tolerance_m must be > 0");
  require(max_circles_per_cluster >= 1, p + "max_circles_per_cluster must be >= 1");
  require(min_slice_score >= 0 && min_slice_score <= 1, p + "min_slice_score must be in [0, 1]");
  require(stem_min_slices >= 2, p + "stem_min_slices must be >= 2");
  require(stem_link_distance_m > 0, p + "stem_link_distance_m must be > 0");
  require(stem_max_lean_deg >= 0 && stem_max_lean_deg < 90, p + "stem_max_lean_deg must be in [0, 90)");
  require(stem_point_margin_m >= 0, p + "stem_point_margin_m must be >= 0");
  require(stem_min_top_height_m >= 0 && stem_min_top_height_m <= stem_max_height_m,
          p + "stem_min_top_height_m must be in [0, stem_max_height_m] (the stem fits see no point above it)");
  for (double t : coarse_slice_thicknesses_m)
    require(std::isfinite(t) && t > stem.slice_thickness_m && t <= stem_max_height_m - stem_min_height_m,
            p + "coarse_slice_thicknesses_m must be thicker than stem.slice_thickness_m and fit in the stem band, got " +
                std::to_string(t));
  require(coarse_voxel_ratio >= 1, p + "coarse_voxel_ratio must be >= 1");
  require(coarse_min_points >= 3, p + "coarse_min_points must be >= 3");
  for (const auto& [name, v] : {std::pair<const char*, double>{"stem_top_gap_m", stem_top_gap_m},
                                {"crown_reach_m", crown_reach_m},
                                {"snag_top_window_m", snag_top_window_m},
                                {"snag_bare_stem_m", snag_bare_stem_m}})
    require(std::isfinite(v) && v > 0, p + name + " must be > 0, got " + std::to_string(v));
  require(crown_reach_m > 2.0 * stem_point_margin_m, p + "crown_reach_m must be > 2 stem_point_margin_m");
  require(std::isfinite(snag_below_canopy_m) && snag_below_canopy_m >= 0, p + "snag_below_canopy_m must be >= 0");
  require(std::isfinite(snag_seen_to_top_fraction) && snag_seen_to_top_fraction >= 0,
          p + "snag_seen_to_top_fraction must be >= 0");
  require(fit_points_per_slice >= stem.min_points, p + "fit_points_per_slice must be >= stem.min_points");
  require(max_fit_slice_thickness_m >= stem.slice_thickness_m,
          p + "max_fit_slice_thickness_m must be >= stem.slice_thickness_m");
  require(merge_distance_m >= 0, p + "merge_distance_m must be >= 0");
  require(height_search_radius_m > 0, p + "height_search_radius_m must be > 0");
  require(max_target_distance_m > 0, p + "max_target_distance_m must be > 0");
  stem.validate();
}

std::vector<std::size_t> voxelDownsampleIndices(const PointMatrix& points, double voxel_m) {
  std::vector<std::size_t> keep;
  const auto n = static_cast<std::size_t>(points.rows());
  if (voxel_m <= 0) {
    keep.resize(n);
    for (std::size_t i = 0; i < n; ++i) keep[i] = i;
    return keep;
  }
  if (n == 0) return keep;
  Eigen::RowVector3d mn = points.colwise().minCoeff();
  std::unordered_set<std::uint64_t> seen;
  seen.reserve(n / 2 + 16);
  keep.reserve(n / 2 + 16);
  const double inv = 1.0 / voxel_m;
  for (std::size_t i = 0; i < n; ++i) {
    auto r = static_cast<Eigen::Index>(i);
    // 21 bits per axis: 2 M voxels per axis (42 km at 2 cm) is far beyond a tile.
    auto q = [&](int a) {
      return static_cast<std::uint64_t>(static_cast<std::int64_t>((points(r, a) - mn(a)) * inv)) & 0x1FFFFFu;
    };
    std::uint64_t key = q(0) | (q(1) << 21) | (q(2) << 42);
    if (seen.insert(key).second) keep.push_back(i);
  }
  return keep;
}

TreeDetector::TreeDetector(const TreeDetectorConfig& config) : config_(config), fitter_(config.stem) {
  config_.validate();
}

DetectionResult TreeDetector::detect(const PointCloud& cloud, const std::optional<Eigen::Vector2d>& expected_xy,
                                     const Eigen::Isometry3d& cloud_to_gravity) const {
  cloud.validate("TreeDetector.detect cloud");
  if (cloud.empty()) {
    DetectionResult r;
    r.status = DetectionStatus::EmptyInput;
    return r;
  }
  PointMatrix pts = cloud.xyz();
  if (!cloud_to_gravity.isApprox(Eigen::Isometry3d::Identity())) {
    const Eigen::Matrix3d rot = cloud_to_gravity.linear();
    const Eigen::Vector3d t = cloud_to_gravity.translation();
    for (Eigen::Index i = 0; i < pts.rows(); ++i) pts.row(i) = (rot * pts.row(i).transpose() + t).transpose();
  }
  // Crop first so the ground grid covers only the area of interest.
  if (config_.crop_box_xy_m.size() == 4) {
    const auto& b = config_.crop_box_xy_m;
    std::vector<Eigen::Index> rows;
    for (Eigen::Index i = 0; i < pts.rows(); ++i) {
      if (pts(i, 0) >= b[0] && pts(i, 0) <= b[2] && pts(i, 1) >= b[1] && pts(i, 1) <= b[3]) rows.push_back(i);
    }
    PointMatrix c(static_cast<Eigen::Index>(rows.size()), 3);
    for (std::size_t k = 0; k < rows.size(); ++k) c.row(static_cast<Eigen::Index>(k)) = pts.row(rows[k]);
    pts.swap(c);
  }
  DetectionResult r;
  if (pts.rows() == 0) {
    r.stats.input_points = cloud.size();
    r.status = DetectionStatus::EmptyInput;
    return r;
  }
  GroundGrid ground = config_.ground_mode == "flat" ? GroundGrid::flat(config_.ground_z_m)
                                                    : GroundGrid::build(pts, config_.ground_cell_m);
  r = detectPoints(pts, ground, expected_xy);
  r.stats.input_points = cloud.size();
  return r;
}

namespace {

struct SliceCircle {
  int slice = 0;
  double height = 0;  ///< slab centre above ground
  Eigen::Vector2d centre;
  double radius = 0;
  double score = 0;
};

struct Chain {
  std::vector<SliceCircle> circles;
};

// One scale of the stem search (TreeDetectorConfig: the fine slices, or a coarse slab).
struct SearchScale {
  double thickness_m = 0.1;
  double spacing_m = 0.2;
  double voxel_m = 0.02;
  double cluster_tolerance_m = 0.05;
  double inlier_threshold_m = 0.015;
  double link_distance_m = 0.08;
  int min_points = 12;
  int min_slices = 5;
};

// A coarse slab of thickness t keeps one point per t / coarse_voxel_ratio voxel, clusters
// at twice that (the spacing of its points on bark), steps by the fine spacing (the slabs
// overlap) and needs a chain of as many slabs as the fine scale (it spans t more height). Its
// inlier band grows by half the smear t tan(5 deg) of a leaning stem across the slab, its
// link distance with the slab.
SearchScale searchScale(const TreeDetectorConfig& cfg, double t, bool fine) {
  SearchScale s;
  s.thickness_m = t;
  // Every scale steps by the fine spacing: coarse slabs overlap (a point is in several), so
  // that a sparse stem gets as many chances at a circle as a dense one gets slices.
  s.spacing_m = cfg.stem_slice_spacing_m;
  s.min_slices = cfg.stem_min_slices;
  s.inlier_threshold_m = cfg.stem.inlier_threshold_m;
  s.link_distance_m = cfg.stem_link_distance_m;
  if (fine) {
    s.voxel_m = cfg.voxel_size_m;
    s.cluster_tolerance_m = cfg.slice_cluster_tolerance_m;
    s.min_points = cfg.stem.min_points;
    return s;
  }
  s.voxel_m = std::max(cfg.voxel_size_m, t / cfg.coarse_voxel_ratio);
  s.cluster_tolerance_m = std::max(cfg.slice_cluster_tolerance_m, 2.0 * s.voxel_m);
  s.min_points = cfg.coarse_min_points;
  const double smear = t * std::tan(5.0 * kPi / 180.0);
  s.inlier_threshold_m = std::hypot(cfg.stem.inlier_threshold_m, 0.5 * smear);
  s.link_distance_m = cfg.stem_link_distance_m * std::max(1.0, std::sqrt(t / cfg.stem.slice_thickness_m) / 1.5);
  return s;
}

// Whether `cluster` is a cluster detection without a stem fit whose x-y ellipse (PCA, the
// cluster's spread) holds the breast-height centre of the stem detection `stem`.
bool unfittedClusterHolds(const TreeDetection& cluster, const TreeDetection& stem) {
  if (cluster.source != DetectionSource::Cluster || stem.source != DetectionSource::Stem ||
      std::isfinite(cluster.dbh_m))
    return false;
  const Eigen::Vector2d d = stem.breast_height_xy - cluster.breast_height_xy;
  const double c = std::cos(cluster.ellipse_angle_rad), s = std::sin(cluster.ellipse_angle_rad);
  const double a = cluster.ellipse_semi_axes_m.x(), b = cluster.ellipse_semi_axes_m.y();
  if (!(a > 0 && b > 0)) return false;
  const double u = (c * d.x() + s * d.y()) / a, v = (-s * d.x() + c * d.y()) / b;
  return u * u + v * v <= 1.0;
}

// Least squares axis centre(h) = base + lean h through the chain's circle centres.
bool fitChainAxis(const Chain& ch, Eigen::Vector2d& base, Eigen::Vector2d& lean) {
  Eigen::Matrix2d a = Eigen::Matrix2d::Zero();
  Eigen::Matrix2d b = Eigen::Matrix2d::Zero();
  for (const auto& c : ch.circles) {
    const Eigen::Vector2d row(1.0, c.height);
    a += row * row.transpose();
    b.col(0) += row * c.centre.x();
    b.col(1) += row * c.centre.y();
  }
  if (std::abs(a.determinant()) < 1e-12) return false;
  const Eigen::Matrix2d sol = a.ldlt().solve(b);
  base = Eigen::Vector2d(sol(0, 0), sol(0, 1));
  lean = Eigen::Vector2d(sol(1, 0), sol(1, 1));
  return base.allFinite() && lean.allFinite();
}

// Links circles bottom-up into chains: one circle per chain and slab, gaps of one slab. A
// chain of one circle takes a circle within link distance + the height step times the
// largest lean; a longer chain predicts the centre at the new height from its own axis and
// takes the circle within link distance of the prediction (a leaning stem is followed
// without opening the door to every neighbour). Radii stay within a factor 1.67.
std::vector<Chain> linkChains(const std::vector<SliceCircle>& cands, int nslices, const SearchScale& sc,
                              double max_lean_tan) {
  std::vector<Chain> chains;
  std::vector<Eigen::Vector2d> chain_base, chain_lean;
  for (int s = 0; s < nslices; ++s) {
    std::vector<bool> taken(chains.size(), false);
    for (const auto& c : cands) {
      if (c.slice != s) continue;
      int best = -1;
      double best_d = std::numeric_limits<double>::infinity();
      for (std::size_t k = 0; k < chains.size(); ++k) {
        if (taken[k]) continue;
        const auto& last = chains[k].circles.back();
        if (last.slice < s - 2) continue;
        const double ratio = c.radius / last.radius;
        if (ratio <= 0.6 || ratio >= 1.67) continue;
        double d, tol;
        if (chains[k].circles.size() == 1) {
          d = (last.centre - c.centre).norm();
          tol = sc.link_distance_m + (c.height - last.height) * max_lean_tan;
        } else {
          d = (chain_base[k] + chain_lean[k] * c.height - c.centre).norm();
          tol = sc.link_distance_m;
        }
        if (d <= tol && d < best_d) {
          best_d = d;
          best = static_cast<int>(k);
        }
      }
      if (best >= 0) {
        const auto bk = static_cast<std::size_t>(best);
        chains[bk].circles.push_back(c);
        taken[bk] = true;
        if (!fitChainAxis(chains[bk], chain_base[bk], chain_lean[bk])) {
          chain_base[bk] = c.centre;
          chain_lean[bk].setZero();
        }
      } else {
        chains.push_back({{c}});
        chain_base.push_back(c.centre);
        chain_lean.push_back(Eigen::Vector2d::Zero());
        taken.push_back(true);
      }
    }
  }
  return chains;
}

// The stem fits' frame: x-y sheared to a vertical axis through the axis point at the
// reference height and scaled by cos(lean) along the lean direction, so that horizontal
// slices are sections perpendicular to the axis.
class StemAxisFrame {
 public:
  StemAxisFrame(const Eigen::Vector2d& base, const Eigen::Vector2d& lean, double ref_height)
      : lean_(lean), ref_h_(ref_height), ref_(base + lean * ref_height) {
    const double t = lean.norm();
    cos_ = 1.0 / std::sqrt(1.0 + t * t);
    u_ = t > 1e-12 ? Eigen::Vector2d(lean / t) : Eigen::Vector2d::UnitX();
  }
  Eigen::Vector2d toUpright(const Eigen::Vector2d& p, double h) const {
    const Eigen::Vector2d q = p - lean_ * (h - ref_h_);
    return q - (1.0 - cos_) * (q - ref_).dot(u_) * u_;
  }
  Eigen::Vector2d fromUpright(const Eigen::Vector2d& q, double h) const {
    return q + (1.0 / cos_ - 1.0) * (q - ref_).dot(u_) * u_ + lean_ * (h - ref_h_);
  }
  // The fit's centres and axis back in the cloud's frame.
  void fromUpright(StemFit& f) const {
    auto circle = [&](CircleFit& c) {
      if (std::isfinite(c.height_m)) c.centre = fromUpright(c.centre, c.height_m);
    };
    for (auto& c : f.slices) circle(c);
    circle(f.breast_height);
    circle(f.grasp_height);
    for (EllipticSection* s : {&f.breast_section, &f.grasp_section})
      if (std::isfinite(s->height_m)) s->centre = fromUpright(s->centre, s->height_m);
    if (f.axis_ok) {
      // The upright axis q(h) = b + l h maps to an affine function of h.
      const Eigen::Vector2d p0 = fromUpright(f.base_xy, 0.0), p1 = fromUpright(Eigen::Vector2d(f.base_xy + f.lean_per_m), 1.0);
      f.base_xy = p0;
      f.lean_per_m = p1 - p0;
    }
  }

 private:
  Eigen::Vector2d lean_;
  double ref_h_;
  Eigen::Vector2d ref_;
  double cos_ = 1.0;
  Eigen::Vector2d u_ = Eigen::Vector2d::UnitX();
};

double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

DetectionResult TreeDetector::detectPoints(const PointMatrix& input, const GroundGrid& ground,
                                           const std::optional<Eigen::Vector2d>& expected_xy) const {
  Stopwatch watch;
  const auto& cfg = config_;
  DetectionResult res;
  res.stats.input_points = static_cast<std::size_t>(input.rows());
  if (input.rows() == 0) {
    res.status = DetectionStatus::EmptyInput;
    return res;
  }
  require(input.allFinite(), "TreeDetector: the point cloud has non-finite coordinates");
  PointMatrix pts = input;
  if (cfg.crop_box_xy_m.size() == 4) {
    const auto& b = cfg.crop_box_xy_m;
    std::vector<Eigen::Index> rows;
    for (Eigen::Index i = 0; i < pts.rows(); ++i)
      if (pts(i, 0) >= b[0] && pts(i, 0) <= b[2] && pts(i, 1) >= b[1] && pts(i, 1) <= b[3]) rows.push_back(i);
    PointMatrix c(static_cast<Eigen::Index>(rows.size()), 3);
    for (std::size_t k = 0; k < rows.size(); ++k) c.row(static_cast<Eigen::Index>(k)) = pts.row(rows[k]);
    pts.swap(c);
  }
  res.stats.cropped_points = static_cast<std::size_t>(pts.rows());
  if (pts.rows() == 0) {
    res.status = DetectionStatus::EmptyInput;
    return res;
  }
  const std::vector<double> heights = ground.heightsAboveGround(pts);

  // Max height per 0.25 m cell, for tree heights (crowns are above the band).
  const double hcell = 0.25;
  Eigen::Vector2d hmin = pts.leftCols<2>().colwise().minCoeff().transpose();
  Eigen::Vector2d hmax = pts.leftCols<2>().colwise().maxCoeff().transpose();
  const int hnx = static_cast<int>((hmax.x() - hmin.x()) / hcell) + 1;
  const int hny = static_cast<int>((hmax.y() - hmin.y()) / hcell) + 1;
  std::vector<float> top(static_cast<std::size_t>(hnx) * static_cast<std::size_t>(hny), -1e9f);
  for (Eigen::Index i = 0; i < pts.rows(); ++i) {
    int ix = static_cast<int>((pts(i, 0) - hmin.x()) / hcell), iy = static_cast<int>((pts(i, 1) - hmin.y()) / hcell);
    auto& t = top[static_cast<std::size_t>(iy) * static_cast<std::size_t>(hnx) + static_cast<std::size_t>(ix)];
    t = std::max(t, static_cast<float>(heights[static_cast<std::size_t>(i)]));
  }
  auto treeHeight = [&](const Eigen::Vector2d& xy) {
    double best = 0.0;
    const int rc = static_cast<int>(std::ceil(cfg.height_search_radius_m / hcell));
    int cx = static_cast<int>((xy.x() - hmin.x()) / hcell), cy = static_cast<int>((xy.y() - hmin.y()) / hcell);
    for (int dy = -rc; dy <= rc; ++dy)
      for (int dx = -rc; dx <= rc; ++dx) {
        int ix = cx + dx, iy = cy + dy;
        if (ix < 0 || iy < 0 || ix >= hnx || iy >= hny) continue;
        if (std::hypot(dx * hcell, dy * hcell) > cfg.height_search_radius_m + hcell) continue;
        best = std::max(best, static_cast<double>(
                                  top[static_cast<std::size_t>(iy) * static_cast<std::size_t>(hnx) + static_cast<std::size_t>(ix)]));
      }
    return best;
  };

  // Band of interest (ground and crowns cropped), then the density cap.
  const double half_slice = 0.5 * cfg.stem.slice_thickness_m;
  double lo = cfg.min_height_above_ground_m, hi = cfg.max_height_above_ground_m;
  if (cfg.use_stem_search) {
    lo = std::min(lo, cfg.stem_min_height_m - half_slice);
    hi = std::max(hi, cfg.stem_max_height_m + half_slice);
  }
  lo = std::min(lo, std::min(cfg.stem.breast_height_m, cfg.stem.grasp_height_m) - half_slice);
  hi = std::max(hi, std::max(cfg.stem.breast_height_m, cfg.stem.grasp_height_m) + half_slice);
  std::vector<Eigen::Index> band_rows;
  for (Eigen::Index i = 0; i < pts.rows(); ++i) {
    double h = heights[static_cast<std::size_t>(i)];
    if (h >= lo && h <= hi) band_rows.push_back(i);
  }
  PointMatrix band(static_cast<Eigen::Index>(band_rows.size()), 3);
  for (std::size_t k = 0; k < band_rows.size(); ++k) band.row(static_cast<Eigen::Index>(k)) = pts.row(band_rows[k]);
  std::vector<std::size_t> keep = voxelDownsampleIndices(band, cfg.voxel_size_m);
  PointMatrix P(static_cast<Eigen::Index>(keep.size()), 3);
  std::vector<double> H(keep.size());
  for (std::size_t k = 0; k < keep.size(); ++k) {
    P.row(static_cast<Eigen::Index>(k)) = band.row(static_cast<Eigen::Index>(keep[k]));
    H[k] = heights[static_cast<std::size_t>(band_rows[keep[k]])];
  }
  res.stats.band_points = keep.size();

  std::vector<TreeDetection> found;

  // The stem fits take their points from the whole band (fit_on_all_points) or from the
  // density-capped cloud. The cap keeps the first point of each voxel: where many
  // revolutions hit the same bark, that spreads the range noise into a shell of uniform
  // thickness (the tails are kept as often as the centre), which makes the circle fits
  // noisier and biases a one-sided arc's radius low (docs/detection.md).
  const PointMatrix& FP = cfg.fit_on_all_points ? band : P;
  std::vector<double> band_heights;
  if (cfg.fit_on_all_points) {
    band_heights.resize(band_rows.size());
    for (std::size_t k = 0; k < band_rows.size(); ++k) band_heights[k] = heights[static_cast<std::size_t>(band_rows[k])];
  }
  const std::vector<double>& FH = cfg.fit_on_all_points ? band_heights : H;
  // Heights the stem fits use (axis slices, breast and grasp height).
  const double fit_lo = std::min({cfg.stem_min_height_m, cfg.stem.breast_height_m, cfg.stem.grasp_height_m}) - half_slice;
  const double fit_hi = std::max({cfg.stem_max_height_m, cfg.stem.breast_height_m, cfg.stem.grasp_height_m}) + half_slice;
  // 2D buckets of the fit points, so that gathering a stem's points costs its neighbourhood,
  // not the whole cloud (stand tiles hold millions of points and dozens of stems).
  const detail::XyBuckets buckets(FP, 0.25);
  const double bucket_m = buckets.cell_m;
  const Eigen::Vector2d& bmin = buckets.min;
  const int bnx = buckets.nx, bny = buckets.ny;
  const std::vector<std::size_t>& bucket_start = buckets.start;
  const std::vector<std::size_t>& bucket_rows = buckets.rows;  // input order within a bucket

  // Fits a stem through the points near an axis (base + lean h) and fills the diameters.
  // The points are sheared to a vertical axis through the axis point at breast height and
  // scaled by cos(lean) along the lean: a horizontal slice of a leaning stem then is its
  // section perpendicular to the axis (what a calliper measures, and the reference
  // convention of stem inventories), and a thick slice of a leaning stem stays one circle.
  // The slices are as thick as it takes to hold about fit_points_per_slice points of this
  // stem: thin on dense bark, up to max_fit_slice_thickness_m on sparse bark.
  // `points_above_top`: how many of them lie at stem_min_top_height_m or higher.
  auto fitStemNear = [&](const Eigen::Vector2d& base, const Eigen::Vector2d& lean, double radius,
                         TreeDetection& det, int* points_above_top = nullptr) {
    std::vector<std::size_t> rows;
    const double reach = radius + cfg.stem_point_margin_m;
    // Buckets the axis passes within `reach` of over the heights of the band.
    const Eigen::Vector2d a0 = base + lean * fit_lo, a1 = base + lean * fit_hi;
    const Eigen::Vector2d lo_xy = a0.cwiseMin(a1).array() - reach, hi_xy = a0.cwiseMax(a1).array() + reach;
    const int ix0 = std::max(0, static_cast<int>(std::floor((lo_xy.x() - bmin.x()) / bucket_m)));
    const int iy0 = std::max(0, static_cast<int>(std::floor((lo_xy.y() - bmin.y()) / bucket_m)));
    const int ix1 = std::min(bnx - 1, static_cast<int>(std::floor((hi_xy.x() - bmin.x()) / bucket_m)));
    const int iy1 = std::min(bny - 1, static_cast<int>(std::floor((hi_xy.y() - bmin.y()) / bucket_m)));
    for (int iy = iy0; iy <= iy1; ++iy)
      for (int ix = ix0; ix <= ix1; ++ix) {
        const std::size_t b = static_cast<std::size_t>(iy) * static_cast<std::size_t>(bnx) + static_cast<std::size_t>(ix);
        for (std::size_t k = bucket_start[b]; k < bucket_start[b + 1]; ++k) {
          const std::size_t i = bucket_rows[k];
          if (FH[i] < fit_lo || FH[i] > fit_hi) continue;
          const auto r = static_cast<Eigen::Index>(i);
          const Eigen::Vector2d axis = base + lean * FH[i];
          if ((Eigen::Vector2d(FP(r, 0), FP(r, 1)) - axis).norm() <= reach) rows.push_back(i);
        }
      }
    std::sort(rows.begin(), rows.end());  // input order: the fits do not depend on the bucket layout
    const StemAxisFrame frame(base, lean, cfg.stem.breast_height_m);
    // Heights from one ground value, the stem's at its base: the axis moves with z, and the
    // ground under each point of a stem on a slope differs across it (a leaning stem's
    // section would be sheared by lean x slope, 5 % for 15 deg on 20 %).
    const double g0 = ground.height(base.x(), base.y());
    PointMatrix sp(static_cast<Eigen::Index>(rows.size()), 3);
    std::vector<double> sh(rows.size());
    for (std::size_t k = 0; k < rows.size(); ++k) {
      const auto r = static_cast<Eigen::Index>(rows[k]);
      sh[k] = FP(r, 2) - g0;
      if (points_above_top && sh[k] >= cfg.stem_min_top_height_m) ++*points_above_top;
      const Eigen::Vector2d q = frame.toUpright(Eigen::Vector2d(FP(r, 0), FP(r, 1)), sh[k]);
      sp.row(static_cast<Eigen::Index>(k)) << q.x(), q.y(), FP(r, 2);
    }
    det.num_points = static_cast<int>(rows.size());
    // Slice thickness from this stem's own point count per metre of height.
    const double per_m = static_cast<double>(rows.size()) / std::max(1e-6, fit_hi - fit_lo);
    const double t0 = cfg.stem.slice_thickness_m;
    double t = std::clamp(cfg.fit_points_per_slice / std::max(per_m, 1e-6), t0, cfg.max_fit_slice_thickness_m);
    t = std::min(cfg.max_fit_slice_thickness_m, t0 * std::ceil(t / t0 - 1e-9));  // multiples of the fine slice
    det.fit_slice_m = t;
    StemFit fit;
    if (t > t0 + 1e-9) {
      StemFitterConfig fc = cfg.stem;
      fc.slice_thickness_m = t;
      fc.min_points = std::min(cfg.stem.min_points, cfg.coarse_min_points);
      const double grow = 0.5 * (t - t0);
      fit = StemFitter(fc).fitStem(sp, sh, cfg.stem_min_height_m + grow, cfg.stem_max_height_m - grow,
                                   std::max(cfg.stem_slice_spacing_m, t));
    } else {
      fit = fitter_.fitStem(sp, sh, cfg.stem_min_height_m, cfg.stem_max_height_m, cfg.stem_slice_spacing_m);
    }
    frame.fromUpright(fit);
    det.dbh_fit = fit.breast_height;
    det.grasp_fit = fit.grasp_height;
    det.dbh_section = fit.breast_section;
    if (fit.breast_height.ok) {
      det.dbh_m = fit.dbh_m();
      det.breast_height_xy = fit.breastHeightCentre();
    }
    if (fit.grasp_height.ok) det.grasp_diameter_m = fit.graspDiameter();
    return fit;
  };

  // ---- Stem search: circles in horizontal slices, grown vertically, at several scales ----
  if (cfg.use_stem_search && P.rows() > 0) {
    std::vector<double> thicknesses = {cfg.stem.slice_thickness_m};
    for (double t : cfg.coarse_slice_thicknesses_m) thicknesses.push_back(t);
    const double band_lo = cfg.stem_min_height_m - half_slice, band_hi = cfg.stem_max_height_m + half_slice;
    for (std::size_t level = 0; level < thicknesses.size(); ++level) {
      const SearchScale sc = searchScale(cfg, thicknesses[level], level == 0);
      // The scale's density cap and its slabs: slab k holds heights [c_k - t/2, c_k + t/2),
      // c_k = band_lo + t/2 + k * spacing.
      std::vector<std::size_t> keep_l;
      if (level == 0) {
        keep_l.resize(static_cast<std::size_t>(P.rows()));
        for (std::size_t i = 0; i < keep_l.size(); ++i) keep_l[i] = i;
      } else {
        keep_l = voxelDownsampleIndices(P, sc.voxel_m);
      }
      const int nslices = static_cast<int>(std::floor((band_hi - band_lo - sc.thickness_m) / sc.spacing_m + 1e-9)) + 1;
      if (nslices < sc.min_slices) continue;
      std::vector<std::vector<Eigen::Vector2d>> slab(static_cast<std::size_t>(nslices));
      for (std::size_t i : keep_l) {
        const double h = H[i] - band_lo;
        if (h < 0) continue;
        // Slabs k with k s <= h < k s + t (several when the slabs overlap).
        const int k1 = std::min(nslices - 1, static_cast<int>(std::floor(h / sc.spacing_m)));
        const auto r = static_cast<Eigen::Index>(i);
        for (int k = k1; k >= 0 && h - k * sc.spacing_m < sc.thickness_m; --k)
          slab[static_cast<std::size_t>(k)].emplace_back(P(r, 0), P(r, 1));
      }
      auto sliceHeight = [&](int k) { return band_lo + 0.5 * sc.thickness_m + k * sc.spacing_m; };
      StemFitterConfig search_cfg = cfg.stem;
      // Inside merged clutter the stem's share of a slice cluster may be small; the interior
      // test, the local share and the vertical chain reject spurious circles instead.
      search_cfg.min_inlier_ratio = 0.0;
      search_cfg.min_points = sc.min_points;
      search_cfg.inlier_threshold_m = sc.inlier_threshold_m;
      const StemFitter search(search_cfg);
      const double thr = sc.inlier_threshold_m;
      std::vector<SliceCircle> cands;
      for (int k = 0; k < nslices; ++k) {
        const auto& sp = slab[static_cast<std::size_t>(k)];
        const auto clusters = detail::planarClusters(sp, sc.cluster_tolerance_m, sc.min_points);
        for (const auto& cl : clusters) {
          std::vector<Eigen::Vector2d> rem;
          rem.reserve(cl.size());
          for (int idx : cl) rem.push_back(sp[static_cast<std::size_t>(idx)]);
          const std::vector<Eigen::Vector2d> all = rem;
          for (int m = 0; m < cfg.max_circles_per_cluster; ++m) {
            if (static_cast<int>(rem.size()) < sc.min_points) break;
            CircleFit f = search.fitCircle(rem);
            if (!std::isfinite(f.radius_m) || f.num_inliers < sc.min_points) break;
            // A trunk is solid: a real stem circle has (almost) no points well inside it.
            // Its score counts the inliers against the points near the circle, not against
            // the whole cluster (a stem merged with a crown or a bush is a small share of it).
            int inside = 0, near = 0;
            const double inner = f.radius_m - 2.0 * thr - 0.1 * f.radius_m;
            const double outer = f.radius_m + 2.0 * thr + std::max(0.05, 0.25 * f.radius_m);
            for (const auto& p : all) {
              const double d = (p - f.centre).norm();
              if (d < inner) ++inside;
              if (d < outer) ++near;
            }
            const bool solid = inside <= std::max(2, f.num_inliers / 10);
            const double share = static_cast<double>(f.num_inliers) / std::max(1, near);
            const double rms = std::isfinite(f.rms_residual_m) ? f.rms_residual_m : thr;
            const double score = share * std::min(1.0, f.arc_coverage / 0.5) * std::max(0.0, 1.0 - rms / thr);
            if (f.ok && solid && score >= cfg.min_slice_score) {
              cands.push_back({k, sliceHeight(k), f.centre, f.radius_m, score});
              ++res.stats.slice_circles;
            }
            std::vector<Eigen::Vector2d> next;
            for (const auto& p : rem)
              if (std::abs((p - f.centre).norm() - f.radius_m) > 2.0 * thr) next.push_back(p);
            if (next.size() == rem.size()) break;
            rem.swap(next);
          }
        }
      }
      const double max_lean_tan = std::tan(cfg.stem_max_lean_deg * kPi / 180.0);
      for (const auto& ch : linkChains(cands, nslices, sc, max_lean_tan)) {
        if (static_cast<int>(ch.circles.size()) < sc.min_slices) continue;
        // Axis by least squares: centre = base + lean * h.
        Eigen::Vector2d base, lean;
        if (!fitChainAxis(ch, base, lean)) continue;
        std::vector<double> radii;
        double score_sum = 0;
        for (const auto& c : ch.circles) {
          radii.push_back(c.radius);
          score_sum += c.score;
        }
        const double lean_deg = std::atan(lean.norm()) * 180.0 / kPi;
        if (lean_deg > cfg.stem_max_lean_deg) continue;
        TreeDetection det;
        det.source = DetectionSource::Stem;
        det.num_slices = static_cast<int>(ch.circles.size());
        det.search_slice_m = sc.thickness_m;
        det.gravity_alignment = 1.0 / std::sqrt(1.0 + lean.squaredNorm());
        const double r = median(radii);
        int above_top = 0;
        StemFit fit = fitStemNear(base, lean, r, det, &above_top);
        if (above_top < cfg.coarse_min_points) {
          ++res.stats.rejected_short_stems;
          continue;
        }
        if (fit.axis_ok && (fit.base_xy - base).norm() < 2.0 * sc.link_distance_m) {
          base = fit.base_xy;
          lean = fit.lean_per_m;
        }
        det.position = Eigen::Vector3d(base.x(), base.y(), ground.height(base.x(), base.y()));
        if (!fit.breast_height.ok) det.breast_height_xy = base + lean * cfg.stem.breast_height_m;
        det.ellipse_semi_axes_m = Eigen::Vector2d(r, r);
        det.score = std::clamp(0.5 * score_sum / static_cast<double>(ch.circles.size()) +
                                   0.5 * static_cast<double>(ch.circles.size()) / static_cast<double>(nslices),
                               0.0, 1.0);
        det.height_m = treeHeight(base);
        found.push_back(det);
        ++res.stats.stems;
      }
    }
  }

  // ---- Paper pipeline: Euclidean clusters + filters ----
  if (cfg.use_cluster_pipeline) {
    std::vector<Eigen::Index> rows;
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      double h = H[static_cast<std::size_t>(i)];
      if (h >= cfg.min_height_above_ground_m && h <= cfg.max_height_above_ground_m) rows.push_back(i);
    }
    std::vector<Eigen::Vector3f> cp(rows.size());
    for (std::size_t k = 0; k < rows.size(); ++k) cp[k] = P.row(rows[k]).transpose().cast<float>();
    auto clusters = detail::euclideanClusters(cp, cfg.cluster_tolerance_m, 1, std::numeric_limits<int>::max());
    res.stats.clusters = clusters.size();
    for (const auto& cl : clusters) {
      if (static_cast<int>(cl.size()) < cfg.min_cluster_points || static_cast<int>(cl.size()) > cfg.max_cluster_points) {
        ++res.stats.rejected_size;
        continue;
      }
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      Eigen::Vector2d mn(1e300, 1e300), mx(-1e300, -1e300);
      double hmin_c = 1e300, hmax_c = -1e300;
      for (int idx : cl) {
        auto row = rows[static_cast<std::size_t>(idx)];
        Eigen::Vector3d p = P.row(row).transpose();
        mean += p;
        mn = mn.cwiseMin(p.head<2>());
        mx = mx.cwiseMax(p.head<2>());
        double h = H[static_cast<std::size_t>(row)];
        hmin_c = std::min(hmin_c, h);
        hmax_c = std::max(hmax_c, h);
      }
      mean /= static_cast<double>(cl.size());
      if ((mx - mn).maxCoeff() > cfg.max_cluster_width_m) {
        ++res.stats.rejected_width;
        continue;
      }
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
      for (int idx : cl) {
        Eigen::Vector3d d = P.row(rows[static_cast<std::size_t>(idx)]).transpose() - mean;
        cov += d * d.transpose();
      }
      cov /= static_cast<double>(cl.size());
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
      const double alignment = std::abs(es.eigenvectors().col(2).z());  // largest eigenvalue last
      if (alignment < cfg.min_gravity_alignment) {
        ++res.stats.rejected_alignment;
        continue;
      }
      if (hmax_c - hmin_c < cfg.min_cluster_height_m) {
        ++res.stats.rejected_height;
        continue;
      }
      TreeDetection det;
      det.source = DetectionSource::Cluster;
      det.gravity_alignment = alignment;
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es2(cov.topLeftCorner<2, 2>());
      det.ellipse_semi_axes_m = Eigen::Vector2d(cfg.ellipse_sigmas * std::sqrt(std::max(0.0, es2.eigenvalues()(1))),
                                                cfg.ellipse_sigmas * std::sqrt(std::max(0.0, es2.eigenvalues()(0))));
      det.ellipse_angle_rad = std::atan2(es2.eigenvectors()(1, 1), es2.eigenvectors()(0, 1));
      Eigen::Vector2d base = mean.head<2>();  // the paper's tree location: the ellipse centre
      double r_guess = std::max(cfg.stem.min_radius_m, std::min(det.ellipse_semi_axes_m.x(), cfg.stem.max_radius_m));
      StemFit fit = fitStemNear(base, Eigen::Vector2d::Zero(), r_guess, det);
      det.num_points = static_cast<int>(cl.size());
      const bool fitted = fit.axis_ok && fit.breast_height.ok;
      if (fitted) base = fit.base_xy;
      else if (!cfg.keep_unfitted_clusters) continue;
      det.position = Eigen::Vector3d(base.x(), base.y(), ground.height(base.x(), base.y()));
      if (!fit.breast_height.ok) det.breast_height_xy = base;
      det.score = std::clamp(0.5 * alignment + 0.5 * (fitted ? fit.breast_height.score : 0.0), 0.0, 1.0);
      det.height_m = treeHeight(base);
      found.push_back(det);
    }
  }

  // ---- Merge duplicates: stems first, the finest search scale, then by score; nearly the
  // same x-y is one tree, and so is a cluster without a stem fit of its own around a stem
  // found: a trunk that touches bushes or low branches is one cluster with them, centred off
  // the trunk by up to the clutter's extent (0.6 m beside a 0.26 m trunk between two bushes),
  // so that its own fit, searched at that centre, finds nothing ----
  std::vector<std::size_t> order(found.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) {
    if (found[x].source != found[y].source) return found[x].source == DetectionSource::Stem;
    if (found[x].search_slice_m != found[y].search_slice_m) return found[x].search_slice_m < found[y].search_slice_m;
    return found[x].score > found[y].score;
  });
  std::vector<TreeDetection> kept;
  for (std::size_t i : order) {
    const auto& d = found[i];
    bool dup = false;
    for (auto& k : kept) {
      // At breast height: the base is the axis extrapolated to the ground, where two fits of one
      // leaning stem differ most.
      const bool near = (k.breast_height_xy - d.breast_height_xy).norm() < cfg.merge_distance_m;
      if (near || unfittedClusterHolds(d, k)) {
        dup = true;
        if (near && d.source == DetectionSource::Cluster && k.source == DetectionSource::Stem) {
          // The cluster confirms the stem: keep its PCA and ellipse for the record.
          k.gravity_alignment = std::max(k.gravity_alignment, d.gravity_alignment);
          k.ellipse_semi_axes_m = d.ellipse_semi_axes_m;
          k.ellipse_angle_rad = d.ellipse_angle_rad;
        }
        break;
      }
    }
    if (dup) ++res.stats.merged_duplicates;
    else kept.push_back(d);
  }
  // Where each stem ends, and whether it ends as a snag.
  if (!kept.empty()) {
    const detail::StemColumns columns(pts);
    detail::StemTopRules rules;
    rules.point_margin_m = cfg.stem_point_margin_m;
    rules.gap_m = cfg.stem_top_gap_m;
    rules.crown_reach_m = cfg.crown_reach_m;
    rules.top_window_m = cfg.snag_top_window_m;
    rules.below_canopy_m = cfg.snag_below_canopy_m;
    rules.bare_stem_m = cfg.snag_bare_stem_m;
    rules.seen_to_top_fraction = cfg.snag_seen_to_top_fraction;
    rules.low_m = cfg.stem_min_height_m;
    for (auto& d : kept) {
      const Eigen::Vector2d base = d.position.head<2>();
      const Eigen::Vector2d lean = (d.breast_height_xy - base) / cfg.stem.breast_height_m;
      const double r = std::isfinite(d.dbh_m) ? 0.5 * d.dbh_m
                                               : std::min(d.ellipse_semi_axes_m.minCoeff(), cfg.stem.max_radius_m);
      const detail::StemTop end = columns.measure(base, lean, r, d.position.z(), cfg.stem_min_top_height_m,
                                                  d.height_m, rules);
      d.stem_top_m = end.top_m;
      d.snag = end.snag;
      if (d.snag) d.height_m = end.top_m;
    }
  }
  std::sort(kept.begin(), kept.end(), [](const TreeDetection& x, const TreeDetection& y) {
    if (x.position.x() != y.position.x()) return x.position.x() < y.position.x();
    return x.position.y() < y.position.y();
  });
  res.trees = std::move(kept);
  res.status = res.trees.empty() ? DetectionStatus::NoTrees : DetectionStatus::Ok;
  if (expected_xy && !res.trees.empty()) {
    double best = 1e300;
    for (std::size_t i = 0; i < res.trees.size(); ++i) {
      double d = (res.trees[i].position.head<2>() - *expected_xy).norm();
      if (d < best) {
        best = d;
        res.target_index = static_cast<int>(i);
      }
    }
    if (best > cfg.max_target_distance_m) {
      res.target_index = -1;
      res.status = DetectionStatus::NoTargetNearExpected;
    }
  }
  res.stats.time_s = watch.elapsedSeconds();
  return res;
}

}  // namespace sylva::perception
