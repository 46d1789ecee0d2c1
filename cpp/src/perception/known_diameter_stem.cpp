// Known-diameter stem axis: centre vote, then a robust leaning-axis fit (known_diameter_stem.hpp).
// Hand-written: PCL's SACMODEL_CIRCLE2D / CYLINDER estimate the radius too, which is what
// fails on one-sided sparse arcs; a fixed-radius circle Hough is a few lines.
#include "sylva/perception/known_diameter_stem.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "sylva/core/error.hpp"
#include "sylva/perception/ground_grid.hpp"

namespace sylva::perception {

void KnownDiameterStemConfig::validate() const {
  require(std::isfinite(min_height_m) && std::isfinite(max_height_m) && max_height_m > min_height_m,
          "KnownDiameterStemConfig.max_height_m must be > min_height_m (both finite)");
  require(search_radius_m > 0 && std::isfinite(search_radius_m), "KnownDiameterStemConfig.search_radius_m must be > 0");
  require(hough_cell_m > 0 && hough_cell_m <= search_radius_m,
          "KnownDiameterStemConfig.hough_cell_m must be in (0, search_radius_m]");
  require(inlier_threshold_m > 0 && std::isfinite(inlier_threshold_m),
          "KnownDiameterStemConfig.inlier_threshold_m must be > 0");
  require(lean_prior_sd_per_m > 0 && std::isfinite(lean_prior_sd_per_m),
          "KnownDiameterStemConfig.lean_prior_sd_per_m must be > 0");
  require(max_lean_per_m > 0, "KnownDiameterStemConfig.max_lean_per_m must be > 0");
  require(min_inliers >= 3, "KnownDiameterStemConfig.min_inliers must be >= 3");
  require(min_arc_coverage >= 0 && min_arc_coverage <= 1, "KnownDiameterStemConfig.min_arc_coverage must be in [0, 1]");
  require(ground_cell_m > 0 && std::isfinite(ground_cell_m), "KnownDiameterStemConfig.ground_cell_m must be > 0");
  require(max_shadowed_share >= 0 && std::isfinite(max_shadowed_share),
          "KnownDiameterStemConfig.max_shadowed_share must be >= 0");
  require(max_candidates >= 1, "KnownDiameterStemConfig.max_candidates must be >= 1");
  require(max_offset_m > 0 && std::isfinite(max_offset_m), "KnownDiameterStemConfig.max_offset_m must be > 0");
  require(position_prior_sd_m > 0 && std::isfinite(position_prior_sd_m),
          "KnownDiameterStemConfig.position_prior_sd_m must be > 0");
}

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kArcBins = 36;

struct BandPoint {
  Eigen::Vector2d xy;
  double h;  // above ground
};

// How far a stem leaning up to max_lean_per_m moves its axis from the seed's x-y between the
// seed's height and height h: the search disc grows by it, so a leaning stem seeded at its
// base (or at breast height) has all of its band in it.
double leanReach(const KnownDiameterStemConfig& c, double seed_height_m, double h) {
  return c.max_lean_per_m * std::abs(h - seed_height_m);
}

// A centre the vote supports: the 3 x 3 window sum of its cell.
struct Peak {
  Eigen::Vector2d xy;
  int votes;
};

// Votes every point onto the centres a circle of radius r through it could have, on the
// half facing away from the viewpoint (the seen surface is the near side), on a square grid
// reaching `reach` from the seed. Returns the local maxima of the 3 x 3 window sums, at least
// a radius apart (greedy, most votes first), with at least `min_votes`, at most
// `max_candidates` of them.
std::vector<Peak> voteCentres(const std::vector<BandPoint>& band, const Eigen::Vector2d& seed, double reach,
                              const Eigen::Vector2d& viewpoint, double r, const KnownDiameterStemConfig& c,
                              int min_votes) {
  const int n = static_cast<int>(std::ceil(2.0 * reach / c.hough_cell_m)) + 1;
  const Eigen::Vector2d lo = seed - Eigen::Vector2d::Constant(reach);
  const auto at = [n](int i, int j) { return static_cast<std::size_t>(j) * static_cast<std::size_t>(n) + static_cast<std::size_t>(i); };
  std::vector<int> votes(at(0, n), 0);
  std::vector<int> last(votes.size(), -1);  // one vote per point and cell
  // The circle's directions, once for every point (half a cell apart on the circle).
  const int samples = std::max(24, static_cast<int>(std::ceil(2.0 * kPi * r / (0.5 * c.hough_cell_m))));
  std::vector<Eigen::Vector2d> dirs(static_cast<std::size_t>(samples));
  for (int s = 0; s < samples; ++s) {
    const double a = 2.0 * kPi * s / samples;
    dirs[static_cast<std::size_t>(s)] = Eigen::Vector2d(std::cos(a), std::sin(a));
  }
  for (int k = 0; k < static_cast<int>(band.size()); ++k) {
    const Eigen::Vector2d& p = band[static_cast<std::size_t>(k)].xy;
    const Eigen::Vector2d away = (p - viewpoint).normalized();
    for (const Eigen::Vector2d& dir : dirs) {
      if (dir.dot(away) <= 0.0) continue;
      const Eigen::Vector2d cell = (p + r * dir - lo) / c.hough_cell_m;
      const int i = static_cast<int>(std::lround(cell.x())), j = static_cast<int>(std::lround(cell.y()));
      if (i < 0 || j < 0 || i >= n || j >= n) continue;
      const std::size_t idx = at(i, j);
      if (last[idx] == k) continue;
      last[idx] = k;
      ++votes[idx];
    }
  }
  std::vector<Peak> cells;
  for (int j = 1; j + 1 < n; ++j) {
    for (int i = 1; i + 1 < n; ++i) {
      int sum = 0;
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di) sum += votes[at(i + di, j + dj)];
      if (sum >= min_votes) cells.push_back({lo + c.hough_cell_m * Eigen::Vector2d(i, j), sum});
    }
  }
  std::stable_sort(cells.begin(), cells.end(), [](const Peak& a, const Peak& b) { return a.votes > b.votes; });
  std::vector<Peak> peaks;
  for (const Peak& cell : cells) {
    if (static_cast<int>(peaks.size()) >= c.max_candidates) break;
    bool apart = true;
    for (const Peak& q : peaks) apart = apart && (q.xy - cell.xy).norm() >= r;
    if (apart) peaks.push_back(cell);
  }
  return peaks;
}

