// A labeled MDP in compressed sparse rows with row groups: the choices of state s are
// choice_begin(s) .. choice_begin(s+1), the transitions of choice c are
// transition_begin(c) .. transition_begin(c+1), each a (successor, probability).
// Labels are proposition bitsets. Built once by MdpBuilder (which validates), then
// immutable and shareable between threads. About 12 bytes per transition, 8 per
// choice and 16 per state. Qualitative algorithms read its `graph()`.
#ifndef OPPORTUNE_CORE_MDP_MDP_H_
#define OPPORTUNE_CORE_MDP_MDP_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "core/mdp/graph_view.h"
#include "core/util/huge_page_allocator.h"

namespace opportune::mdp {

using Label = uint64_t;  // bit i: proposition i holds

// Probabilities of one choice must sum to 1 within this tolerance (PRISM writes
// probabilities with 16-17 significant digits; sums of many drift by ~1e-15).
inline constexpr double kProbabilityTolerance = 1e-6;

class Mdp {
 public:
  size_t num_states() const { return choice_begin_.size() - 1; }
  size_t num_choices() const { return transition_begin_.size() - 1; }
  size_t num_transitions() const { return successor_.size(); }

  ChoiceIndex choice_begin(StateIndex s) const { return choice_begin_[s]; }
  ChoiceIndex choice_end(StateIndex s) const { return choice_begin_[s + 1]; }
  size_t transition_begin(ChoiceIndex c) const { return transition_begin_[c]; }
  size_t transition_end(ChoiceIndex c) const { return transition_begin_[c + 1]; }
  StateIndex successor(size_t t) const { return successor_[t]; }
  double probability(size_t t) const { return probability_[t]; }
  // The state a choice belongs to.
  StateIndex state_of_choice(ChoiceIndex c) const { return state_of_choice_[c]; }
  // The choices and successors alone, for qualitative algorithms.
  GraphView graph() const {
    return {num_states(),         num_choices(),
            choice_begin_.data(), transition_begin_.data(),
            successor_.data(),    state_of_choice_.data()};
  }

  // Action name of a choice ("" when unnamed).
  const std::string& action(ChoiceIndex c) const { return action_names_[action_[c]]; }
  // Actions are interned: action(c) == action_names()[action_id(c)].
  uint32_t action_id(ChoiceIndex c) const { return action_[c]; }
  const std::vector<std::string>& action_names() const { return action_names_; }

  Label label(StateIndex s) const { return label_[s]; }
  const std::vector<std::string>& propositions() const { return propositions_; }
  // Index of a proposition, or -1.
  int proposition_index(const std::string& name) const;
  const std::vector<StateIndex>& initial_states() const { return initial_; }

  // Optional named integer variables per state (PRISM's .sta file, a gridworld's x, y
  // and battery): they let people name states by what they mean. Empty when absent.
  const std::vector<std::string>& variables() const { return variables_; }
  absl::Span<const int32_t> valuation(StateIndex s) const;
  // The state with exactly these values (one per variable), or NOT_FOUND. A binary
  // search in an index sorted by valuation (4 bytes per state): O(k log n).
  absl::StatusOr<StateIndex> FindState(absl::Span<const int32_t> values) const;
  // "(x=2,y=1,battery=4)" when the model has variables, else the index.
  std::string StateName(StateIndex s) const;

