// Where a stem ends and whether it is a snag: see stem_top.hpp.
#include "stem_top.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_set>

namespace sylva::perception::detail {

StemColumns::StemColumns(const PointMatrix& points, double bucket_m) : pts_(points), bucket_m_(bucket_m) {
  if (pts_.rows() == 0) {
    start_.assign(2, 0);
    return;
  }
  min_ = pts_.leftCols<2>().colwise().minCoeff().transpose();
  const Eigen::Vector2d max = pts_.leftCols<2>().colwise().maxCoeff().transpose();
  max_z_ = pts_.col(2).maxCoeff();
  nx_ = static_cast<int>((max.x() - min_.x()) / bucket_m_) + 1;
  ny_ = static_cast<int>((max.y() - min_.y()) / bucket_m_) + 1;
  const std::size_t nb = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);
  std::vector<std::size_t> cell(static_cast<std::size_t>(pts_.rows()));
  start_.assign(nb + 1, 0);
  for (Eigen::Index i = 0; i < pts_.rows(); ++i) {
    const auto ix = static_cast<std::size_t>((pts_(i, 0) - min_.x()) / bucket_m_);
    const auto iy = static_cast<std::size_t>((pts_(i, 1) - min_.y()) / bucket_m_);
    cell[static_cast<std::size_t>(i)] = iy * static_cast<std::size_t>(nx_) + ix;
    ++start_[cell[static_cast<std::size_t>(i)] + 1];
  }
  for (std::size_t b = 0; b < nb; ++b) start_[b + 1] += start_[b];
  rows_.resize(cell.size());
  std::vector<std::size_t> fill(start_.begin(), start_.end() - 1);
  for (std::size_t i = 0; i < cell.size(); ++i) rows_[fill[cell[i]]++] = i;
}

StemTop StemColumns::measure(const Eigen::Vector2d& base, const Eigen::Vector2d& lean, double radius_m,
                             double ground_z, double start_m, double canopy_m, const StemTopRules& rules) const {
  StemTop out;
  out.top_m = start_m;
  if (pts_.rows() == 0) return out;
  const double own = radius_m + rules.point_margin_m;
  const double crown_in = radius_m + 2.0 * rules.point_margin_m, crown_out = radius_m + rules.crown_reach_m;
  // Buckets the axis passes within crown_out of, from the ground to the highest point.
  const double h_max = std::max(0.0, max_z_ - ground_z);
  const Eigen::Vector2d a1 = base + lean * h_max;
  const Eigen::Vector2d lo = base.cwiseMin(a1).array() - crown_out, hi = base.cwiseMax(a1).array() + crown_out;
  const int ix0 = std::max(0, static_cast<int>(std::floor((lo.x() - min_.x()) / bucket_m_)));
  const int iy0 = std::max(0, static_cast<int>(std::floor((lo.y() - min_.y()) / bucket_m_)));
  const int ix1 = std::min(nx_ - 1, static_cast<int>(std::floor((hi.x() - min_.x()) / bucket_m_)));
  const int iy1 = std::min(ny_ - 1, static_cast<int>(std::floor((hi.y() - min_.y()) / bucket_m_)));
  struct Return {
    double h;  // above the base's ground
    Eigen::Vector3d p;
  };
  std::vector<Return> bark_pts, crown;
  for (int iy = iy0; iy <= iy1; ++iy)
    for (int ix = ix0; ix <= ix1; ++ix) {
      const std::size_t b = static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(ix);
      for (std::size_t k = start_[b]; k < start_[b + 1]; ++k) {
        const auto r = static_cast<Eigen::Index>(rows_[k]);
        const double h = pts_(r, 2) - ground_z;
        if (h < start_m - rules.bare_stem_m - rules.top_window_m) continue;
        const double d = (Eigen::Vector2d(pts_(r, 0), pts_(r, 1)) - (base + lean * h)).norm();
        if (d <= own) bark_pts.push_back({h, pts_.row(r).transpose()});
        else if (d > crown_in && d <= crown_out) crown.push_back({h, pts_.row(r).transpose()});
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
  auto count = [&](const std::vector<Return>& v, double a, double b) {
    std::unordered_set<std::int64_t> cells;
    for (const auto& q : v) {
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
  const auto top_bark = count(bark_pts, t - w, t + 0.5 * rules.gap_m);
  const auto top_crown = count(crown, t - w, t + 0.5 * rules.gap_m);
  const bool bare_top = top_bark > 0 && 2 * top_crown < top_bark;
  const bool below_canopy = canopy_m - t >= rules.below_canopy_m;
  const auto low_bark = count(bark_pts, t - w - rules.bare_stem_m, t - w);
  const auto low_crown = count(crown, t - w - rules.bare_stem_m, t - w);
  const bool bare_below = low_bark > 0 && 2 * low_crown < low_bark;
  out.snag = bare_top && (below_canopy || bare_below);
  return out;
}

}  // namespace sylva::perception::detail