// A return the cross-section (centre c, radius r) would have hidden from the viewpoint: its
// ray passes more than the inlier band inside the circle's rim and it lies in the near half
// of the ray's chord through the circle, more than the band beyond where the ray enters it.
// The far half is left out: a map stitched from several viewpoints (a mobile or multi-scan
// TLS cloud) holds a stem's far side there. Returns true with the ray's distance from the
// centre minus r (< 0) and the unit normal from the ray towards the centre.
bool shadowed(const Eigen::Vector2d& p, const Eigen::Vector2d& centre, const Eigen::Vector2d& viewpoint, double r,
              double band, double& gap, Eigen::Vector2d& normal) {
  const Eigen::Vector2d ray = p - viewpoint;
  const double range = ray.norm();
  if (range < 1e-9) return false;
  const Eigen::Vector2d u = ray / range;
  const Eigen::Vector2d rel = centre - viewpoint;
  const double along = rel.dot(u);
  const Eigen::Vector2d perp = rel - along * u;  // from the ray to the centre
  const double off = perp.norm();
  if (off >= r - band) return false;
  const double entry = along - std::sqrt(r * r - off * off);
  if (range <= entry + band || range >= along) return false;
  gap = off - r;
  normal = off > 1e-9 ? Eigen::Vector2d(perp / off) : Eigen::Vector2d(-u.y(), u.x());
  return true;
}

