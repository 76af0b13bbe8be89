// Sweep 1 of BuildProduct (core/planning/product.h): the reachable pairs of model and
// automaton states, in rounds. Each round expands the new pairs of the model states
// reached in the round before, in model-state order, so the model's arrays are read
// nearly in order (a depth-first search would read them at random, a cache miss per
// array and pair). A model state's new pairs are expanded together, a transition at a
// time, and those whose automaton state stays put on the successor's label go over as
// one word (docs/benchmarks.md, "The product build"). Pairs beyond the first 64
// automaton states of a model state (rare) are expanded one by one.
//
// Threads own ranges of model states (StateOwners) and only a pair's owner adds it.
// A thread hands the pairs it finds for another owner over at the end of the round;
// the automaton steps not in the table yet are put off to the end of the round too,
// where one thread takes them while the others wait.
#ifndef OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_REACHABILITY_SWEEP_H_
#define OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_REACHABILITY_SWEEP_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "core/mdp/mdp.h"
#include "core/planning/product.h"
#include "core/planning/product_build/label_table.h"
#include "core/planning/product_build/pair_set.h"
#include "core/planning/product_build/step_table.h"

namespace opportune::planning::product_build {

struct ReachablePairs {
  PairSet pairs;  // sealed
  size_t count = 0;
  // The start pairs (PairSet keys), in the order of the starts, without repeats.
  std::vector<uint64_t> starts;
};

// The pairs reachable from (s0, step(initial, L(s0))) for the starts of `options` (the
// model's initial states if none). INVALID_ARGUMENT for a start out of range,
// RESOURCE_EXHAUSTED beyond options.max_states pairs, CANCELLED when
// options.should_stop says so.
absl::StatusOr<ReachablePairs> FindReachablePairs(const mdp::Mdp& model,
                                                  const LabelTable& labels,
                                                  uint32_t initial, StepTable& table,
                                                  const ProductOptions& options,
                                                  int threads);

}  // namespace opportune::planning::product_build

#endif  // OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_REACHABILITY_SWEEP_H_
