// The product states' numbers (a phase of BuildProduct, see core/planning/product.h):
// by automaton state, then by model state. A preference node's search reads the states
// of the automaton states that lead to it; numbered by model state, those would be
// spread thin over the arrays (two to three automaton states per model state in the
// battery gridworlds, of which a node reads some); numbered by automaton state they
// are runs of the model's own order (docs/benchmarks.md, "The product build").
//
// Threads take runs of model states (slices): each counts its slice's pairs per
// automaton state, then numbers them from where its part of each block begins.
#ifndef OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_PAIR_NUMBERING_H_
#define OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_PAIR_NUMBERING_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "core/mdp/mdp.h"
#include "core/planning/product.h"
#include "core/planning/product_build/pair_set.h"
#include "core/planning/product_build/step_table.h"
#include "core/util/huge_page_allocator.h"

namespace opportune::planning::product_build {

struct PairNumbering {
  // Per model state, and one past the last: where its pairs begin in model-state
  // order (pairs of a model state in PairSet rank order).
  HugeVector<uint32_t> pair_begin;
  WriteOnceVector<mdp::StateIndex> number;     // model-state order -> product state
  WriteOnceVector<uint32_t> first_transition;  // per product state
  std::vector<uint32_t> local_of_block;        // per Product::blocks entry
  size_t num_choices = 0;
  size_t num_transitions = 0;

  // The product state of the reachable pair (s, q), q a local automaton state.
  mdp::StateIndex Of(const PairSet& pairs, mdp::StateIndex s, uint32_t q) const {
    return number[pair_begin[s] + pairs.Rank(s, q)];
  }
};

// Numbers the `count` pairs and writes what the numbers decide of `p`: blocks,
// model_state and choice_begin (all but its last entry). RESOURCE_EXHAUSTED when the
// product would have 2^32 - 1 choices or transitions or more.
absl::StatusOr<PairNumbering> NumberPairs(const mdp::Mdp& model, const PairSet& pairs,
                                          size_t count, const StepTable& table,
                                          int threads, Product& p);

}  // namespace opportune::planning::product_build

#endif  // OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_PAIR_NUMBERING_H_
