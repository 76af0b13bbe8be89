#include "core/planning/product_build/state_owners.h"

#include <algorithm>

namespace opportune::planning::product_build {

StateOwners::StateOwners(const mdp::Mdp& model, int threads) {
  const size_t n = model.num_states();
  const auto owners =
      static_cast<size_t>(std::max(1, std::min(threads, static_cast<int>(n / 64))));
  begin_.assign(owners + 1, 0);
  begin_.back() = static_cast<mdp::StateIndex>(n);
  const size_t transitions = model.num_transitions();
  for (size_t i = 1; i < owners; ++i) {
    // The first state whose transitions begin at or past i / owners of them, rounded
    // down to a whole word of bits.
    size_t lo = begin_[i - 1];
    size_t hi = n;
    const size_t goal = transitions * i / owners;
    while (lo < hi) {
      const size_t mid = (lo + hi) / 2;
      if (model.transition_begin(model.choice_begin(mdp::StateIndex(mid))) < goal) {
        lo = mid + 1;
      } else {
        hi = mid;
      }
    }
    begin_[i] = std::max(begin_[i - 1], static_cast<mdp::StateIndex>(lo / 64 * 64));
  }
}

}  // namespace opportune::planning::product_build
