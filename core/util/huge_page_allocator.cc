#include "core/util/huge_page_allocator.h"

#include <sanitizer/asan_interface.h>  // no-ops without AddressSanitizer
#include <sys/mman.h>

#include <cstdlib>
#include <map>
#include <mutex>

namespace opportune {
namespace {

constexpr size_t kHugePage = size_t{2} << 20;

struct BlockCache {
  std::mutex mutex;
  std::multimap<size_t, void*> blocks;  // by size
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
    const auto it = cache.blocks.find(bytes);
    if (it != cache.blocks.end()) {
      void* block = it->second;
      cache.blocks.erase(it);
      cache.bytes -= bytes;
      ASAN_UNPOISON_MEMORY_REGION(block, bytes);
      return block;
    }
  }
  void* block = std::aligned_alloc(kHugePage, bytes);
  if (block == nullptr) throw std::bad_alloc();
  madvise(block, bytes, MADV_HUGEPAGE);
  return block;
}

void FreeHugeBlock(void* block, size_t bytes) {
  {
    BlockCache& cache = Cache();
    const std::lock_guard<std::mutex> lock(cache.mutex);
    if (cache.bytes + bytes <= kHugeBlockCacheBytes) {
      // A kept block is off limits until handed out again: AddressSanitizer still
      // reports a use after free.
      ASAN_POISON_MEMORY_REGION(block, bytes);
      cache.blocks.emplace(bytes, block);
      cache.bytes += bytes;
      return;
    }
  }
  std::free(block);
}

size_t CachedHugeBlockBytes() {
  BlockCache& cache = Cache();
  const std::lock_guard<std::mutex> lock(cache.mutex);
  return cache.bytes;
}

}  // namespace opportune
