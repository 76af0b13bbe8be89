// A memoryless strategy defined on a region of states: one choice per region state,
// kept in region order with a rank directory over the region's bits, so it costs 4
// bytes per region state and 3 bits per state elsewhere instead of 4 bytes per state.
// A product has a strategy per preference node, most nodes' regions are a small part
// of it, and on the machines we run on, fresh memory costs as much as a search.
#ifndef OPPORTUNE_CORE_PLANNING_REGION_STRATEGY_H_
#define OPPORTUNE_CORE_PLANNING_REGION_STRATEGY_H_

#include <bit>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "core/mdp/graph_view.h"
#include "core/util/bitset.h"

namespace opportune::planning {

using mdp::ChoiceIndex;
using mdp::StateIndex;

inline constexpr ChoiceIndex kNoChoice = std::numeric_limits<ChoiceIndex>::max();

class RegionStrategy {
 public:
  RegionStrategy() = default;
  // choice_of(s) for every state s of `region` (kNoChoice allowed).
  template <typename ChoiceOf>
  RegionStrategy(const Bitset& region, ChoiceOf choice_of) {
    words_.resize(region.num_words());
    rank_.resize(region.num_words());
    uint32_t before = 0;
    for (size_t k = 0; k < words_.size(); ++k) {
      words_[k] = region.word(k);
      rank_[k] = before;
      before += static_cast<uint32_t>(std::popcount(words_[k]));
    }
    choices_.reserve(before);
    region.ForEach([&](size_t s) { choices_.push_back(choice_of(StateIndex(s))); });
  }

  // The choice at s; kNoChoice outside the region.
  ChoiceIndex operator[](size_t s) const {
    const size_t k = s / 64;
    if (k >= words_.size()) return kNoChoice;
    const uint64_t bit = uint64_t{1} << (s % 64);
    if ((words_[k] & bit) == 0) return kNoChoice;
    return choices_[rank_[k] +
                    static_cast<uint32_t>(std::popcount(words_[k] & (bit - 1)))];
  }

 private:
  std::vector<uint64_t> words_;       // the region
  std::vector<uint32_t> rank_;        // per word: region states before it
  std::vector<ChoiceIndex> choices_;  // per region state, in state order
};

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_REGION_STRATEGY_H_
