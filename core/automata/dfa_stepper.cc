#include "core/automata/dfa_stepper.h"

namespace opportune::automata {

const StateId* DfaStepper::Column(Label label) const {
  label &= dfa_->PropositionMask();  // other bits cannot matter; keep one column for them
  {
    absl::ReaderMutexLock lock(&mu_);
    auto it = columns_.find(label);
    if (it != columns_.end()) return it->second->data();
  }
  // Computed outside the lock; if two threads race, the first insertion wins.
  auto column = std::make_unique<const std::vector<StateId>>(dfa_->Column(label));
  absl::MutexLock lock(&mu_);
  auto [it, inserted] = columns_.try_emplace(label, std::move(column));
  return it->second->data();
}

size_t DfaStepper::cached_labels() const {
  absl::ReaderMutexLock lock(&mu_);
  return columns_.size();
}

}  // namespace opportune::automata
