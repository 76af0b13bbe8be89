// The product of a labeled MDP with a DFA or a preference automaton (paper, Def.
// "Product"; notes, section 5) over the pairs reachable from the initial states, whose
// automaton part has read the initial label too: (s0, delta(q0, L(s0))); a transition
// to s' moves the automaton on L(s').
//
// Only what the qualitative algorithms read is stored: at each pair the model's
// choices, in the model's order, each with the model's transitions in order and only
// their successors. Probabilities, labels and action names stay with the model
// (ModelChoice and ModelTransition map back), so a product costs 4 bytes per
// transition, 8 per choice and 12 per state. Pairs are numbered by automaton state,
// then by model state: each automaton state's pairs are a block in the model's order,
// which keeps the model's locality (nearby cells, a gridworld's battery levels) for a
// search that reads only some automaton states, as a preference node's does.
//
// BuildProduct (core/planning/build_product.h) builds it from core/planning/
// product_build/, whose units see only this header: the dependency runs one way.
#ifndef OPPORTUNE_CORE_PLANNING_PRODUCT_H_
#define OPPORTUNE_CORE_PLANNING_PRODUCT_H_

#include <cstdint>
#include <functional>
#include <vector>

#include "absl/status/statusor.h"
#include "core/automata/dfa.h"
#include "core/mdp/graph_view.h"
#include "core/mdp/mdp.h"
#include "core/preferences/preference_automaton.h"
#include "core/util/bitset.h"
#include "core/util/huge_page_allocator.h"

namespace opportune::planning {

struct Product {
  WriteOnceVector<mdp::ChoiceIndex>
      choice_begin;                            // per product state, and one past the end
  WriteOnceVector<uint32_t> transition_begin;  // per product choice, and one past the end
  WriteOnceVector<mdp::StateIndex> successor;  // per product transition
  WriteOnceVector<mdp::StateIndex> state_of_choice;
  WriteOnceVector<mdp::StateIndex> model_state;  // per product state
  WriteOnceVector<uint32_t> automaton_state;     // per product state
  // The blocks of product states with one automaton state, in increasing automaton
  // state: block i is blocks[i].first .. blocks[i + 1].first (or the end), its states
  // in increasing model state.
  struct AutomatonBlock {
    uint32_t automaton_state;
    mdp::StateIndex first;
  };
  std::vector<AutomatonBlock> blocks;
  // Per product state: every transition into it comes from its own block. It is set
  // when no product transition from another automaton state enters a state with this
  // one's model label and automaton state. In a gridworld with "F region" outcomes,
  // only region cells are entered from other blocks. So a search from a target made
  // of whole blocks (a preference node's) need not read these states' predecessors.
  Bitset own_block_predecessors;
  // (s0, delta(q0, L(s0))) for each start state, in order, without repeats.
  std::vector<mdp::StateIndex> initial_states;
  // Per model state: its label over the automaton's propositions (what the automaton
  // reads on entering it; executors step with it).
  std::vector<uint64_t> automaton_label;

  size_t num_states() const { return model_state.size(); }
  size_t num_choices() const { return state_of_choice.size(); }
  size_t num_transitions() const { return successor.size(); }
  mdp::GraphView graph() const {
    return {num_states(),        num_choices(),
            choice_begin.data(), transition_begin.data(),
            successor.data(),    state_of_choice.data()};
  }
  // The product state of (model state s, automaton state q), or kNoProductState if
  // that pair is not reachable. Two binary searches.
  static constexpr mdp::StateIndex kNoProductState = ~mdp::StateIndex{0};
  mdp::StateIndex Find(mdp::StateIndex s, uint32_t q) const;
  // The model choice that product choice c mirrors.
  mdp::ChoiceIndex ModelChoice(const mdp::Mdp& model, mdp::ChoiceIndex c) const {
    const mdp::StateIndex v = state_of_choice[c];
    return model.choice_begin(model_state[v]) + (c - choice_begin[v]);
  }
  // The model transition that product transition t of product choice c mirrors.
  size_t ModelTransition(const mdp::Mdp& model, mdp::ChoiceIndex c, size_t t) const {
    return model.transition_begin(ModelChoice(model, c)) + (t - transition_begin[c]);
  }
};

struct ProductOptions {
  size_t max_states = size_t{1} << 28;
  // Model states to start from (each with a fresh automaton); empty: the model's
  // initial states.
  std::vector<mdp::StateIndex> starts;
  // Polled by one thread, every 2^16 model states it expands and every 2^16 model
  // states whose arrays it writes.
  std::function<bool()> should_stop;
  // The pairs are found and the arrays written by this many threads, each a range of
  // model states (0: one per core). The product does not depend on it.
  int threads = 1;
  // A round of the reachability sweep with fewer model states to expand runs on one
  // thread while the others wait: meeting at a barrier costs more than expanding a few
  // thousand states. Tests lower it to make small rounds parallel.
  size_t min_parallel_round = 2048;
};

// Product states whose automaton state satisfies `pred`.
template <typename Pred>
Bitset ProductStatesWhere(const Product& p, Pred pred) {
  Bitset set(p.num_states());
  for (mdp::StateIndex s = 0; s < p.num_states(); ++s) {
    if (pred(p.automaton_state[s])) set.Set(s);
  }
  return set;
}

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_PRODUCT_H_
