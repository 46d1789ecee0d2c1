#pragma once
// Internal: where a detected stem ends, and whether it ends as a snag (a standing dead stem
// broken off, no crown). Inventories count snags as stems (the labelled real plots and the
// stand model's truth list them with their DBH) but not as harvest targets, and their height
// is the broken top, not the crowns of the neighbours above them.
#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "sylva/core/point_cloud.hpp"

namespace sylva::perception::detail {

struct StemTopRules {
  double point_margin_m = 0.08;  ///< returns within radius + this of the axis are the stem's own
  double gap_m = 1.0;            ///< a longer gap in the stem's own returns ends the stem
  double crown_reach_m = 1.0;    ///< radius + 2 margin .. radius + this: branches and foliage
  double top_window_m = 2.0;     ///< the top of the stem that must be bare bark for a snag
  double below_canopy_m = 2.0;   ///< a bare top this far below the highest return over it
  double bare_stem_m = 4.0;      ///< or this much more bare stem below the top window
  double voxel_m = 0.1;          ///< bark and crown returns are compared as occupied voxels of this size
  /// A snag's top window holds at least this share of the bark voxels per metre of the stem
  /// below it (bare_stem_m, down to low_m): its end is seen, not faded out of view.
  double seen_to_top_fraction = 0.5;
  double low_m = 0.4;            ///< the stem below the top window is looked at from this height up
};

struct StemTop {
  double top_m = 0.0;   ///< height of the stem's highest own return above the ground at its base
  bool snag = false;
};

/// Rows of a point matrix bucketed in x-y cells of `cell_m` from the points' minimum corner
/// (row order kept within a cell), so that gathering one stem's points costs its
/// neighbourhood, not the whole cloud.
struct XyBuckets {
  XyBuckets(const PointMatrix& points, double cell_m);
  double cell_m;
  Eigen::Vector2d min = Eigen::Vector2d::Zero();
  int nx = 1, ny = 1;
  std::vector<std::size_t> start, rows;  ///< cell b holds rows[start[b] .. start[b + 1])
};

/// The points of a tile (or local map), bucketed in x-y so that one stem's column costs its
/// neighbourhood.
class StemColumns {
 public:
  explicit StemColumns(const PointMatrix& points, double bucket_m = 0.5);
  /// The stem with axis base + lean h (h above `ground_z`, the ground at the base) and
  /// radius `radius_m`, followed up from `start_m` (a height where the stem has returns);
  /// `canopy_m`: the highest return above the ground around the stem.
  StemTop measure(const Eigen::Vector2d& base, const Eigen::Vector2d& lean, double radius_m, double ground_z,
                  double start_m, double canopy_m, const StemTopRules& rules) const;

 private:
  const PointMatrix& pts_;
  XyBuckets buckets_;
  double max_z_ = 0.0;
};

}  // namespace sylva::perception::detail
