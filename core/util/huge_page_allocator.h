// An allocator for large arrays that asks the kernel for transparent huge pages
// (madvise MADV_HUGEPAGE; a no-op where THP is off). First-touching memory costs
// about 3.5 s per GB on the virtual machines we run on, 1.7 s with 2 MiB pages, and
// the model and product arrays are written once right after allocation, so halving
// the page faults speeds up building large products. Small arrays use plain new.
#ifndef OPPORTUNE_CORE_UTIL_HUGE_PAGE_ALLOCATOR_H_
#define OPPORTUNE_CORE_UTIL_HUGE_PAGE_ALLOCATOR_H_

#include <sys/mman.h>

#include <cstddef>
#include <cstdlib>
#include <new>
#include <vector>

namespace opportune {

template <typename T>
struct HugePageAllocator {
  using value_type = T;
  static constexpr size_t kHugePage = size_t{2} << 20;
  // Below this, ordinary pages: rounding up to 2 MiB would cost more than 6%.
  static constexpr size_t kThreshold = size_t{32} << 20;

  HugePageAllocator() = default;
  template <typename U>
  explicit HugePageAllocator(const HugePageAllocator<U>& /*other*/) {}

  T* allocate(size_t n) {
    const size_t bytes = n * sizeof(T);
    if (bytes < kThreshold) return static_cast<T*>(::operator new(bytes));
    const size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
    void* p = std::aligned_alloc(kHugePage, rounded);
    if (p == nullptr) throw std::bad_alloc();
    madvise(p, rounded, MADV_HUGEPAGE);
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t n) {
    if (n * sizeof(T) < kThreshold) {
      ::operator delete(p);
    } else {
      std::free(p);
    }
  }
  template <typename U>
  bool operator==(const HugePageAllocator<U>& /*other*/) const {
    return true;
  }
};

template <typename T>
using HugeVector = std::vector<T, HugePageAllocator<T>>;

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_HUGE_PAGE_ALLOCATOR_H_