 private:
  friend class MdpBuilder;
  // The large arrays ask for huge pages (core/util/huge_page_allocator.h).
  HugeVector<ChoiceIndex> choice_begin_{0};
  HugeVector<uint32_t> transition_begin_{0};  // < 2^32 transitions
  HugeVector<StateIndex> successor_;
  HugeVector<double> probability_;
  HugeVector<StateIndex> state_of_choice_;
  HugeVector<uint32_t> action_;
  std::vector<std::string> action_names_{""};
  HugeVector<Label> label_;
  std::vector<std::string> propositions_;
  std::vector<StateIndex> initial_;
  std::vector<std::string> variables_;
  std::vector<int32_t> values_;           // num_states x variables, row-major
  std::vector<StateIndex> by_valuation_;  // states sorted by valuation (FindState)
};

inline GraphView::GraphView(const Mdp& m) : GraphView(m.graph()) {}

// A state written by people: "x=2,y=1,battery=4" (every variable, any order), "2,1,4"
// (values in variable order) or "17" (an index). Errors say which form was expected.
absl::StatusOr<StateIndex> ParseState(const Mdp& m, absl::string_view text);

// The memory a model may take unless its caller says otherwise: checked before the
// model's arrays are allocated, so that a few bytes of header or configuration cannot
// ask for more memory than the machine has (the server's --max-model-memory-mb, the
// CLI's --memory-budget-mb).
inline constexpr size_t kDefaultModelMemoryBytes = size_t{8} << 30;

// The bytes an Mdp of these sizes holds: its arrays, valuations and their index.
size_t EstimateMdpBytes(size_t states, size_t choices, size_t transitions,
                        size_t variables);
// OK when `bytes` fit in `budget`; else RESOURCE_EXHAUSTED saying that `what` needs
// about so many MiB, more than the budget.
absl::Status CheckMemoryBudget(size_t bytes, size_t budget, absl::string_view what);

// State variables are named like program variables: letters, digits and _, not
// starting with a digit, at most 64 characters, at most 64 of them, no name twice.
// Their names appear in every state name (and so in messages), hence the rule.
absl::Status CheckVariableNames(const std::vector<std::string>& names);

// Builds an Mdp state by state: for each state in order, its choices, each with its
// transitions. Errors name the state, the choice and what is wrong.
class MdpBuilder {
 public:
  struct Options {
    // PRISM allows several unnamed (or equally named) choices at a state; JSON models
    // must name their actions uniquely.
    bool allow_duplicate_actions = false;
    // Polled every few thousand states; once it answers true, adding states stops
    // counting (`stopped()`), and Build fails with CANCELLED. For long builds whose
    // caller has a deadline.
    std::function<bool()> should_stop;
    // Reserve refuses sizes whose EstimateMdpBytes exceeds this.
    size_t max_bytes = kDefaultModelMemoryBytes;
  };
  explicit MdpBuilder(std::vector<std::string> propositions, Options options);
  explicit MdpBuilder(std::vector<std::string> propositions)
      : MdpBuilder(std::move(propositions), Options()) {}

  // Checks the sizes against Options::max_bytes (RESOURCE_EXHAUSTED naming `what`),
  // then reserves them. Loaders call it with the sizes their input announces, before
  // reading the rest of it.
  absl::Status Reserve(size_t states, size_t choices, size_t transitions,
                       size_t variables, absl::string_view what);
  // Starts the next state (states are numbered from 0 in call order).
  void AddState(Label label);
  // Starts a choice of the current state.
  void AddChoice(const std::string& action);
  // Declares the interned action names up front (names[0] must be ""), so that choices
  // can be added by id without hashing a name per choice.
  void SetActionNames(std::vector<std::string> names);
  void AddChoiceById(uint32_t action_id);
  void AddTransition(StateIndex successor, double probability);
  void AddInitialState(StateIndex s);
  // Replaces every successor t written so far by new_id[t] (states built in another
  // order than they were named in; new_id must cover every successor).
  void RenumberSuccessors(absl::Span<const StateIndex> new_id);
  // Sets the label of an already added state.
  void SetLabel(StateIndex s, Label label);
  // Declares the state variables; then every state needs SetValuation before Build.
  void SetVariables(std::vector<std::string> names);
  // Values of state s (any order of states; s may be added later).
  void SetValuation(StateIndex s, absl::Span<const int32_t> values);

  // Validates: probabilities in (0, 1] summing to 1 within kProbabilityTolerance,
  // successors and initial states in range, at least one choice per state, at least one
  // transition per choice, no duplicate action names at a state (unless allowed), at
  // least one state and one initial state; with variables, every state has a
  // valuation and no two states share one.
  absl::StatusOr<Mdp> Build() &&;
  // True once `should_stop` answered true: callers may skip the rest of their input.
  bool stopped() const { return stopped_; }

 private:
  absl::Status ValidateValuations();

  Mdp m_;
  Options options_;
  bool stopped_ = false;
  absl::flat_hash_map<std::string, uint32_t>
      action_ids_;  // name -> index in action_names_
  std::vector<bool> has_valuation_;
};

}  // namespace opportune::mdp

#endif  // OPPORTUNE_CORE_MDP_MDP_H_
