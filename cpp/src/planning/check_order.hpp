#pragma once
// Internal: the order in which a motion's samples are collision-checked (no OMPL types, so
// tests can use it directly).
#include <algorithm>
#include <cstddef>

namespace sylva::planning::detail {

/// True iff ok(i) holds for every i in [0, n). The indices are visited coarse to fine:
/// every stride-th one first (stride-1, 2 stride-1, ...), then the other offsets, each index
/// exactly once, stopping at the first failure. A blocked motion is blocked along a stretch
/// (a trunk stays inside a 6 m footprint for metres of travel), so the coarse pass finds it
/// after about (start of the stretch) / stride checks instead of walking up to it; a free
/// motion costs the same n checks. Only the order differs from a sequential scan, so the
/// verdict does not.
template <class Pred>
bool allOfCoarseToFine(std::size_t n, std::size_t stride, Pred&& ok) {
  stride = std::max<std::size_t>(1, std::min(stride, n));
  for (std::size_t pass = 0; pass < stride; ++pass) {
    for (std::size_t i = stride - 1 - pass; i < n; i += stride) {
      if (!ok(i)) return false;
    }
  }
  return true;
}

}  // namespace sylva::planning::detail
