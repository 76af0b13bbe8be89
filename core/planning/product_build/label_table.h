// The model's labels as the automaton reads them (a phase of BuildProduct, see
// core/planning/product.h). Distinct model labels get dense ids, so that the step
// table has a row per label the model uses rather than per label value; each id maps
// to its label over the automaton's propositions.
#ifndef OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_LABEL_TABLE_H_
#define OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_LABEL_TABLE_H_

#include <cstdint>
#include <vector>

#include "core/mdp/mdp.h"
#include "core/util/huge_page_allocator.h"
#include "core/util/prefetch.h"

namespace opportune::planning::product_build {

class LabelTable {
 public:
  // model_bit[i] is the model's proposition that the automaton calls i. The
  // successors' ids are gathered by `threads` threads.
  LabelTable(const mdp::Mdp& model, const std::vector<int>& model_bit, int threads);

  size_t num_labels() const { return automaton_label_.size(); }
  uint32_t OfState(mdp::StateIndex s) const { return of_state_[s]; }
  // The id of model transition t's successor's label. Stored in transition order: a
  // product visits each model state several times, and reading the ids with the
  // transitions saves a random read per product transition.
  uint32_t OfSuccessor(size_t t) const { return of_successor_[t]; }
  void PrefetchSuccessor(size_t t) const { PrefetchForRead(&of_successor_[t]); }
  // Label id -> the label over the automaton's propositions.
  uint64_t AutomatonLabel(uint32_t id) const { return automaton_label_[id]; }

 private:
  HugeVector<uint32_t> of_state_;
  WriteOnceVector<uint32_t> of_successor_;
  std::vector<uint64_t> automaton_label_;
};

}  // namespace opportune::planning::product_build

#endif  // OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_LABEL_TABLE_H_
