// Sweep 2 of BuildProduct (core/planning/product.h): the product's arrays, sized
// first (not zeroed: WriteOnceVector) and then written once. It reads the model in
// order and writes each pair where its number says: a stream of writes per block. A
// model state's transitions are taken one at a time for all its pairs, so a
// successor's pair entries are read once, not once per pair (a third off this sweep
// on the battery gridworlds, two to five pairs per model state). Threads take runs of
// model states with about equal numbers of pairs.
#ifndef OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_PRODUCT_ARRAYS_H_
#define OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_PRODUCT_ARRAYS_H_

#include "absl/status/status.h"
#include "core/mdp/mdp.h"
#include "core/planning/product.h"
#include "core/planning/product_build/label_table.h"
#include "core/planning/product_build/pair_numbering.h"
#include "core/planning/product_build/reachability_sweep.h"
#include "core/planning/product_build/step_table.h"

namespace opportune::planning::product_build {

// Writes p's automaton_state, own_block_predecessors, choice_begin's last entry,
// transition_begin, successor, state_of_choice and initial_states. CANCELLED when
// options.should_stop says so.
absl::Status WriteProductArrays(const mdp::Mdp& model, const LabelTable& labels,
                                const StepTable& table, const ReachablePairs& reachable,
                                const PairNumbering& numbering,
                                const ProductOptions& options, int threads, Product& p);

}  // namespace opportune::planning::product_build

#endif  // OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_PRODUCT_ARRAYS_H_
