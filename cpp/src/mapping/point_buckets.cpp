// Large aligned buffers of the elevation mapper's point storage (elevation_detail.hpp).
#include <cstdlib>
#include <new>

#include "elevation_detail.hpp"

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace sylva::mapping::detail {

namespace {
constexpr std::size_t kHugeThreshold = std::size_t{8} << 20;
constexpr std::size_t kHugePage = std::size_t{2} << 20;
}  // namespace

void* allocateBuffer(std::size_t bytes) {
  if (bytes < kHugeThreshold) return ::operator new(bytes);
  const std::size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, rounded);
  if (p == nullptr) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  madvise(p, rounded, MADV_HUGEPAGE);  // advisory: failure only costs speed
#endif
  return p;
}

void freeBuffer(void* p, std::size_t bytes) noexcept {
  if (bytes < kHugeThreshold) ::operator delete(p);
  else std::free(p);
}

}  // namespace sylva::mapping::detail