// Iteratively reweighted Gauss-Newton (Tukey biweight, cut at 3 inlier thresholds) on the
// axis centre at ground and its lean, radius fixed; a ridge prior keeps the lean small
// when the band is short or sparse. Free space is a constraint too: a return the current
// cross-section would hide from the viewpoint adds the residual of its ray's distance to the
// axis (it must pass outside the circle), so a surface touching the stem (a bush, a
// neighbour) cannot pull the circle over returns it would have occluded.
void fitAxis(const std::vector<BandPoint>& band, const Eigen::Vector2d& viewpoint, double r,
             const KnownDiameterStemConfig& c, KnownDiameterStemFit& f) {
  const double cut = 3.0 * c.inlier_threshold_m;
  const double prior = std::pow(c.inlier_threshold_m / c.lean_prior_sd_per_m, 2);
  for (int iter = 0; iter < 40; ++iter) {
    Eigen::Matrix4d a = Eigen::Matrix4d::Zero();
    Eigen::Vector4d g = Eigen::Vector4d::Zero();
    const auto add = [&](const Eigen::Vector2d& grad, double h, double res, double w) {
      Eigen::Vector4d j;
      j << grad.x(), grad.y(), grad.x() * h, grad.y() * h;
      a += w * j * j.transpose();
      g += w * j * res;
    };
    for (const BandPoint& p : band) {
      const Eigen::Vector2d centre = f.centreAt(p.h);
      double gap = 0.0;
      Eigen::Vector2d normal;
      if (shadowed(p.xy, centre, viewpoint, r, c.inlier_threshold_m, gap, normal)) {
        add(normal, p.h, gap, 1.0);
        continue;
      }
      const Eigen::Vector2d d = p.xy - centre;
      const double dist = d.norm();
      if (dist < 1e-9) continue;
      const double res = dist - r;
      if (std::abs(res) >= cut) continue;
      const double w = std::pow(1.0 - (res / cut) * (res / cut), 2);
      add(-d / dist, p.h, res, w);
    }
    a(2, 2) += prior;
    a(3, 3) += prior;
    g(2) += prior * f.lean_per_m.x();
    g(3) += prior * f.lean_per_m.y();
    const Eigen::Vector4d step = a.ldlt().solve(-g);
    if (!step.allFinite()) return;
    f.base_xy += step.head<2>();
    f.lean_per_m += step.tail<2>();
    if (step.norm() < 1e-7) break;
  }
}

