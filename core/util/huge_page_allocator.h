// An allocator for large arrays that asks the kernel for transparent huge pages
// (madvise MADV_HUGEPAGE; a no-op where THP is off). First-touching memory costs
// about 3.5 s per GB on the virtual machines we run on with 4 KiB pages, and 0.2-1.4 s
// with 2 MiB pages; the planner allocates and fills arrays per state and per choice
// for every preference node (strategies, queues, bit sets), so page faults weigh as
// much as the searches themselves unless those arrays use huge pages too. Small
// arrays use plain new.
#ifndef OPPORTUNE_CORE_UTIL_HUGE_PAGE_ALLOCATOR_H_
#define OPPORTUNE_CORE_UTIL_HUGE_PAGE_ALLOCATOR_H_

#include <cstddef>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace opportune {

// Blocks of `bytes` (a multiple of kBlockGranule; those of whole 2 MiB pages aligned
// to 2 MiB, with huge pages asked for). Freed blocks are kept, up to kHugeBlockCacheBytes
// in all, and handed out again for the same size: the planner frees and allocates the
// same per-state arrays for every preference node and every solve, and a kept block costs
// no page faults and no zeroing by the kernel (about a quarter of a large solve's time
// otherwise). When the cache is full, the blocks kept longest are let go first, so a
// server that moves on to models of other sizes keeps the sizes it uses now.
// Thread-safe.
inline constexpr size_t kHugeBlockCacheBytes = size_t{512} << 20;
inline constexpr size_t kBlockGranule = size_t{64} << 10;
void* AllocateHugeBlock(size_t bytes);
void FreeHugeBlock(void* block, size_t bytes);
// The bytes kept for reuse now.
size_t CachedHugeBlockBytes();

template <typename T>
struct HugePageAllocator {
  using value_type = T;
  static constexpr size_t kHugePage = size_t{2} << 20;
  // From this size on, arrays come from the block cache. Below 4 MiB a block is
  // rounded up to 64 KiB (at most a quarter more), from 4 MiB on to whole huge pages (at
  // most a third more). Smaller arrays use plain new: glibc hands out memory above
  // its mmap threshold (128 KiB at first) as fresh pages and gives them back when
  // freed, so a 1-4 MiB array per state, allocated again for every node and every
  // solve, was page-faulted in every time (a fifth of a 10^6-state product).
  static constexpr size_t kThreshold = size_t{256} << 10;

  HugePageAllocator() = default;
  template <typename U>
  explicit HugePageAllocator(const HugePageAllocator<U>& /*other*/) {}

  static size_t Rounded(size_t bytes) {
    const size_t unit = bytes < 2 * kHugePage ? kBlockGranule : kHugePage;
    return (bytes + unit - 1) / unit * unit;
  }
  T* allocate(size_t n) {
    const size_t bytes = n * sizeof(T);
    if (bytes < kThreshold) return static_cast<T*>(::operator new(bytes));
    return static_cast<T*>(AllocateHugeBlock(Rounded(bytes)));
  }
  void deallocate(T* p, size_t n) {
    const size_t bytes = n * sizeof(T);
    if (bytes < kThreshold) {
      ::operator delete(p);
    } else {
      FreeHugeBlock(p, Rounded(bytes));
    }
  }
  template <typename U>
  bool operator==(const HugePageAllocator<U>& /*other*/) const {
    return true;
  }
};

template <typename T>
using HugeVector = std::vector<T, HugePageAllocator<T>>;

// The same allocator, but resize(n) leaves trivial elements uninitialized: for arrays
// whose size is known before they are written, and which are then written exactly
// once, possibly by several threads, each its own range (first-touch memory is the
// cost of a large array on our virtual machines; zeroing it first would pay it on one
// thread and then write it twice).
template <typename T>
struct UninitializedHugePageAllocator : HugePageAllocator<T> {
  template <typename U>
  struct rebind {
    using other = UninitializedHugePageAllocator<U>;
  };
  UninitializedHugePageAllocator() = default;
  template <typename U>
  explicit UninitializedHugePageAllocator(const UninitializedHugePageAllocator<U>& other)
      : HugePageAllocator<T>(other) {}
  template <typename U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
    ::new (static_cast<void*>(p)) U;
  }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};

template <typename T>
using WriteOnceVector = std::vector<T, UninitializedHugePageAllocator<T>>;

// n uninitialized elements of a trivial type, from HugePageAllocator: scratch space
// that is written before it is read (a large block is recycled, not zeroed again).
template <typename T>
class ScratchArray {
 public:
  explicit ScratchArray(size_t n) : n_(n), data_(HugePageAllocator<T>().allocate(n)) {}
  ~ScratchArray() { HugePageAllocator<T>().deallocate(data_, n_); }
  ScratchArray(const ScratchArray&) = delete;
  ScratchArray& operator=(const ScratchArray&) = delete;
  T* data() { return data_; }
  T& operator[](size_t i) { return data_[i]; }

 private:
  size_t n_;
  T* data_;
};

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_HUGE_PAGE_ALLOCATOR_H_
