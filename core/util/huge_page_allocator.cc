#include "core/util/huge_page_allocator.h"

#include <sanitizer/asan_interface.h>  // no-ops without AddressSanitizer
#include <sys/mman.h>

#include <cstdlib>
#include <list>
#include <map>
#include <mutex>
#include <vector>

namespace opportune {
namespace {

constexpr size_t kHugePage = size_t{2} << 20;

// Kept blocks in the order they were freed (oldest first), and by size.
struct BlockCache {
  struct Block {
    size_t bytes;
    void* data;
  };
  std::mutex mutex;
  std::list<Block> by_age;
  std::multimap<size_t, std::list<Block>::iterator> by_size;
  size_t bytes = 0;
};

BlockCache& Cache() {
  static auto* cache = new BlockCache();  // never destroyed: used until exit
  return *cache;
}

}  // namespace

void* AllocateHugeBlock(size_t bytes) {
  {
    BlockCache& cache = Cache();
    const std::lock_guard<std::mutex> lock(cache.mutex);
    const auto it = cache.by_size.find(bytes);
    if (it != cache.by_size.end()) {
      void* block = it->second->data;
      cache.by_age.erase(it->second);
      cache.by_size.erase(it);
      cache.bytes -= bytes;
      ASAN_UNPOISON_MEMORY_REGION(block, bytes);
      return block;
    }
  }
  // aligned_alloc wants a size that is a multiple of the alignment (AddressSanitizer
  // enforces it): blocks of whole huge pages are aligned to them, others to 64 KiB.
  const bool huge = bytes % kHugePage == 0;
  void* block = std::aligned_alloc(huge ? kHugePage : kBlockGranule, bytes);
  if (block == nullptr) throw std::bad_alloc();
  if (huge) madvise(block, bytes, MADV_HUGEPAGE);
  return block;
}

void FreeHugeBlock(void* block, size_t bytes) {
  std::vector<void*> evicted;
  {
    BlockCache& cache = Cache();
    const std::lock_guard<std::mutex> lock(cache.mutex);
    if (bytes <= kHugeBlockCacheBytes) {
      while (cache.bytes + bytes > kHugeBlockCacheBytes) {
        const BlockCache::Block oldest = cache.by_age.front();
        auto entry = cache.by_size.lower_bound(oldest.bytes);
        while (entry->second != cache.by_age.begin()) ++entry;
        cache.by_size.erase(entry);
        cache.by_age.pop_front();
        cache.bytes -= oldest.bytes;
        ASAN_UNPOISON_MEMORY_REGION(oldest.data, oldest.bytes);
        evicted.push_back(oldest.data);
      }
      // A kept block is off limits until handed out again: AddressSanitizer still
      // reports a use after free.
      ASAN_POISON_MEMORY_REGION(block, bytes);
      cache.by_size.emplace(bytes,
                            cache.by_age.insert(cache.by_age.end(), {bytes, block}));
      cache.bytes += bytes;
      block = nullptr;
    }
  }
  for (void* b : evicted) std::free(b);
  std::free(block);
}

size_t CachedHugeBlockBytes() {
  BlockCache& cache = Cache();
  const std::lock_guard<std::mutex> lock(cache.mutex);
  return cache.bytes;
}

}  // namespace opportune