// Fits an axis from the vote's centre `start` and scores it (inliers, arc, residual, shadowed
// returns); `why` says what rules it out ("" when it passes every test).
KnownDiameterStemFit fitCandidate(const std::vector<BandPoint>& band, const GroundGrid& ground,
                                  const Eigen::Vector2d& start, const Eigen::Vector2d& seed_xy, double seed_height_m,
                                  const Eigen::Vector2d& viewpoint_xy, double diameter_m,
                                  const KnownDiameterStemConfig& config) {
  const double r = 0.5 * diameter_m;
  KnownDiameterStemFit f;
  f.band_points = static_cast<int>(band.size());
  // The vote pools the band's heights, so it is the centre at about mid-band; it seeds the
  // base with no lean, and the fit moves it to height 0 and finds the lean.
  f.base_xy = start;
  fitAxis(band, viewpoint_xy, r, config, f);
  f.ground_z_m = ground.height(f.base_xy.x(), f.base_xy.y());

  std::array<bool, kArcBins> covered{};
  double sq = 0.0;
  for (const BandPoint& p : band) {
    const Eigen::Vector2d centre = f.centreAt(p.h);
    double gap = 0.0;
    Eigen::Vector2d normal;
    if (shadowed(p.xy, centre, viewpoint_xy, r, config.inlier_threshold_m, gap, normal)) {
      ++f.shadowed_points;
      continue;
    }
    const Eigen::Vector2d d = p.xy - centre;
    const double res = d.norm() - r;
    if (std::abs(res) >= config.inlier_threshold_m) continue;
    ++f.inliers;
    sq += res * res;
    const double a = std::atan2(d.y(), d.x()) + kPi;
    covered[static_cast<std::size_t>(std::min(kArcBins - 1, static_cast<int>(a / (2.0 * kPi) * kArcBins)))] = true;
  }
  f.arc_coverage = static_cast<double>(std::count(covered.begin(), covered.end(), true)) / kArcBins;
  if (f.inliers > 0) f.rms_residual_m = std::sqrt(sq / f.inliers);

  // The seed is the axis at its own height (the stand detection's positions: at the ground);
  // compared at another height a leaning stem's axis lies the lean times the difference off.
  const double offset = (f.centreAt(seed_height_m) - seed_xy).norm();
  const double mid_h = 0.5 * (config.min_height_m + config.max_height_m);
  if (f.inliers < config.min_inliers) {
    f.why = "no stem of diameter " + std::to_string(diameter_m) + " m: " + std::to_string(f.inliers) + " inliers of " +
            std::to_string(f.band_points) + " points";
  } else if (f.arc_coverage < config.min_arc_coverage) {
    f.why = "the inliers cover " + std::to_string(f.arc_coverage) + " of the circle (< " +
            std::to_string(config.min_arc_coverage) + ")";
  } else if (f.shadowed_points > config.max_shadowed_share * f.inliers) {
    f.why = std::to_string(f.shadowed_points) + " returns lie behind the fitted cross-section, seen through it (" +
            std::to_string(f.inliers) + " inliers): not a stem surface";
  } else if (f.lean_per_m.norm() > config.max_lean_per_m) {
    f.why = "fitted lean " + std::to_string(f.lean_per_m.norm()) + " m/m is not a stem";
  } else if ((f.centreAt(mid_h) - seed_xy).norm() >
             config.search_radius_m + leanReach(config, seed_height_m, mid_h) + config.inlier_threshold_m) {
    f.why = "the fitted axis left the search disc at mid-band";
  } else if (offset > config.max_offset_m) {
    f.why = "the fitted axis is " + std::to_string(offset) + " m from the expected stem at the seed's height (> " +
            "max_offset_m " + std::to_string(config.max_offset_m) + " m): another stem's surface";
  } else {
    f.ok = true;
  }
  return f;
}

// Every supported centre of a circle of diameter `diameter_m` is fitted and tested; among
// those that pass, the map position weighs in: each scores its inliers times a Gaussian of its
// distance to the seed (at the seed's height). A stem touching a bigger one gets fewer votes
// than a circle of its radius laid against the bigger one's near surface, but that circle lies
// a radius or more away from the map position; candidates within about a standard deviation
// compete on their support. Not ok, with the reason, when none passes.
KnownDiameterStemFit chooseAxis(const std::vector<BandPoint>& band, const GroundGrid& ground,
                                const Eigen::Vector2d& seed_xy, double seed_height_m, const Eigen::Vector2d& viewpoint_xy,
                                double diameter_m, const KnownDiameterStemConfig& config) {
  const double reach = config.search_radius_m + std::max(leanReach(config, seed_height_m, config.min_height_m),
                                                         leanReach(config, seed_height_m, config.max_height_m));
  const std::vector<Peak> peaks =
      voteCentres(band, seed_xy, reach, viewpoint_xy, 0.5 * diameter_m, config, config.min_inliers / 2);
  if (peaks.empty()) {
    KnownDiameterStemFit f;
    f.band_points = static_cast<int>(band.size());
    f.why = "no centre of a " + std::to_string(diameter_m) + " m circle has the votes of " +
            std::to_string(config.min_inliers / 2) + " points (" + std::to_string(f.band_points) + " points in the band)";
    return f;
  }
  KnownDiameterStemFit best;
  bool have = false;
  double best_score = -1.0;
  const double var = config.position_prior_sd_m * config.position_prior_sd_m;
  KnownDiameterStemFit first_rejected;
  for (const Peak& peak : peaks) {
    KnownDiameterStemFit c =
        fitCandidate(band, ground, peak.xy, seed_xy, seed_height_m, viewpoint_xy, diameter_m, config);
    if (!c.ok) {
      if (first_rejected.why.empty()) first_rejected = c;
      continue;
    }
    const double d2 = (c.centreAt(seed_height_m) - seed_xy).squaredNorm();
    const double score = c.inliers * std::exp(-0.5 * d2 / var);
    if (score > best_score) best_score = score, best = c, have = true;
  }
  if (have) {
    best.candidates = static_cast<int>(peaks.size());
    return best;
  }
  first_rejected.candidates = static_cast<int>(peaks.size());
  first_rejected.why = "none of " + std::to_string(peaks.size()) + " supported centres is a stem; the best voted: " +
                       first_rejected.why;
  return first_rejected;
}

}  // namespace

