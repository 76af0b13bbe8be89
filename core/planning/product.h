// The product of a labeled MDP with a DFA or a preference automaton (paper, Def.
// "Product"; notes, section 5): built on the fly over the pairs reachable from the
// initial states, whose automaton part has read the initial label too:
// (s0, delta(q0, L(s0))); a transition to s' moves the automaton on L(s').
//
// The product is itself an Mdp (same choices and action names as the model), so every
// algorithm on MDPs applies to it. The automaton is stepped through a table per
// distinct model label, filled on first use: one lookup per product edge.
#ifndef OPPORTUNE_CORE_PLANNING_PRODUCT_H_
#define OPPORTUNE_CORE_PLANNING_PRODUCT_H_

#include <cstdint>
#include <functional>
#include <vector>

#include "absl/status/statusor.h"
#include "core/automata/dfa.h"
#include "core/mdp/mdp.h"
#include "core/preferences/preference_automaton.h"
#include "core/util/bitset.h"

namespace opportune::planning {

struct Product {
  mdp::Mdp mdp;
  std::vector<mdp::StateIndex> model_state;  // per product state
  std::vector<uint32_t> automaton_state;     // per product state
  // Per model state: its label over the automaton's propositions (what the automaton
  // reads on entering it; executors step with it).
  std::vector<uint64_t> automaton_label;
};

struct ProductOptions {
  size_t max_states = size_t{1} << 28;
  // Model states to start from (each with a fresh automaton); empty: the model's
  // initial states.
  std::vector<mdp::StateIndex> starts;
  std::function<bool()> should_stop;  // polled every 2^16 product states
};

// Automaton propositions must be declared by the model (a proposition the model does
// not know would be silently false: almost always a typo), else INVALID_ARGUMENT.
absl::StatusOr<Product> BuildProduct(const mdp::Mdp& model, const automata::Dfa& dfa,
                                     const ProductOptions& options = {});
absl::StatusOr<Product> BuildProduct(const mdp::Mdp& model,
                                     const preferences::PreferenceAutomaton& automaton,
                                     const ProductOptions& options = {});

// Product states whose automaton state satisfies `pred`.
template <typename Pred>
Bitset ProductStatesWhere(const Product& p, Pred pred) {
  Bitset set(p.mdp.num_states());
  for (mdp::StateIndex s = 0; s < p.mdp.num_states(); ++s) {
    if (pred(p.automaton_state[s])) set.Set(s);
  }
  return set;
}

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_PRODUCT_H_
