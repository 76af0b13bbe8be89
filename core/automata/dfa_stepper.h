// O(1) stepping of a shared Dfa on concrete labels.
//
// The first lookup of a label computes its column (the successor of every state, one
// pass over the cubes) and memoizes it; every later step on that label is an array
// index. A labeled MDP carries few distinct labels, so the columns stay few.
// Thread-safe: many threads may step through one DfaStepper.
#ifndef OPPORTUNE_CORE_AUTOMATA_DFA_STEPPER_H_
#define OPPORTUNE_CORE_AUTOMATA_DFA_STEPPER_H_

#include <memory>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/synchronization/mutex.h"
#include "core/automata/dfa.h"

namespace opportune::automata {

class DfaStepper {
 public:
  explicit DfaStepper(std::shared_ptr<const Dfa> dfa) : dfa_(std::move(dfa)) {}

  const Dfa& dfa() const { return *dfa_; }

  StateId Step(StateId q, Label label) const { return Column(label)[q]; }

  // The successors of all states on `label`, num_states() entries. The pointer stays
  // valid for the stepper's lifetime, so a hot loop can fetch it once per label.
  const StateId* Column(Label label) const;

  size_t cached_labels() const;

 private:
  std::shared_ptr<const Dfa> dfa_;
  mutable absl::Mutex mu_;
  mutable absl::flat_hash_map<Label, std::unique_ptr<const std::vector<StateId>>> columns_
      ABSL_GUARDED_BY(mu_);
};

}  // namespace opportune::automata

#endif  // OPPORTUNE_CORE_AUTOMATA_DFA_STEPPER_H_
