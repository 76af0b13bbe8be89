// The transition structure of an MDP without probabilities, labels or action names:
// what qualitative algorithms read (which choices exist and which states they may
// reach). A view of compressed sparse rows owned elsewhere (an Mdp, or a product,
// which stores nothing else), cheap to copy and passed by value.
#ifndef OPPORTUNE_CORE_MDP_GRAPH_VIEW_H_
#define OPPORTUNE_CORE_MDP_GRAPH_VIEW_H_

#include <cstddef>
#include <cstdint>

#include "core/util/prefetch.h"

namespace opportune::mdp {

using StateIndex = uint32_t;
using ChoiceIndex = uint32_t;

class Mdp;

class GraphView {
 public:
  // choice_begin: num_states + 1 entries; transition_begin: num_choices + 1;
  // successor: one per transition; state_of_choice: one per choice.
  GraphView(size_t num_states, size_t num_choices, const ChoiceIndex* choice_begin,
            const uint32_t* transition_begin, const StateIndex* successor,
            const StateIndex* state_of_choice)
      : num_states_(num_states),
        num_choices_(num_choices),
        choice_begin_(choice_begin),
        transition_begin_(transition_begin),
        successor_(successor),
        state_of_choice_(state_of_choice) {}
  // A model is its own graph, as a vector is its own span (defined in mdp.h).
  GraphView(const Mdp& m);  // NOLINT(google-explicit-constructor)

  size_t num_states() const { return num_states_; }
  size_t num_choices() const { return num_choices_; }
  size_t num_transitions() const { return transition_begin_[num_choices_]; }
  ChoiceIndex choice_begin(StateIndex s) const { return choice_begin_[s]; }
  ChoiceIndex choice_end(StateIndex s) const { return choice_begin_[s + 1]; }
  size_t transition_begin(ChoiceIndex c) const { return transition_begin_[c]; }
  size_t transition_end(ChoiceIndex c) const { return transition_begin_[c + 1]; }
  StateIndex successor(size_t t) const { return successor_[t]; }
  StateIndex state_of_choice(ChoiceIndex c) const { return state_of_choice_[c]; }
  // Hints that an entry will be read soon: a search that knows which states come next
  // asks for their rows ahead, so that the cache misses overlap.
  void PrefetchStateOfChoice(ChoiceIndex c) const {
    PrefetchForRead(state_of_choice_ + c);
  }
  void PrefetchChoiceBegin(StateIndex s) const { PrefetchForRead(choice_begin_ + s); }
  void PrefetchTransitionBegin(ChoiceIndex c) const {
    PrefetchForRead(transition_begin_ + c);
  }
  void PrefetchSuccessor(size_t t) const { PrefetchForRead(successor_ + t); }

 private:
  size_t num_states_;
  size_t num_choices_;
  const ChoiceIndex* choice_begin_;
  const uint32_t* transition_begin_;
  const StateIndex* successor_;
  const StateIndex* state_of_choice_;
};

}  // namespace opportune::mdp

#endif  // OPPORTUNE_CORE_MDP_GRAPH_VIEW_H_
