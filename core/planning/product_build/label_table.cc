#include "core/planning/product_build/label_table.h"

#include <algorithm>

#include "absl/container/flat_hash_map.h"
#include "core/util/parallel_for.h"

namespace opportune::planning::product_build {

LabelTable::LabelTable(const mdp::Mdp& model, const std::vector<int>& model_bit,
                       int threads)
    : of_state_(model.num_states()), of_successor_(model.num_transitions()) {
  absl::flat_hash_map<mdp::Label, uint32_t> ids;
  for (mdp::StateIndex s = 0; s < model.num_states(); ++s) {
    // Neighbouring states mostly share their label (a gridworld cell's battery
    // levels), which saves most of the hash lookups.
    if (s > 0 && model.label(s) == model.label(s - 1)) {
      of_state_[s] = of_state_[s - 1];
      continue;
    }
    auto [it, inserted] =
        ids.try_emplace(model.label(s), static_cast<uint32_t>(ids.size()));
    if (inserted) {
      uint64_t l = 0;
      for (size_t i = 0; i < model_bit.size(); ++i) {
        if (((model.label(s) >> model_bit[i]) & 1) != 0) l |= uint64_t{1} << i;
      }
      automaton_label_.push_back(l);
    }
    of_state_[s] = it->second;
  }
  threads = ResolveThreads(threads);
  const size_t slice = model.num_transitions() / size_t(threads) + 1;
  ParallelFor(size_t(threads), threads, [&](size_t i) {
    const size_t end = std::min(model.num_transitions(), (i + 1) * slice);
    for (size_t t = i * slice; t < end; ++t) {
      of_successor_[t] = of_state_[model.successor(t)];
    }
  });
}

}  // namespace opportune::planning::product_build
