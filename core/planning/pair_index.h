// Ids of (model state, automaton state) pairs while a product is explored: per
// automaton state, a directory of blocks of 1024 consecutive model states, a block
// allocated when one of its pairs is first seen. Models number nearby states together
// (a gridworld's cells row by row), so the pairs of one automaton state fill few
// blocks densely and the hot lookup is two array reads. Should blocks hold more than
// `slots_per_pair` slots per interned pair (scattered pairs), the remaining blocks go
// to a hash map instead, for good: a block is either an array or hashed, never both.
#ifndef OPPORTUNE_CORE_PLANNING_PAIR_INDEX_H_
#define OPPORTUNE_CORE_PLANNING_PAIR_INDEX_H_

#include <algorithm>
#include <cstdint>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

#include "absl/container/flat_hash_map.h"

namespace opportune::planning {

class PairIndex {
 public:
  using Id = uint32_t;
  static constexpr Id kNone = std::numeric_limits<Id>::max();

  explicit PairIndex(size_t model_states, size_t slots_per_pair = 8)
      : blocks_per_directory_((model_states + kBlock - 1) / kBlock),
        slots_per_pair_(slots_per_pair) {}

  // The id of (s, q), or `fresh` (returned with true) when the pair is new; `fresh`
  // is the number of pairs interned so far.
  std::pair<Id, bool> Intern(uint32_t s, uint32_t q, Id fresh) {
    if (q >= directory_.size()) directory_.resize(size_t{q} + 1);
    std::vector<Id*>& blocks = directory_[q];
    if (blocks.empty()) blocks.assign(blocks_per_directory_, nullptr);
    Id*& block = blocks[s / kBlock];
    if (block == nullptr) {
      if (storage_.size() * kBlock <= slots_per_pair_ * (size_t{fresh} + kBlock)) {
        storage_.emplace_back(kBlock, kNone);
        block = storage_.back().data();
      } else {
        block = &hashed_;  // this block's pairs live in the hash map from now on
      }
    }
    if (block != &hashed_) {
      Id& slot = block[s % kBlock];
      if (slot != kNone) return {slot, false};
      slot = fresh;
      return {fresh, true};
    }
    auto [it, inserted] = overflow_.try_emplace((uint64_t{s} << 32) | q, fresh);
    return {it->second, inserted};
  }

 private:
  static constexpr size_t kBlock = 1024;
  size_t blocks_per_directory_;
  size_t slots_per_pair_;
  std::vector<std::vector<Id*>> directory_;  // per automaton state
  std::vector<std::vector<Id>> storage_;     // the blocks (their data never moves)
  Id hashed_ = kNone;                        // its address marks hashed blocks
  absl::flat_hash_map<uint64_t, Id> overflow_;
};

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_PAIR_INDEX_H_
