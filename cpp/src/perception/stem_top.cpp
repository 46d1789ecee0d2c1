// Where a stem ends and whether it is a snag: see stem_top.hpp.
#include "stem_top.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <unordered_set>

namespace sylva::perception::detail {

XyBuckets::XyBuckets(const PointMatrix& points, double cell) : cell_m(cell), start(2, 0) {
  if (points.rows() == 0) return;
  min = points.leftCols<2>().colwise().minCoeff().transpose();
  const Eigen::Vector2d max = points.leftCols<2>().colwise().maxCoeff().transpose();
  nx = static_cast<int>((max.x() - min.x()) / cell_m) + 1;
  ny = static_cast<int>((max.y() - min.y()) / cell_m) + 1;
  const std::size_t nb = static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny);
  std::vector<std::size_t> cell_of(static_cast<std::size_t>(points.rows()));
  start.assign(nb + 1, 0);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const auto ix = static_cast<std::size_t>((points(i, 0) - min.x()) / cell_m);
    const auto iy = static_cast<std::size_t>((points(i, 1) - min.y()) / cell_m);
    cell_of[static_cast<std::size_t>(i)] = iy * static_cast<std::size_t>(nx) + ix;
    ++start[cell_of[static_cast<std::size_t>(i)] + 1];
  }
  for (std::size_t b = 0; b < nb; ++b) start[b + 1] += start[b];
  rows.resize(cell_of.size());
  std::vector<std::size_t> fill(start.begin(), start.end() - 1);
  for (std::size_t i = 0; i < cell_of.size(); ++i) rows[fill[cell_of[i]]++] = i;
}

StemColumns::StemColumns(const PointMatrix& points, double bucket_m) : pts_(points), buckets_(points, bucket_m) {
  if (pts_.rows() > 0) max_z_ = pts_.col(2).maxCoeff();
}