KnownDiameterStemFit fitStemWithKnownDiameter(const PointMatrix& points, const Eigen::Vector2d& seed_xy,
                                              double seed_height_m, const Eigen::Vector2d& viewpoint_xy,
                                              double diameter_m, const KnownDiameterStemConfig& config) {
  config.validate();
  require(std::isfinite(diameter_m) && diameter_m > 0, "fitStemWithKnownDiameter: diameter_m must be finite and > 0");
  require(seed_xy.allFinite(), "fitStemWithKnownDiameter: seed_xy must be finite");
  require(std::isfinite(seed_height_m), "fitStemWithKnownDiameter: seed_height_m must be finite");
  require(viewpoint_xy.allFinite(), "fitStemWithKnownDiameter: viewpoint_xy must be finite");
  require(points.allFinite(), "fitStemWithKnownDiameter: points must be finite");
  const double r = 0.5 * diameter_m;
  KnownDiameterStemFit f;

  // The ground of the patch around the stem (a few cells beyond the search disc).
  const double ground_reach = config.search_radius_m + r + 2.0 * config.ground_cell_m +
                              std::max(leanReach(config, seed_height_m, config.min_height_m),
                                       leanReach(config, seed_height_m, config.max_height_m));
  const double band_reach = config.search_radius_m + r + config.inlier_threshold_m;
  std::vector<Eigen::Index> near;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if ((points.row(i).head<2>().transpose() - seed_xy).norm() <= ground_reach) near.push_back(i);
  }
  if (near.empty()) {
    f.why = "no points within " + std::to_string(ground_reach) + " m of the expected stem";
    return f;
  }
  PointMatrix patch(static_cast<Eigen::Index>(near.size()), 3);
  for (std::size_t k = 0; k < near.size(); ++k) patch.row(static_cast<Eigen::Index>(k)) = points.row(near[k]);
  const GroundGrid ground = GroundGrid::build(patch, config.ground_cell_m);
  const std::vector<double> heights = ground.heightsAboveGround(patch);

  std::vector<BandPoint> band;
  for (Eigen::Index i = 0; i < patch.rows(); ++i) {
    const double h = heights[static_cast<std::size_t>(i)];
    const Eigen::Vector2d xy = patch.row(i).head<2>().transpose();
    if (h >= config.min_height_m && h <= config.max_height_m &&
        (xy - seed_xy).norm() <= band_reach + leanReach(config, seed_height_m, h)) {
      band.push_back({xy, h});
    }
  }
  f.band_points = static_cast<int>(band.size());
  if (f.band_points < config.min_inliers) {
    f.why = "too few points at stem height near the expected stem (" + std::to_string(f.band_points) + ")";
    return f;
  }

  return chooseAxis(band, ground, seed_xy, seed_height_m, viewpoint_xy, diameter_m, config);
}

}  // namespace sylva::perception
