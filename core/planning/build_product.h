// Builds the product of a labeled MDP with a DFA or a preference automaton
// (core/planning/product.h) over the pairs reachable from the start states.
//
// Built in phases, each a unit of core/planning/product_build/: the model's labels
// as the automaton reads them (LabelTable) and the automaton's steps on them, filled
// on first use (StepTable); the reachable pairs (FindReachablePairs: threads own
// ranges of model states, StateOwners, and hand each other the pairs they find at the
// end of every round); the pairs' numbers (NumberPairs); the arrays, written once in
// order with sizes known beforehand (WriteProductArrays).
#ifndef OPPORTUNE_CORE_PLANNING_BUILD_PRODUCT_H_
#define OPPORTUNE_CORE_PLANNING_BUILD_PRODUCT_H_

#include "absl/status/statusor.h"
#include "core/automata/dfa.h"
#include "core/mdp/mdp.h"
#include "core/planning/product.h"
#include "core/preferences/preference_automaton.h"

namespace opportune::planning {

// Automaton propositions must be declared by the model (a proposition the model does
// not know would be silently false: almost always a typo), else INVALID_ARGUMENT.
absl::StatusOr<Product> BuildProduct(const mdp::Mdp& model, const automata::Dfa& dfa,
                                     const ProductOptions& options = {});
absl::StatusOr<Product> BuildProduct(const mdp::Mdp& model,
                                     const preferences::PreferenceAutomaton& automaton,
                                     const ProductOptions& options = {});

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_BUILD_PRODUCT_H_
