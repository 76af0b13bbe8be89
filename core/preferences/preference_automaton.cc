#include "core/preferences/preference_automaton.h"

#include <algorithm>
#include <cstring>
#include <deque>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/preferences/specification.h"

namespace opportune::preferences {
namespace {

constexpr StateId kUnknown = std::numeric_limits<StateId>::max();

std::string Key(const std::vector<StateId>& tuple) {
  std::string key(tuple.size() * sizeof(StateId), '\0');
  std::memcpy(key.data(), tuple.data(), key.size());
  return key;
}

}  // namespace

absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>> PreferenceAutomaton::Build(
    std::shared_ptr<const PreferenceOrder> order,
    const automata::TranslateOptions& options) {
  std::shared_ptr<PreferenceAutomaton> a(new PreferenceAutomaton());
  a->order_ = std::move(order);
  a->arity_ = a->order_->size();
  for (int i = 0; i < a->arity_; ++i) {
    const MergedOutcome& o = a->order_->outcome(i);
    absl::StatusOr<automata::Dfa> dfa = automata::TranslateScLtl(o.formula, options);
    if (!dfa.ok()) {
      return absl::Status(
          dfa.status().code(),
          absl::StrCat("outcome `", o.Label(), "`: ", dfa.status().message()));
    }
    a->dfas_.push_back(std::make_shared<const automata::Dfa>(*std::move(dfa)));
  }
  for (const auto& dfa : a->dfas_) {
    for (const std::string& p : dfa->propositions()) a->propositions_.push_back(p);
  }
  std::sort(a->propositions_.begin(), a->propositions_.end());
  a->propositions_.erase(std::unique(a->propositions_.begin(), a->propositions_.end()),
                         a->propositions_.end());
  if (a->propositions_.size() > 64) {
    return absl::ResourceExhaustedError(
        absl::StrCat("the outcomes use ", a->propositions_.size(),
                     " distinct propositions; a preference automaton supports 64"));
  }
  for (const auto& dfa : a->dfas_) {
    std::vector<int> map;
    for (const std::string& p : dfa->propositions()) {
      map.push_back(static_cast<int>(
          std::lower_bound(a->propositions_.begin(), a->propositions_.end(), p) -
          a->propositions_.begin()));
    }
    a->local_to_global_.push_back(std::move(map));
  }
  a->InternInitial();
  return a;
}

void PreferenceAutomaton::InternInitial() {
  std::vector<StateId> initial;
  for (const auto& dfa : dfas_) initial.push_back(dfa->initial());
  absl::MutexLock lock(&mu_);
  Intern(initial);
}

std::shared_ptr<const PreferenceAutomaton> PreferenceAutomaton::Fresh() const {
  std::shared_ptr<PreferenceAutomaton> a(new PreferenceAutomaton());
  a->order_ = order_;
  a->propositions_ = propositions_;
  a->dfas_ = dfas_;  // immutable once translated: shared
  a->local_to_global_ = local_to_global_;
  a->arity_ = arity_;
  a->InternInitial();
  return a;
}

Label PreferenceAutomaton::LabelOf(
    const std::vector<std::string>& true_propositions) const {
  Label label = 0;
  for (const std::string& p : true_propositions) {
    auto it = std::lower_bound(propositions_.begin(), propositions_.end(), p);
    if (it != propositions_.end() && *it == p)
      label |= Label{1} << (it - propositions_.begin());
  }
  return label;
}

StateId PreferenceAutomaton::Intern(const std::vector<StateId>& tuple) const {
  auto [it, inserted] =
      index_.try_emplace(Key(tuple), static_cast<StateId>(satisfied_.size()));
  if (!inserted) return it->second;
  tuples_.insert(tuples_.end(), tuple.begin(), tuple.end());
  OutcomeSet satisfied = 0;
  for (int i = 0; i < arity_; ++i) {
    if (dfas_[i]->IsAccepting(tuple[i])) satisfied |= OutcomeSet{1} << i;
  }
  satisfied_.push_back(satisfied);
  node_of_state_.push_back(NodeFor(satisfied));
  return it->second;
}

int PreferenceAutomaton::NodeFor(OutcomeSet satisfied) const {
  if (satisfied == 0 && order_->completion() == Completion::kNone) return kNoNode;
  const OutcomeSet mp = order_->MostPreferred(satisfied);
  auto [it, inserted] = node_index_.try_emplace(mp, static_cast<int>(nodes_.size()));
  if (inserted) nodes_.push_back(PreferenceNode{mp});
  return it->second;
}

StateId PreferenceAutomaton::Successor(StateId state, Label label) const {
  std::vector<StateId> next(arity_);
  for (int i = 0; i < arity_; ++i) {
    Label local = 0;
    const std::vector<int>& map = local_to_global_[i];
    for (size_t j = 0; j < map.size(); ++j) {
      if (((label >> map[j]) & 1) != 0) local |= Label{1} << j;
    }
    next[i] =
        dfas_[i]->Successor(tuples_[static_cast<size_t>(state) * arity_ + i], local);
  }
  return Intern(next);
}

StateId PreferenceAutomaton::Step(StateId state, Label label) const {
  label &=
      propositions_.size() >= 64 ? ~Label{0} : (Label{1} << propositions_.size()) - 1;
  absl::MutexLock lock(&mu_);
  auto memo = transitions_.find(TransitionKey{state, label});
  if (memo != transitions_.end()) return memo->second;
  const StateId successor = Successor(state, label);
  transitions_.emplace(TransitionKey{state, label}, successor);
  return successor;
}

StateId PreferenceAutomaton::ComputeStep(StateId state, Label label) const {
  label &=
      propositions_.size() >= 64 ? ~Label{0} : (Label{1} << propositions_.size()) - 1;
  absl::MutexLock lock(&mu_);
  return Successor(state, label);
}

OutcomeSet PreferenceAutomaton::Satisfied(StateId state) const {
  absl::MutexLock lock(&mu_);
  return satisfied_[state];
}

int PreferenceAutomaton::NodeOf(StateId state) const {
  absl::MutexLock lock(&mu_);
  return node_of_state_[state];
}

std::vector<StateId> PreferenceAutomaton::Tuple(StateId state) const {
  absl::MutexLock lock(&mu_);
  return {tuples_.begin() + static_cast<size_t>(state) * arity_,
          tuples_.begin() + static_cast<size_t>(state + 1) * arity_};
}

size_t PreferenceAutomaton::num_states() const {
  absl::MutexLock lock(&mu_);
  return satisfied_.size();
}

int PreferenceAutomaton::num_nodes() const {
  absl::MutexLock lock(&mu_);
  return static_cast<int>(nodes_.size());
}

PreferenceNode PreferenceAutomaton::node(int n) const {
  absl::MutexLock lock(&mu_);
  return nodes_[n];
}

bool PreferenceAutomaton::Better(int n1, int n2) const {
  return order_->CompareMostPreferred(node(n1).mp, node(n2).mp) == Verdict::kBetter;
}

std::vector<std::pair<int, int>> PreferenceAutomaton::GraphEdges() const {
  std::vector<std::pair<int, int>> edges;
  const int n = num_nodes();
  for (int worse = 0; worse < n; ++worse) {
    for (int better = 0; better < n; ++better) {
      if (Better(better, worse)) edges.emplace_back(worse, better);
    }
  }
  return edges;
}

absl::StatusOr<std::vector<Label>> AllLetters(const PreferenceAutomaton& automaton) {
  const size_t n = automaton.propositions().size();
  if (n > 20) {
    return absl::ResourceExhaustedError(
        absl::StrCat("the full alphabet over ", n, " propositions has 2^", n,
                     " letters; expand over the letters in use instead"));
  }
  std::vector<Label> letters(size_t{1} << n);
  for (size_t l = 0; l < letters.size(); ++l) letters[l] = l;
  return letters;
}

absl::StatusOr<ExplicitPreferenceDfa> Expand(const PreferenceAutomaton& automaton,
                                             std::vector<Label> letters,
                                             size_t max_transitions) {
  ExplicitPreferenceDfa out;
  out.letters = std::move(letters);
  const size_t k = out.letters.size();
  absl::flat_hash_map<StateId, StateId> local;  // automaton state -> explicit state
  std::vector<StateId> order{PreferenceAutomaton::initial()};
  local[PreferenceAutomaton::initial()] = 0;
  for (size_t i = 0; i < order.size(); ++i) {
    for (size_t l = 0; l < k; ++l) {
      const StateId t = automaton.ComputeStep(order[i], out.letters[l]);
      auto [it, inserted] = local.try_emplace(t, static_cast<StateId>(order.size()));
      if (inserted) order.push_back(t);
      out.delta.push_back(it->second);
    }
    // Every state found will be expanded: refuse as soon as those found so far need
    // too many transitions, not after expanding them (13 independent outcomes found
    // 2^13 states in the first row and took 36 s to fill 2^26 entries).
    if (order.size() * k > max_transitions) {
      return absl::ResourceExhaustedError(absl::StrCat(
          "expanding the preference automaton over ", k, " letters needs more than ",
          max_transitions, " transitions (", order.size(), " states found so far)"));
    }
  }
  out.num_states = static_cast<int>(order.size());
  for (StateId s : order) {
    out.node.push_back(automaton.NodeOf(s));
    out.satisfied.push_back(automaton.Satisfied(s));
  }
  return out;
}

ExplicitPreferenceDfa MinimizeMoore(const ExplicitPreferenceDfa& dfa) {
  const size_t n = dfa.num_states;
  const size_t k = dfa.letters.size();
  // Initial partition by output (node); then refine by successor classes per letter.
  std::vector<uint32_t> cls(n);
  size_t num_classes = 0;
  {
    absl::flat_hash_map<int, uint32_t> by_node;
    for (size_t q = 0; q < n; ++q) {
      cls[q] = by_node.try_emplace(dfa.node[q], static_cast<uint32_t>(by_node.size()))
                   .first->second;
    }
    num_classes = by_node.size();
  }
  std::vector<uint32_t> signature(k + 1);
  while (true) {
    absl::flat_hash_map<std::vector<uint32_t>, uint32_t> ids;
    std::vector<uint32_t> next(n);
    for (size_t q = 0; q < n; ++q) {
      signature[0] = cls[q];
      for (size_t l = 0; l < k; ++l) signature[l + 1] = cls[dfa.Next(q, l)];
      next[q] =
          ids.try_emplace(signature, static_cast<uint32_t>(ids.size())).first->second;
    }
    const bool stable = ids.size() == num_classes;
    num_classes = ids.size();
    cls.swap(next);
    if (stable) break;
  }
  // Quotient, numbered breadth-first from the initial state's class.
  std::vector<StateId> rep(num_classes, kUnknown);
  for (size_t q = 0; q < n; ++q) {
    if (rep[cls[q]] == kUnknown) rep[cls[q]] = static_cast<StateId>(q);
  }
  ExplicitPreferenceDfa out;
  out.letters = dfa.letters;
  std::vector<StateId> id(num_classes, kUnknown);
  std::vector<uint32_t> order{cls[dfa.initial]};
  id[order[0]] = 0;
  for (size_t i = 0; i < order.size(); ++i) {
    const StateId q = rep[order[i]];
    out.node.push_back(dfa.node[q]);
    out.satisfied.push_back(dfa.satisfied[q]);
    for (size_t l = 0; l < k; ++l) {
      const uint32_t c = cls[dfa.Next(q, l)];
      if (id[c] == kUnknown) {
        id[c] = static_cast<StateId>(order.size());
        order.push_back(c);
      }
      out.delta.push_back(id[c]);
    }
  }
  out.num_states = static_cast<int>(order.size());
  return out;
}

}  // namespace opportune::preferences

namespace opportune::preferences {

absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>> CompileSpecification(
    absl::string_view text, absl::string_view name,
    const automata::TranslateOptions& options) {
  absl::StatusOr<Specification> spec = ParseSpecification(text, name);
  if (!spec.ok()) return spec.status();
  absl::StatusOr<PreferenceOrder> order = BuildPreferenceOrder(*spec);
  if (!order.ok()) return order.status();
  return PreferenceAutomaton::Build(
      std::make_shared<const PreferenceOrder>(*std::move(order)), options);
}

}  // namespace opportune::preferences