StemTop StemColumns::measure(const Eigen::Vector2d& base, const Eigen::Vector2d& lean, double radius_m,
                             double ground_z, double start_m, double canopy_m, const StemTopRules& rules) const {
  StemTop out;
  out.top_m = start_m;
  if (pts_.rows() == 0) return out;
  const Eigen::Vector2d& bmin = buckets_.min;
  const int bnx = buckets_.nx, bny = buckets_.ny;
  const double bucket_m = buckets_.cell_m;
  const double own = radius_m + rules.point_margin_m;
  const double crown_in = radius_m + 2.0 * rules.point_margin_m, crown_out = radius_m + rules.crown_reach_m;
  // Buckets the axis passes within crown_out of, from the ground to the highest point.
  const double h_max = std::max(0.0, max_z_ - ground_z);
  const Eigen::Vector2d a1 = base + lean * h_max;
  const Eigen::Vector2d lo = base.cwiseMin(a1).array() - crown_out, hi = base.cwiseMax(a1).array() + crown_out;
  const int ix0 = std::max(0, static_cast<int>(std::floor((lo.x() - bmin.x()) / bucket_m)));
  const int iy0 = std::max(0, static_cast<int>(std::floor((lo.y() - bmin.y()) / bucket_m)));
  const int ix1 = std::min(bnx - 1, static_cast<int>(std::floor((hi.x() - bmin.x()) / bucket_m)));
  const int iy1 = std::min(bny - 1, static_cast<int>(std::floor((hi.y() - bmin.y()) / bucket_m)));
  struct Return {
    double h;  // above the base's ground
    Eigen::Vector3d p;
  };
  std::vector<Return> bark_pts, crown, inner;  // inner: between the bark and the crown annulus
  for (int iy = iy0; iy <= iy1; ++iy)
    for (int ix = ix0; ix <= ix1; ++ix) {
      const std::size_t b = static_cast<std::size_t>(iy) * static_cast<std::size_t>(bnx) + static_cast<std::size_t>(ix);
      for (std::size_t k = buckets_.start[b]; k < buckets_.start[b + 1]; ++k) {
        const auto r = static_cast<Eigen::Index>(buckets_.rows[k]);
        const double h = pts_(r, 2) - ground_z;
        if (h < start_m - rules.bare_stem_m - rules.top_window_m) continue;
        const double d = (Eigen::Vector2d(pts_(r, 0), pts_(r, 1)) - (base + lean * h)).norm();
        if (d <= own) bark_pts.push_back({h, pts_.row(r).transpose()});
        else if (d > crown_in && d <= crown_out) crown.push_back({h, pts_.row(r).transpose()});
        else if (d <= crown_in) inner.push_back({h, pts_.row(r).transpose()});
      }
    }
  std::vector<double> bark(bark_pts.size());
  for (std::size_t i = 0; i < bark.size(); ++i) bark[i] = bark_pts[i].h;
  std::sort(bark.begin(), bark.end());
  // Up from start_m along the stem's own returns while no gap is longer than gap_m.
  for (double h : bark) {
    if (h <= out.top_m) continue;
    if (h - out.top_m > rules.gap_m) break;
    out.top_m = h;
  }
  // Returns are compared as occupied voxels, not counts: bark is a surface and a crown a
  // volume, so their counts scale differently with the sampling density.
  auto count = [&](std::initializer_list<const std::vector<Return>*> sets, double a, double b) {
    std::unordered_set<std::int64_t> cells;
    for (const auto* v : sets)
      for (const auto& q : *v) {
        if (q.h <= a || q.h > b) continue;
        const auto c = (q.p / rules.voxel_m).array().floor().cast<std::int64_t>();
        cells.insert((c.x() * 73856093LL) ^ (c.y() * 19349663LL) ^ (c.z() * 83492791LL));
      }
    return static_cast<std::ptrdiff_t>(cells.size());
  };
  // A snag's top is bare bark: at most half as many returns of branches and foliage around
  // its last metres as on its surface. A live stem that disappears from view ends in its
  // crown (branches around the axis), or is the narrow tip of the tree, the highest return
  // there; a tip with few branches is still a tree when the stem below it has a crown.
  const double t = out.top_m, w = rules.top_window_m;
  const auto top_bark = count({&bark_pts}, t - w, t + 0.5 * rules.gap_m);
  const auto top_crown = count({&crown}, t - w, t + 0.5 * rules.gap_m);
  const bool bare_top = top_bark > 0 && 2 * top_crown < top_bark;
  const bool below_canopy = canopy_m - t >= rules.below_canopy_m;
  // The stem below the window from low_m up: lower down the annulus holds the ground, litter
  // and stumps around the base, no crown.
  const double low_lo = std::max(rules.low_m, t - w - rules.bare_stem_m), low_len = t - w - low_lo;
  const auto low_bark = count({&bark_pts}, low_lo, t - w);
  const auto low_crown = count({&crown}, low_lo, t - w);
  const bool bare_below = low_bark > 0 && 2 * low_crown < low_bark;
  // No returns over the top is evidence of no crown only where the scan sees the top. A stem
  // that fades out of view (above the scanner's vertical field of view, behind other stems
  // and crowns) thins out toward its last returns, and its crown above is not sampled either;
  // a broken stem seen to its end is covered up there about as densely as below. So the top
  // window must hold at least seen_to_top_fraction of the bark voxels per metre of the stem
  // below it, and the space over the top (from half a gap above it, top_window_m high,
  // within crown reach of the axis) at most half as many returns as the top's bark: a crown
  // starting over the last bark is the tree's own. A top too close to the ground for a
  // quarter window of stem below it to compare with gets no mark.
  bool seen_to_top = false;
  if (low_len >= 0.25 * w) {
    const double top_density = static_cast<double>(count({&bark_pts}, t - w, t)) / w;
    const double low_density = static_cast<double>(low_bark) / low_len;
    seen_to_top = low_density > 0 && top_density >= rules.seen_to_top_fraction * low_density;
  }
  const double over_lo = t + 0.5 * rules.gap_m;
  const bool clear_above = 2 * count({&bark_pts, &inner, &crown}, over_lo, over_lo + w) < top_bark;
  out.snag = bare_top && seen_to_top && clear_above && (below_canopy || bare_below);
  return out;
}

}  // namespace sylva::perception::detail
