// The planner's storage: strategies kept per region, and the huge-block cache that
// lets per-node scratch arrays be recycled instead of faulted in again.
#include <algorithm>
#include <cstdlib>
#include <random>
#include <thread>
#include <vector>

#include "core/planning/region_strategy.h"
#include "core/util/bitset.h"
#include "core/util/huge_page_allocator.h"
#include "gtest/gtest.h"

namespace opportune::planning {
namespace {

TEST(RegionStrategy, AnswersLikeAFullArrayOnRandomRegions) {
  std::mt19937_64 rng(3);
  for (int round = 0; round < 300; ++round) {
    const size_t n = std::uniform_int_distribution<size_t>(0, 700)(rng);
    const double density = std::uniform_real_distribution<double>(0, 1)(rng);
    Bitset region(n);
    std::vector<ChoiceIndex> full(n, kNoChoice);
    for (size_t s = 0; s < n; ++s) {
      if (std::bernoulli_distribution(density)(rng)) {
        region.Set(s);
        // Region states may have no choice too (targets).
        full[s] = std::bernoulli_distribution(0.1)(rng)
                      ? kNoChoice
                      : static_cast<ChoiceIndex>(rng() % 100000);
      }
    }
    const RegionStrategy strategy(region, [&](StateIndex s) { return full[s]; });
    for (size_t s = 0; s < n + 70; ++s) {  // past the end: none
      ASSERT_EQ(strategy[s], s < n ? full[s] : kNoChoice) << n << " " << s;
    }
  }
  EXPECT_EQ(RegionStrategy()[5], kNoChoice);
}

// The word-wise scans of a bit set against bit-by-bit tests, on random sets and
// random ranges (empty ones, within one word, across words, up to the end).
TEST(Bitset, RangeScansMatchBitByBit) {
  std::mt19937_64 rng(17);
  size_t visited = 0;
  for (int round = 0; round < 3000; ++round) {
    const size_t n = std::uniform_int_distribution<size_t>(0, 300)(rng);
    const double density = std::uniform_real_distribution<double>(0, 1)(rng);
    Bitset a(n);
    Bitset b(n);
    for (size_t i = 0; i < n; ++i) {
      if (std::bernoulli_distribution(density)(rng)) a.Set(i);
      if (std::bernoulli_distribution(0.5)(rng)) b.Set(i);
    }
    size_t begin = std::uniform_int_distribution<size_t>(0, n)(rng);
    size_t end = std::uniform_int_distribution<size_t>(0, n)(rng);
    if (begin > end) std::swap(begin, end);
    std::vector<size_t> expected;
    for (size_t i = begin; i < end; ++i) {
      if (a.Test(i)) expected.push_back(i);
    }
    std::vector<size_t> got;
    a.ForEachInRange(begin, end, [&](size_t i) { got.push_back(i); });
    ASSERT_EQ(got, expected) << n << " [" << begin << ", " << end << ")";
    ASSERT_EQ(a.AnyInRange(begin, end), !expected.empty());
    visited += got.size();
    expected.clear();
    got.clear();
    for (size_t i = 0; i < n; ++i) {
      if (a.Test(i) && !b.Test(i)) expected.push_back(i);
    }
    a.ForEachNotIn(b, [&](size_t i) { got.push_back(i); });
    ASSERT_EQ(got, expected) << n;
  }
  EXPECT_GT(visited, 10000u);
}

TEST(HugeBlockCache, AFreedBlockIsHandedOutAgainForTheSameSize) {
  const size_t bytes = size_t{6} << 20;
  void* a = AllocateHugeBlock(bytes);
  static_cast<char*>(a)[bytes - 1] = 1;
  FreeHugeBlock(a, bytes);
  void* b = AllocateHugeBlock(bytes);
  EXPECT_EQ(a, b);
  void* c = AllocateHugeBlock(bytes);  // the cache is empty again: a new block
  EXPECT_NE(c, b);
  FreeHugeBlock(b, bytes);
  FreeHugeBlock(c, bytes);
}

TEST(HugeBlockCache, WhenFullLetsTheOldestBlocksGoFirst) {
  // The cache filled with blocks of one size, then a block of another size is freed:
  // it is kept (a server that moves on to another model keeps what it uses now), and
  // only as many old blocks as it needs room for are let go.
  const size_t big = size_t{64} << 20;
  std::vector<void*> blocks;
  for (size_t i = 0; i < kHugeBlockCacheBytes / big + 1; ++i) {
    blocks.push_back(AllocateHugeBlock(big));
  }
  for (void* b : blocks) FreeHugeBlock(b, big);
  ASSERT_GE(CachedHugeBlockBytes(), kHugeBlockCacheBytes - big);
  const size_t other = (size_t{10} << 20) + kBlockGranule;
  void* recent = std::aligned_alloc(kBlockGranule, other);
  ASSERT_NE(recent, nullptr);
  FreeHugeBlock(recent, other);
  EXPECT_LE(CachedHugeBlockBytes(), kHugeBlockCacheBytes);
  EXPECT_GE(CachedHugeBlockBytes(), kHugeBlockCacheBytes - big);
  // Handed out from the cache (not freed and allocated again at the same address).
  const size_t kept = CachedHugeBlockBytes();
  EXPECT_EQ(AllocateHugeBlock(other), recent);
  EXPECT_EQ(CachedHugeBlockBytes(), kept - other);
  FreeHugeBlock(recent, other);
  // The two oldest big blocks went (the last big one and the other block took their
  // room); the newer ones are all handed out again.
  std::vector<void*> again;
  for (size_t i = 0; i < blocks.size(); ++i) again.push_back(AllocateHugeBlock(big));
  for (size_t i = 2; i < blocks.size(); ++i) {
    EXPECT_NE(std::find(again.begin(), again.end(), blocks[i]), again.end()) << i;
  }
  for (void* b : again) FreeHugeBlock(b, big);
}

TEST(HugeBlockCache, RecyclesArraysOfAQuarterMebibyteAndMore) {
  // Arrays of 1-4 MiB (a state array of a 10^6-state model) are allocated again for
  // every preference node and every solve: they come from the cache too, rounded up to
  // 64 KiB, while small arrays stay with plain new.
  using Alloc = HugePageAllocator<uint32_t>;
  EXPECT_EQ(Alloc::Rounded((size_t{1} << 20) + 1), (size_t{1} << 20) + kBlockGranule);
  EXPECT_EQ(Alloc::Rounded((size_t{5} << 20) + 1), size_t{6} << 20);
  // A quarter MiB, and 3.1 MiB: above one huge page but not a whole number of them
  // (aligned to 64 KiB, not 2 MiB: aligned_alloc wants the size to be a multiple of the
  // alignment, which AddressSanitizer enforces).
  for (const size_t n : {size_t{70'001}, size_t{812'345}}) {
    uint32_t* a = Alloc().allocate(n);
    a[n - 1] = 1;
    Alloc().deallocate(a, n);
    const size_t kept = CachedHugeBlockBytes();
    uint32_t* b = Alloc().allocate(n);
    EXPECT_EQ(a, b);
    EXPECT_EQ(CachedHugeBlockBytes(), kept - Alloc::Rounded(n * sizeof(uint32_t)));
    Alloc().deallocate(b, n);
  }
}

TEST(HugeBlockCache, KeepsAtMostItsBoundAndServesThreads) {
  // More than the bound freed at once: the blocks beyond it go back to the system.
  const size_t bytes = size_t{64} << 20;
  const size_t count = kHugeBlockCacheBytes / bytes + 4;
  std::vector<void*> blocks;
  for (size_t i = 0; i < count; ++i) blocks.push_back(AllocateHugeBlock(bytes));
  for (void* b : blocks) FreeHugeBlock(b, bytes);
  EXPECT_LE(CachedHugeBlockBytes(), kHugeBlockCacheBytes);
  EXPECT_GE(CachedHugeBlockBytes(), kHugeBlockCacheBytes - bytes);
  for (void*& b : blocks) b = AllocateHugeBlock(bytes);
  EXPECT_LT(CachedHugeBlockBytes(), bytes);  // every kept block of the size taken
  for (void* b : blocks) FreeHugeBlock(b, bytes);
  // Concurrent users get distinct blocks.
  std::vector<std::thread> threads;
  threads.reserve(4);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([] {
      for (int i = 0; i < 200; ++i) {
        HugeVector<uint32_t> v(size_t{2} << 20, static_cast<uint32_t>(i));
        ASSERT_EQ(v[12345], static_cast<uint32_t>(i));
        v[12345] = 7;  // another thread sharing the block would break its check
      }
    });
  }
  for (std::thread& t : threads) t.join();
}

}  // namespace
}  // namespace opportune::planning
