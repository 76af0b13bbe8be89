// The preference DFA (paper, Def. "Preference DFA", with the paper notes 3-5): the
// product of the outcome DFAs, built only over reachable tuples, whose states are
// labeled with the MP class of the outcomes they satisfy; the preference graph over
// those classes.
//
// The product is expanded lazily: a state's successor on a label is computed the first
// time it is asked for and memoized, so a model that carries few distinct labels
// explores only the tuples those labels reach (16 outcomes over 2^16 letters would
// otherwise mean ~43 million edges). Thread-safe: sessions share one automaton.
#ifndef OPPORTUNE_CORE_PREFERENCES_PREFERENCE_AUTOMATON_H_
#define OPPORTUNE_CORE_PREFERENCES_PREFERENCE_AUTOMATON_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "core/automata/dfa.h"
#include "core/automata/translate.h"
#include "core/preferences/preference_order.h"

namespace opportune::preferences {

using automata::Label;
using automata::StateId;

// A preference-graph node: an MP class (the final states whose satisfied outcomes have
// this MP set), or the bottom node "nothing satisfied" (mp == 0) unless the
// specification's completion is `none` (notes, sections 3 and 4).
struct PreferenceNode {
  OutcomeSet mp = 0;
  bool IsBottom() const { return mp == 0; }
};

inline constexpr int kNoNode = -1;

class PreferenceAutomaton {
 public:
  // Translates every (merged) outcome; fails with the translator's errors.
  static absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>> Build(
      std::shared_ptr<const PreferenceOrder> order,
      const automata::TranslateOptions& options = {});

  // The same order and translated outcomes with no state discovered but the initial
  // one: what Build returns, without translating again. Exports start from one, so what
  // they show does not depend on what sessions sharing this automaton explored.
  std::shared_ptr<const PreferenceAutomaton> Fresh() const;

  const PreferenceOrder& order() const { return *order_; }
  // Union of the outcomes' propositions, sorted by name: label bit i = propositions()[i].
  const std::vector<std::string>& propositions() const { return propositions_; }
  const automata::Dfa& outcome_dfa(int i) const { return *dfas_[i]; }
  Label LabelOf(const std::vector<std::string>& true_propositions) const;

  // The tuple of initial states, before any letter is read.
  static StateId initial() { return 0; }
  // Memoized successor; O(1) after the first call for (state, label).
  StateId Step(StateId state, Label label) const;
  // The same successor without memoizing the transition (the target state is still
  // interned): for one-pass expansions that keep their own table.
  StateId ComputeStep(StateId state, Label label) const;

  // Satisfied outcomes of a state (components in accepting states), its node.
  OutcomeSet Satisfied(StateId state) const;
  int NodeOf(StateId state) const;
  bool IsFinal(StateId state) const { return Satisfied(state) != 0; }
  std::vector<StateId> Tuple(StateId state) const;

  // States and nodes discovered so far.
  size_t num_states() const;
  int num_nodes() const;
  PreferenceNode node(int n) const;
  // Edge n2 -> n1 of the preference graph: n1 is strictly better than n2 (Def.
  // Semantics on their MP sets; the bottom node per the completion). Not transitive
  // in general (notes, section 3), and used as defined.
  bool Better(int n1, int n2) const;
  std::vector<std::pair<int, int>> GraphEdges() const;  // (worse, better)

 private:
  PreferenceAutomaton() = default;
  void InternInitial();
  StateId Intern(const std::vector<StateId>& tuple) const
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  StateId Successor(StateId state, Label label) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  int NodeFor(OutcomeSet satisfied) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  std::shared_ptr<const PreferenceOrder> order_;
  std::vector<std::string> propositions_;
  std::vector<std::shared_ptr<const automata::Dfa>> dfas_;
  std::vector<std::vector<int>>
      local_to_global_;  // per outcome: its proposition i -> bit
  int arity_ = 0;

  mutable absl::Mutex mu_;
  mutable std::vector<StateId> tuples_ ABSL_GUARDED_BY(mu_);  // arity_ per state
  mutable absl::flat_hash_map<std::string, StateId> index_ ABSL_GUARDED_BY(mu_);
  mutable std::vector<OutcomeSet> satisfied_ ABSL_GUARDED_BY(mu_);
  mutable std::vector<int> node_of_state_ ABSL_GUARDED_BY(mu_);
  mutable std::vector<PreferenceNode> nodes_ ABSL_GUARDED_BY(mu_);
  mutable absl::flat_hash_map<OutcomeSet, int> node_index_ ABSL_GUARDED_BY(mu_);
  // Memoized transitions, one entry per (state, label) asked for: memory follows the
  // transitions actually used, whatever the number of distinct labels.
  struct TransitionKey {
    StateId state;
    Label label;
    bool operator==(const TransitionKey&) const = default;
    template <typename H>
    friend H AbslHashValue(H h, const TransitionKey& k) {
      return H::combine(std::move(h), k.state, k.label);
    }
  };
  mutable absl::flat_hash_map<TransitionKey, StateId> transitions_ ABSL_GUARDED_BY(mu_);
};

// Parses a specification (either format), builds its order and its automaton: errors
// are the parser's and the order's, with `name` for positions.
absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>> CompileSpecification(
    absl::string_view text, absl::string_view name = "specification",
    const automata::TranslateOptions& options = {});

// The preference automaton expanded over a fixed set of letters: every state reachable
// from the initial tuple with them, and a complete transition table.
struct ExplicitPreferenceDfa {
  std::vector<Label> letters;
  int num_states = 0;
  StateId initial = 0;
  std::vector<StateId> delta;  // delta[state * letters.size() + letter]
  std::vector<int> node;       // node of each state (kNoNode: none)
  // Satisfied outcomes of each state; after MinimizeMoore, of one representative of
  // the merged states (which share their node, not necessarily this set).
  std::vector<OutcomeSet> satisfied;
  StateId Next(StateId q, size_t letter) const {
    return delta[q * letters.size() + letter];
  }
};

// All 2^|AP| letters over the automaton's propositions (|AP| <= 20).
absl::StatusOr<std::vector<Label>> AllLetters(const PreferenceAutomaton& automaton);

// Breadth-first over `letters`; fails with RESOURCE_EXHAUSTED as soon as the states
// found need more than max_transitions (4 bytes each) in all.
absl::StatusOr<ExplicitPreferenceDfa> Expand(const PreferenceAutomaton& automaton,
                                             std::vector<Label> letters,
                                             size_t max_transitions = size_t{1} << 25);

// Minimization as a Moore machine whose output is the node: states with the same node
// and the same future merge. States renumbered breadth-first (initial = 0).
ExplicitPreferenceDfa MinimizeMoore(const ExplicitPreferenceDfa& dfa);

}  // namespace opportune::preferences

#endif  // OPPORTUNE_CORE_PREFERENCES_PREFERENCE_AUTOMATON_H_
