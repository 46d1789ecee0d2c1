#pragma once
// Internal pieces of ElevationMapper shared by its translation units (not installed).
#include <cstddef>
#include <cstdint>
#include <vector>

namespace sylva::mapping::detail {

/// A point stored compactly: x, y relative to the map's min corner, z relative to a
/// reference height. 12 bytes, so 100 M points take 1.2 GB (doubles would take 2.4 GB).
struct CompactPoint {
  float x;
  float y;
  float z;
};

/// Points grouped by cell: cell c holds points[start[c] .. start[c] + count[c]).
/// count[c] <= start[c+1] - start[c] (downsampling shrinks a cell in place).
struct CellBuckets {
  std::vector<CompactPoint> points;
  std::vector<std::uint64_t> start;  ///< cells + 1 entries
  std::vector<std::uint32_t> count;  ///< cells entries
};

/// Marks (removed[i] = 1) the statistical outliers of PCL's StatisticalOutlierRemoval among
/// the first count[c] points of every cell. Implemented in elevation_mapper_pcl.cpp, the one
/// file that includes PCL.
void pclStatisticalOutliers(const CellBuckets& buckets, int mean_k, double stddev_mul,
                            std::vector<std::uint8_t>& removed);

}  // namespace sylva::mapping::detail
