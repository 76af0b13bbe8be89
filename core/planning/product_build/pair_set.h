// The reachable pairs of model and automaton states, as bits (a phase of
// BuildProduct, see core/planning/product.h).
#ifndef OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_PAIR_SET_H_
#define OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_PAIR_SET_H_

#include <algorithm>
#include <bit>
#include <cstdint>
#include <vector>

#include "absl/container/flat_hash_set.h"
#include "core/mdp/mdp.h"
#include "core/util/huge_page_allocator.h"
#include "core/util/prefetch.h"

namespace opportune::planning::product_build {

// The reachable pairs, as bits: per model state a word for the first 64 automaton
// states (in discovery order; specifications rarely reach more), a hash set for the
// others. Each model state has one owner (a thread of the sweep), which alone adds its
// pairs; its hashed pairs go to that owner's own hash set.
class PairSet {
 public:
  PairSet(size_t model_states, size_t owners) : low_(model_states, 0), high_(owners) {}
  static uint64_t Key(mdp::StateIndex s, uint32_t q) { return (uint64_t{s} << 32) | q; }
  static mdp::StateIndex ModelStateOf(uint64_t key) {
    return static_cast<mdp::StateIndex>(key >> 32);
  }
  static uint32_t AutomatonStateOf(uint64_t key) {
    return static_cast<uint32_t>(key & 0xFFFFFFFFu);
  }

  // Whether (s, q) is new; adds it. Only s's owner may call it.
  bool Insert(mdp::StateIndex s, uint32_t q, size_t owner) {
    if (q < 64) {
      const uint64_t bit = uint64_t{1} << q;
      if ((low_[s] & bit) != 0) return false;
      low_[s] |= bit;
      return true;
    }
    return high_[owner].insert(Key(s, q)).second;
  }
  // Adds (s, q) for the q < 64 in `mask`; returns those that are new. Only s's owner
  // may call it.
  uint64_t InsertLow(mdp::StateIndex s, uint64_t mask) {
    const uint64_t fresh = mask & ~low_[s];
    low_[s] |= fresh;
    return fresh;
  }
  // Sorts the pairs beyond the first 64 automaton states, for Rank and ForEachOf.
  void Seal() {
    sorted_high_.clear();
    for (const absl::flat_hash_set<uint64_t>& set : high_) {
      sorted_high_.insert(sorted_high_.end(), set.begin(), set.end());
    }
    std::sort(sorted_high_.begin(), sorted_high_.end());
  }
  void Prefetch(mdp::StateIndex s) const { PrefetchForRead(&low_[s]); }
  // The first 64 automaton states paired with s, as bits.
  uint64_t Low(mdp::StateIndex s) const { return low_[s]; }
  uint32_t CountOf(mdp::StateIndex s) const {
    return static_cast<uint32_t>(std::popcount(low_[s])) +
           static_cast<uint32_t>(HighEnd(s) - HighBegin(s));
  }
  // The position of (s, q) among the pairs of s, which must contain it.
  uint32_t Rank(mdp::StateIndex s, uint32_t q) const {
    if (q < 64) {
      return static_cast<uint32_t>(std::popcount(low_[s] & ((uint64_t{1} << q) - 1)));
    }
    const auto it = std::lower_bound(HighBegin(s), HighEnd(s), Key(s, q));
    return static_cast<uint32_t>(std::popcount(low_[s])) +
           static_cast<uint32_t>(it - HighBegin(s));
  }
  // Calls f(q) for the automaton states paired with s, in rank order.
  template <typename F>
  void ForEachOf(mdp::StateIndex s, F f) const {
    for (uint64_t bits = low_[s]; bits != 0; bits &= bits - 1) {
      f(static_cast<uint32_t>(std::countr_zero(bits)));
    }
    for (auto it = HighBegin(s); it != HighEnd(s); ++it) {
      f(AutomatonStateOf(*it));
    }
  }

 private:
  std::vector<uint64_t>::const_iterator HighBegin(mdp::StateIndex s) const {
    if (sorted_high_.empty()) return sorted_high_.end();
    return std::lower_bound(sorted_high_.begin(), sorted_high_.end(), Key(s, 0));
  }
  std::vector<uint64_t>::const_iterator HighEnd(mdp::StateIndex s) const {
    if (sorted_high_.empty()) return sorted_high_.end();
    return std::lower_bound(sorted_high_.begin(), sorted_high_.end(), Key(s + 1, 0));
  }

  HugeVector<uint64_t> low_;
  std::vector<absl::flat_hash_set<uint64_t>> high_;  // per owner
  std::vector<uint64_t> sorted_high_;
};

}  // namespace opportune::planning::product_build

#endif  // OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_PAIR_SET_H_
