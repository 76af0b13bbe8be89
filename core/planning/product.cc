#include "core/planning/product.h"

#include <algorithm>
#include <limits>
#include <memory>
#include <string>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "core/planning/pair_index.h"

namespace opportune::planning {
namespace {

constexpr uint32_t kUnknown = std::numeric_limits<uint32_t>::max();

// Maps model labels to automaton labels by proposition name.
absl::StatusOr<std::vector<int>> PropositionMap(const mdp::Mdp& model,
                                                const std::vector<std::string>& props) {
  std::vector<int> model_bit;
  for (const std::string& p : props) {
    const int i = model.proposition_index(p);
    if (i < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("the specification uses proposition `", p,
                       "`, which the model does not declare"));
    }
    model_bit.push_back(i);
  }
  return model_bit;
}

template <typename Step>
absl::StatusOr<Product> Build(const mdp::Mdp& model, const std::vector<int>& model_bit,
                              uint32_t initial, size_t max_automaton_states, Step step,
                              const ProductOptions& options) {
  Product p;
  p.automaton_label.resize(model.num_states());
  // Distinct model labels get dense ids; table[label_id][q] caches the automaton step.
  absl::flat_hash_map<mdp::Label, uint32_t> label_ids;
  std::vector<uint64_t> automaton_label;  // per label id
  std::vector<uint32_t> label_of_state(model.num_states());
  for (mdp::StateIndex s = 0; s < model.num_states(); ++s) {
    auto [it, inserted] =
        label_ids.try_emplace(model.label(s), static_cast<uint32_t>(label_ids.size()));
    if (inserted) {
      uint64_t l = 0;
      for (size_t i = 0; i < model_bit.size(); ++i) {
        if (((model.label(s) >> model_bit[i]) & 1) != 0) l |= uint64_t{1} << i;
      }
      automaton_label.push_back(l);
    }
    label_of_state[s] = it->second;
    p.automaton_label[s] = automaton_label[it->second];
  }
  std::vector<std::vector<uint32_t>> table(label_ids.size());
  auto next_by_label = [&](uint32_t q, uint32_t label_id) {
    std::vector<uint32_t>& column = table[label_id];
    if (column.size() <= q) column.resize(q + 1, kUnknown);
    uint32_t& slot = column[q];
    if (slot == kUnknown) slot = step(q, automaton_label[label_id]);
    return slot;
  };
  auto next = [&](uint32_t q, mdp::StateIndex s) {
    return next_by_label(q, label_of_state[s]);
  };
  // The label id of every model transition's successor, read in order with the
  // transitions: a product visits each model state many times, and this saves a
  // random read per product transition.
  std::vector<uint32_t> successor_label(model.num_transitions());
  for (size_t t = 0; t < model.num_transitions(); ++t) {
    successor_label[t] = label_of_state[model.successor(t)];
  }

  PairIndex index(model.num_states());
  auto intern = [&](mdp::StateIndex s, uint32_t q) {
    const auto [id, inserted] =
        index.Intern(s, q, static_cast<mdp::StateIndex>(p.model_state.size()));
    if (inserted) {
      p.model_state.push_back(s);
      p.automaton_state.push_back(q);
    }
    return id;
  };
  mdp::MdpBuilder::Options builder_options;
  builder_options.allow_duplicate_actions = true;  // the model was validated already
  mdp::MdpBuilder builder(model.propositions(), builder_options);
  builder.SetActionNames(model.action_names());
  // Reserve for the largest product we expect (untouched capacity costs address space,
  // not memory), so the arrays are written once instead of being copied as they grow:
  // first-touching memory is the dominant cost on virtual machines.
  const size_t copies = std::min<size_t>(max_automaton_states, 16);
  const size_t cap = size_t{1} << 31;
  builder.Reserve(std::min(cap, model.num_states() * copies),
                  std::min(cap, model.num_choices() * copies),
                  std::min(cap, model.num_transitions() * copies));
  p.model_state.reserve(std::min(cap, model.num_states() * copies));
  p.automaton_state.reserve(std::min(cap, model.num_states() * copies));
  std::vector<mdp::StateIndex> initial_states;
  absl::flat_hash_set<mdp::StateIndex> seen_initial;
  for (mdp::StateIndex s0 :
       options.starts.empty() ? model.initial_states() : options.starts) {
    if (s0 >= model.num_states()) {
      return absl::InvalidArgumentError(absl::StrCat("start state ", s0,
                                                     " is out of range (the model has ",
                                                     model.num_states(), " states)"));
    }
    const mdp::StateIndex v = intern(s0, next(initial, s0));
    if (seen_initial.insert(v).second) initial_states.push_back(v);
  }
  // Breadth-first, one level at a time, each level processed in model-state order:
  // consecutive product states then read nearby model states (a gridworld's battery
  // levels and neighbouring cells), instead of jumping through the model. States are
  // numbered in processing order; transitions are written with discovery ids and
  // renumbered once at the end.
  std::vector<mdp::StateIndex> final_of;  // discovery id -> product state
  std::vector<uint64_t> level;
  size_t processed = 0;
  for (size_t begin = 0; begin < p.model_state.size();) {
    const size_t end = p.model_state.size();
    level.clear();
    for (size_t i = begin; i < end; ++i) {
      level.push_back((uint64_t{p.model_state[i]} << 32) | i);
    }
    std::sort(level.begin(), level.end());
    final_of.resize(end);
    for (const uint64_t key : level) {
      const auto i = static_cast<mdp::StateIndex>(key & 0xFFFFFFFFu);
      if (p.model_state.size() > options.max_states) {
        return absl::ResourceExhaustedError(
            absl::StrCat("the product has more than ", options.max_states, " states"));
      }
      if ((processed & 0xFFFF) == 0 && options.should_stop && options.should_stop()) {
        return absl::CancelledError("cancelled while building the product");
      }
      final_of[i] = static_cast<mdp::StateIndex>(processed++);
      const mdp::StateIndex s = p.model_state[i];
      const uint32_t q = p.automaton_state[i];
      builder.AddState(model.label(s));
      for (mdp::ChoiceIndex c = model.choice_begin(s); c < model.choice_end(s); ++c) {
        builder.AddChoiceById(model.action_id(c));
        for (size_t t = model.transition_begin(c); t < model.transition_end(c); ++t) {
          const mdp::StateIndex target = model.successor(t);
          builder.AddTransition(intern(target, next_by_label(q, successor_label[t])),
                                model.probability(t));
        }
      }
    }
    begin = end;
  }
  builder.RenumberSuccessors(final_of);
  for (mdp::StateIndex& v : initial_states) v = final_of[v];
  {
    std::vector<mdp::StateIndex> model_state(p.model_state.size());
    std::vector<uint32_t> automaton_state(p.model_state.size());
    for (size_t i = 0; i < p.model_state.size(); ++i) {
      model_state[final_of[i]] = p.model_state[i];
      automaton_state[final_of[i]] = p.automaton_state[i];
    }
    p.model_state = std::move(model_state);
    p.automaton_state = std::move(automaton_state);
  }
  for (mdp::StateIndex s : initial_states) builder.AddInitialState(s);
  absl::StatusOr<mdp::Mdp> m = std::move(builder).Build();
  if (!m.ok()) return m.status();
  p.mdp = *std::move(m);
  return p;
}

}  // namespace

absl::StatusOr<Product> BuildProduct(const mdp::Mdp& model, const automata::Dfa& dfa,
                                     const ProductOptions& options) {
  absl::StatusOr<std::vector<int>> map = PropositionMap(model, dfa.propositions());
  if (!map.ok()) return map.status();
  return Build(
      model, *map, dfa.initial(), dfa.num_states(),
      [&](uint32_t q, uint64_t label) { return dfa.Successor(q, label); }, options);
}

absl::StatusOr<Product> BuildProduct(const mdp::Mdp& model,
                                     const preferences::PreferenceAutomaton& automaton,
                                     const ProductOptions& options) {
  absl::StatusOr<std::vector<int>> map = PropositionMap(model, automaton.propositions());
  if (!map.ok()) return map.status();
  return Build(
      model, *map, preferences::PreferenceAutomaton::initial(),
      std::numeric_limits<size_t>::max(),
      [&](uint32_t q, uint64_t label) { return automaton.Step(q, label); }, options);
}

}  // namespace opportune::planning
