#pragma once
// Internal pieces of ElevationMapper shared by its translation units (not installed).
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace sylva::mapping::detail {

/// Large buffers (>= 8 MB) are 2 MB aligned and, on Linux, advised as transparent huge pages:
/// page faults on fresh memory are a large share of a pass over 100 M points otherwise
/// (512 times fewer faults). Smaller ones come from operator new.
void* allocateBuffer(std::size_t bytes);
void freeBuffer(void* p, std::size_t bytes) noexcept;

/// Allocator that default-initialises (no zero fill): resizing the big point buffers then
/// costs no memset pass over gigabytes that are written right after.
template <class T>
struct DefaultInitAllocator {
  using value_type = T;
  DefaultInitAllocator() noexcept = default;
  template <class U>
  DefaultInitAllocator(const DefaultInitAllocator<U>&) noexcept {}  // NOLINT(google-explicit-constructor)
  T* allocate(std::size_t n) { return static_cast<T*>(allocateBuffer(n * sizeof(T))); }
  void deallocate(T* p, std::size_t n) noexcept { freeBuffer(p, n * sizeof(T)); }
  template <class U>
  bool operator==(const DefaultInitAllocator<U>&) const noexcept { return true; }
  template <class U>
  bool operator!=(const DefaultInitAllocator<U>&) const noexcept { return false; }
  template <class U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible<U>::value) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};
template <class T>
using PodVector = std::vector<T, DefaultInitAllocator<T>>;

/// A point stored compactly: x, y relative to the map's min corner, z relative to a
/// reference height. 12 bytes, so 100 M points take 1.2 GB (doubles would take 2.4 GB).
struct CompactPoint {
  float x;
  float y;
  float z;
};

/// Points grouped by cell: cell c holds points[start[c] .. start[c] + count[c]). Cells are
/// laid out tile by tile (not in id order); downsampling shrinks count[c] in place.
struct CellBuckets {
  PodVector<CompactPoint> points;
  std::vector<std::uint64_t> start;  ///< cells + 1 entries (the last is the total)
  std::vector<std::uint32_t> count;  ///< cells entries
};

/// Marks (removed[i] = 1) the statistical outliers of PCL's StatisticalOutlierRemoval among
/// the first count[c] points of every cell. Implemented in elevation_mapper_pcl.cpp, the one
/// file that includes PCL.
void pclStatisticalOutliers(const CellBuckets& buckets, int mean_k, double stddev_mul,
                            std::vector<std::uint8_t>& removed);

/// A circle fitted to the horizontal positions of bark returns.
struct CircleFit {
  bool ok = false;
  double cx = 0.0, cy = 0.0, r = 0.0;
  std::size_t inliers = 0;
  double rms_m = 0.0;          ///< RMS of the inliers' distance to the circle
  double arc_coverage_rad = 0.0;  ///< angular extent seen (occupied 1/16 sectors)
  std::vector<std::uint32_t> inlier_index;  ///< into the input
};

/// RANSAC circle fit (PCL SampleConsensusModelCircle2D + RandomSampleConsensus, PCL's fixed
/// seed, so the result is reproducible) followed by PCL's Levenberg-Marquardt refinement on
/// the inliers. `xy` holds 2 floats a point. ok = false when no circle with a radius in
/// [r_min, r_max] has at least min_inliers inliers. Implemented in elevation_stems_pcl.cpp.
CircleFit fitCircle2d(const std::vector<float>& xy, double tolerance_m, double r_min, double r_max,
                      std::size_t min_inliers, int max_iterations);

}  // namespace sylva::mapping::detail
