// Stem fitting: RANSAC circle + Gauss-Newton refinement + quality (docs/perception.md).
#include "sylva/perception/stem_fitter.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "pcl_ops.hpp"

namespace sylva::perception {

void StemFitterConfig::validate() const {
  require(slice_thickness_m > 0 && std::isfinite(slice_thickness_m), "StemFitterConfig.slice_thickness_m must be > 0");
  require(inlier_threshold_m > 0 && std::isfinite(inlier_threshold_m),
          "StemFitterConfig.inlier_threshold_m must be > 0");
  require(min_radius_m > 0, "StemFitterConfig.min_radius_m must be > 0");
  require(max_radius_m > min_radius_m, "StemFitterConfig.max_radius_m must be > min_radius_m");
  require(max_iterations > 0, "StemFitterConfig.max_iterations must be > 0");
  require(ransac_max_points >= 3, "StemFitterConfig.ransac_max_points must be >= 3");
  require(min_points >= 3, "StemFitterConfig.min_points must be >= 3");
  require(breast_height_m > 0, "StemFitterConfig.breast_height_m must be > 0");
  require(grasp_height_m > 0, "StemFitterConfig.grasp_height_m must be > 0");
  require(arc_bins >= 4, "StemFitterConfig.arc_bins must be >= 4");
  require(min_arc_coverage >= 0 && min_arc_coverage <= 1, "StemFitterConfig.min_arc_coverage must be in [0, 1]");
  require(min_inlier_ratio >= 0 && min_inlier_ratio <= 1, "StemFitterConfig.min_inlier_ratio must be in [0, 1]");
  require(std::isfinite(section_min_height_m) && std::isfinite(section_max_height_m) &&
              section_max_height_m > section_min_height_m,
          "StemFitterConfig.section_max_height_m must be > section_min_height_m");
  require(ellipticity_prior_sd > 0 && std::isfinite(ellipticity_prior_sd),
          "StemFitterConfig.ellipticity_prior_sd must be > 0");
  require(max_ellipticity > 0 && max_ellipticity < 1, "StemFitterConfig.max_ellipticity must be in (0, 1)");
  require(section_max_points >= 3, "StemFitterConfig.section_max_points must be >= 3");
}

StemFitter::StemFitter(const StemFitterConfig& config) : config_(config) { config_.validate(); }

namespace {

constexpr double kPi = 3.14159265358979323846;

// Gauss-Newton on sum_i (|p_i - c| - r)^2: the geometric circle fit. RANSAC's 3-point
// model is as noisy as its three samples; refining on all inliers removes most of that.
void refineCircle(const std::vector<Eigen::Vector2d>& pts, Eigen::Vector2d& c, double& r) {
  for (int iter = 0; iter < 20; ++iter) {
    Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
    Eigen::Vector3d jtr = Eigen::Vector3d::Zero();
    for (const auto& p : pts) {
      Eigen::Vector2d d = p - c;
      double dist = d.norm();
      if (dist < 1e-9) continue;
      Eigen::Vector3d j(-d.x() / dist, -d.y() / dist, -1.0);
      double res = dist - r;
      jtj += j * j.transpose();
      jtr += j * res;
    }
    Eigen::Vector3d step = jtj.ldlt().solve(-jtr);
    if (!step.allFinite()) return;
    c += step.head<2>();
    r += step.z();
    if (step.norm() < 1e-7) break;
  }
}

// Fraction of the circle the inliers cover: angular bins holding an inlier. The bins are no
// finer than the inliers can fill (one bin per inlier, at most `max_bins`, at least 8): with
// a fixed 36 bins, a sparse cloud's 8 inliers could never cover more than 0.22 of any
// circle, a full ring included, and the coverage test would be a point-count test.
double arcCoverage(const std::vector<double>& angles, int max_bins) {
  const int nb = std::clamp(static_cast<int>(angles.size()), std::min(8, max_bins), max_bins);
  std::vector<char> bins(static_cast<std::size_t>(nb), 0);
  for (double a : angles) {  // a in [-pi, pi]
    const auto b = static_cast<std::size_t>((a + kPi) / (2.0 * kPi) * nb);
    bins[std::min(b, bins.size() - 1)] = 1;
  }
  return static_cast<double>(std::count(bins.begin(), bins.end(), 1)) / static_cast<double>(nb);
}

}  // namespace

CircleFit StemFitter::fitCircle(const std::vector<Eigen::Vector2d>& xy) const {
  CircleFit fit;
  fit.num_points = static_cast<int>(xy.size());
  if (fit.num_points < config_.min_points) return fit;
  const double thr = config_.inlier_threshold_m;
  detail::RansacCircleResult rc;
  const auto cap = static_cast<std::size_t>(config_.ransac_max_points);
  if (xy.size() > cap) {
    std::vector<Eigen::Vector2d> sub;
    sub.reserve(cap);
    for (std::size_t k = 0; k < cap; ++k) sub.push_back(xy[k * xy.size() / cap]);
    rc = detail::ransacCircle2d(sub, thr, config_.min_radius_m, config_.max_radius_m, config_.max_iterations);
  } else {
    rc = detail::ransacCircle2d(xy, thr, config_.min_radius_m, config_.max_radius_m, config_.max_iterations);
  }
  if (!rc.ok) return fit;
  Eigen::Vector2d c = rc.centre;
  double r = rc.radius_m;
  std::vector<Eigen::Vector2d> inl;
  auto collect = [&]() {
    inl.clear();
    for (const auto& p : xy) {
      if (std::abs((p - c).norm() - r) <= thr) inl.push_back(p);
    }
  };
  collect();
  if (config_.refine && inl.size() >= 3) {
    Eigen::Vector2d c0 = c;
    double r0 = r;
    refineCircle(inl, c, r);
    // Short, noisy arcs can run away in radius: keep RANSAC's model when refinement leaves the limits.
    if (!(r >= config_.min_radius_m && r <= config_.max_radius_m) || !c.allFinite()) {
      c = c0;
      r = r0;
    }
    collect();
  }
  fit.centre = c;
  fit.radius_m = r;
  fit.diameter_m = 2.0 * r;
  fit.num_inliers = static_cast<int>(inl.size());
  fit.inlier_ratio = static_cast<double>(inl.size()) / static_cast<double>(xy.size());
  std::vector<double> angles;
  angles.reserve(inl.size());
  double ss = 0.0;
  for (const auto& p : inl) {
    Eigen::Vector2d d = p - c;
    angles.push_back(std::atan2(d.y(), d.x()));
    double e = d.norm() - r;
    ss += e * e;
  }
  fit.arc_coverage = arcCoverage(angles, config_.arc_bins);
  fit.rms_residual_m = inl.empty() ? std::numeric_limits<double>::quiet_NaN() : std::sqrt(ss / static_cast<double>(inl.size()));
  fit.score = fit.inlier_ratio * std::min(1.0, fit.arc_coverage / 0.5) *
              std::max(0.0, 1.0 - (std::isfinite(fit.rms_residual_m) ? fit.rms_residual_m : thr) / thr);
  fit.ok = fit.num_inliers >= config_.min_points && fit.arc_coverage >= config_.min_arc_coverage &&
           fit.inlier_ratio >= config_.min_inlier_ratio;
  return fit;
}

CircleFit StemFitter::fitCircle(const Eigen::Ref<const Eigen::MatrixXd>& xy) const {
  require(xy.cols() >= 2, "StemFitter.fitCircle: points need at least 2 columns (x, y), got " +
                              std::to_string(xy.cols()));
  std::vector<Eigen::Vector2d> pts;
  pts.reserve(static_cast<std::size_t>(xy.rows()));
  for (Eigen::Index i = 0; i < xy.rows(); ++i) {
    Eigen::Vector2d p(xy(i, 0), xy(i, 1));
    require(p.allFinite(), "StemFitter.fitCircle: point " + std::to_string(i) + " is not finite");
    pts.push_back(p);
  }
  return fitCircle(pts);
}

CircleFit StemFitter::fitSlice(const PointMatrix& points, const std::vector<double>& heights, double h) const {
  require(heights.size() == static_cast<std::size_t>(points.rows()),
          "StemFitter.fitSlice: heights has " + std::to_string(heights.size()) + " values for " +
              std::to_string(points.rows()) + " points");
  const double half = 0.5 * config_.slice_thickness_m;
  std::vector<Eigen::Vector2d> pts;
  for (std::size_t i = 0; i < heights.size(); ++i) {
    if (heights[i] >= h - half && heights[i] < h + half) {
      auto row = static_cast<Eigen::Index>(i);
      pts.emplace_back(points(row, 0), points(row, 1));
    }
  }
  CircleFit f = fitCircle(pts);
  f.height_m = h;
  return f;
}

StemFit StemFitter::fitStem(const PointMatrix& points, const std::vector<double>& heights, double min_height_m,
                            double max_height_m, double slice_spacing_m) const {
  require(heights.size() == static_cast<std::size_t>(points.rows()),
          "StemFitter.fitStem: heights has " + std::to_string(heights.size()) + " values for " +
              std::to_string(points.rows()) + " points");
  require(slice_spacing_m > 0, "StemFitter.fitStem: slice_spacing_m must be > 0");
  require(max_height_m >= min_height_m, "StemFitter.fitStem: max_height_m must be >= min_height_m");
  StemFit out;
  const int n = static_cast<int>(std::floor((max_height_m - min_height_m) / slice_spacing_m + 1e-9)) + 1;
  for (int k = 0; k < n; ++k) out.slices.push_back(fitSlice(points, heights, min_height_m + k * slice_spacing_m));
  out.breast_height = fitSlice(points, heights, config_.breast_height_m);
  out.grasp_height = fitSlice(points, heights, config_.grasp_height_m);
  // Axis: weighted least squares of centre = base + lean * h over the ok fits.
  std::vector<const CircleFit*> good;
  for (const auto& s : out.slices) if (s.ok) good.push_back(&s);
  if (out.breast_height.ok) good.push_back(&out.breast_height);
  if (good.size() >= 2) {
    Eigen::Matrix2d a = Eigen::Matrix2d::Zero();
    Eigen::Matrix<double, 2, 2> b = Eigen::Matrix2d::Zero();  // columns: x, y
    for (const auto* f : good) {
      double w = std::max(1e-3, f->score);
      Eigen::Vector2d row(1.0, f->height_m);
      a += w * row * row.transpose();
      b.col(0) += w * row * f->centre.x();
      b.col(1) += w * row * f->centre.y();
    }
    if (std::abs(a.determinant()) > 1e-9) {
      Eigen::Matrix2d sol = a.ldlt().solve(b);
      out.base_xy = Eigen::Vector2d(sol(0, 0), sol(0, 1));
      out.lean_per_m = Eigen::Vector2d(sol(1, 0), sol(1, 1));
      out.axis_ok = out.base_xy.allFinite() && out.lean_per_m.allFinite();
    }
  } else if (good.size() == 1) {
    out.base_xy = good.front()->centre;
    out.axis_ok = true;
  }
  if (config_.elliptic_section && out.breast_height.ok) fitSections(points, heights, out);
  return out;
}

// Joint Gauss-Newton over contiguous slices k (centre c_k, mean radius r_k) with one shared
// shape (alpha, beta): residual |p - c_k| - r_k (1 + alpha cos 2 psi + beta sin 2 psi),
// psi = atan2(p - c_k), plus the ridge prior lambda (alpha^2 + beta^2). Inliers are
// re-selected every iteration (2 x the band for the first iterations: the circle start can
// be off by the shape's amplitude, ~r e).
void StemFitter::fitSections(const PointMatrix& points, const std::vector<double>& heights, StemFit& out) const {
  const double t = config_.slice_thickness_m;
  const double bh = config_.breast_height_m;
  const double lo = std::min(config_.section_min_height_m, bh), hi = std::max(config_.section_max_height_m, bh);
  const int k_lo = static_cast<int>(std::ceil((lo - bh) / t - 1e-9));
  const int k_hi = static_cast<int>(std::floor((hi - bh) / t + 1e-9));
  const int K = k_hi - k_lo + 1;
  std::vector<std::vector<Eigen::Vector2d>> sl(static_cast<std::size_t>(K));
  for (std::size_t i = 0; i < heights.size(); ++i) {
    const int k = static_cast<int>(std::floor((heights[i] - bh) / t + 0.5));  // slice [h_k - t/2, h_k + t/2)
    if (k < k_lo || k > k_hi) continue;
    const auto row = static_cast<Eigen::Index>(i);
    sl[static_cast<std::size_t>(k - k_lo)].emplace_back(points(row, 0), points(row, 1));
  }
  // Dense raw slices (handheld maps, tens of thousands of points): an even stride through
  // at most section_max_points per slice; beyond that the noise average gains little.
  const auto cap = static_cast<std::size_t>(config_.section_max_points);
  for (auto& v : sl) {
    if (v.size() <= cap) continue;
    std::vector<Eigen::Vector2d> sub;
    sub.reserve(cap);
    for (std::size_t j = 0; j < cap; ++j) sub.push_back(v[j * v.size() / cap]);
    v.swap(sub);
  }
  const double r0 = out.breast_height.radius_m;
  std::vector<Eigen::Vector2d> c(static_cast<std::size_t>(K));
  std::vector<double> r(static_cast<std::size_t>(K), r0);
  for (int k = 0; k < K; ++k) {
    const double h = bh + (k + k_lo) * t;
    c[static_cast<std::size_t>(k)] = out.axis_ok ? Eigen::Vector2d(out.base_xy + out.lean_per_m * h) : out.breast_height.centre;
  }
  const int kb = -k_lo;  // breast-height slice
  const double thr = config_.inlier_threshold_m;
  const double lambda = std::pow(thr / config_.ellipticity_prior_sd, 2);
  const int n = 3 * K + 2, ia = 3 * K, ib = 3 * K + 1;
  double alpha = 0.0, beta = 0.0;
  std::vector<int> inliers(static_cast<std::size_t>(K), 0);
  double ss = 0.0;
  int total = 0;
  constexpr int kWideIterations = 5, kMaxIterations = 30;
  for (int it = 0; it < kMaxIterations; ++it) {
    const double band = it < kWideIterations ? 2.0 * thr : thr;
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
    ss = 0.0;
    total = 0;
    for (int k = 0; k < K; ++k) {
      const auto ku = static_cast<std::size_t>(k);
      const int i0 = 3 * k;
      const double rk = r[ku];
      int cnt = 0;
      for (const auto& p : sl[ku]) {
        const Eigen::Vector2d d = p - c[ku];
        const double d2 = d.squaredNorm();
        if (d2 < 1e-18) continue;
        const double dist = std::sqrt(d2);
        // cos 2 psi, sin 2 psi of psi = atan2(d) without trigonometry (this loop is the cost).
        const double c2 = (d.x() * d.x() - d.y() * d.y()) / d2, s2 = 2.0 * d.x() * d.y() / d2;
        const double f = 1.0 + alpha * c2 + beta * s2;
        const double res = dist - rk * f;
        if (std::abs(res) > band) continue;
        const double q = rk * (-2.0 * alpha * s2 + 2.0 * beta * c2);  // d model / d psi
        const int idx[5] = {i0, i0 + 1, i0 + 2, ia, ib};
        const double j[5] = {-d.x() / dist - q * d.y() / d2, -d.y() / dist + q * d.x() / d2, -f, -rk * c2, -rk * s2};
        for (int a = 0; a < 5; ++a) {
          g(idx[a]) += j[a] * res;
          for (int b = 0; b < 5; ++b) A(idx[a], idx[b]) += j[a] * j[b];
        }
        ss += res * res;
        ++cnt;
      }
      inliers[ku] = cnt;
      total += cnt;
      if (cnt < config_.min_points) {  // too few points: the slice is left out (its parameters frozen)
        A.block(i0, 0, 3, n).setZero();
        A.block(0, i0, n, 3).setZero();
        A.block<3, 3>(i0, i0).setIdentity();
        g.segment<3>(i0).setZero();
      }
    }
    if (inliers[static_cast<std::size_t>(kb)] < config_.min_points) return;
    A(ia, ia) += lambda;
    A(ib, ib) += lambda;
    g(ia) += lambda * alpha;
    g(ib) += lambda * beta;
    const Eigen::VectorXd step = A.ldlt().solve(-g);
    if (!step.allFinite()) return;
    for (int k = 0; k < K; ++k) {
      const auto ku = static_cast<std::size_t>(k);
      c[ku] += step.segment<2>(3 * k);
      r[ku] += step(3 * k + 2);
    }
    alpha += step(ia);
    beta += step(ib);
    if (it >= kWideIterations && step.norm() < 1e-7) break;
  }
  const double e = std::hypot(alpha, beta);
  int used = 0;
  for (int k = 0; k < K; ++k) used += inliers[static_cast<std::size_t>(k)] >= config_.min_points ? 1 : 0;
  auto section = [&](int k) {
    EllipticSection s;
    const auto ku = static_cast<std::size_t>(k);
    s.centre = c[ku];
    s.mean_diameter_m = 2.0 * r[ku];
    s.height_m = bh + (k + k_lo) * t;
    s.ellipticity = e;
    s.major_azimuth_rad = 0.5 * std::atan2(beta, alpha);
    s.num_slices = used;
    s.rms_residual_m = total > 0 ? std::sqrt(ss / total) : std::numeric_limits<double>::quiet_NaN();
    // The acceptance of a circle, on the final model: inliers, their share of the slice and
    // their arc coverage. A section that ran away from a poor start (a short arc's small
    // circle grown to a large one through a few points) fails the share and the coverage.
    std::vector<double> angles;
    int inl = 0;
    for (const auto& p : sl[ku]) {
      const Eigen::Vector2d d = p - c[ku];
      const double d2 = d.squaredNorm();
      if (d2 < 1e-18) continue;
      const double c2 = (d.x() * d.x() - d.y() * d.y()) / d2, s2 = 2.0 * d.x() * d.y() / d2;
      if (std::abs(std::sqrt(d2) - r[ku] * (1.0 + alpha * c2 + beta * s2)) > thr) continue;
      ++inl;
      angles.push_back(std::atan2(d.y(), d.x()));
    }
    s.num_inliers = inl;
    const double share = sl[ku].empty() ? 0.0 : static_cast<double>(inl) / static_cast<double>(sl[ku].size());
    const double arc = arcCoverage(angles, config_.arc_bins);
    s.ok = s.centre.allFinite() && std::isfinite(r[ku]) && r[ku] >= config_.min_radius_m && r[ku] <= config_.max_radius_m &&
           e <= config_.max_ellipticity && inl >= config_.min_points && share >= config_.min_inlier_ratio &&
           arc >= config_.min_arc_coverage;
    return s;
  };
  out.breast_section = section(kb);
  // The grasp height is on the lattice when (breast - grasp) is a multiple of the thickness.
  const double kg = (config_.grasp_height_m - bh) / t;
  const int kgi = static_cast<int>(std::lround(kg));
  if (std::abs(kg - kgi) < 1e-6 && kgi >= k_lo && kgi <= k_hi && out.grasp_height.ok) out.grasp_section = section(kgi - k_lo);
}

}  // namespace sylva::perception
