#include "core/mdp/mdp.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/util/bounded_text.h"

namespace opportune::mdp {

int Mdp::proposition_index(const std::string& name) const {
  auto it = std::find(propositions_.begin(), propositions_.end(), name);
  return it == propositions_.end() ? -1 : static_cast<int>(it - propositions_.begin());
}

absl::Span<const int32_t> Mdp::valuation(StateIndex s) const {
  const size_t k = variables_.size();
  return absl::MakeConstSpan(values_).subspan(s * k, k);
}

absl::StatusOr<StateIndex> Mdp::FindState(absl::Span<const int32_t> values) const {
  if (values.size() != variables_.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("a state of this model has ", variables_.size(), " variables (",
                     absl::StrJoin(variables_, ", "), "), not ", values.size()));
  }
  auto it = std::lower_bound(by_valuation_.begin(), by_valuation_.end(), values,
                             [this](StateIndex s, absl::Span<const int32_t> v) {
                               const absl::Span<const int32_t> vs = valuation(s);
                               return std::lexicographical_compare(vs.begin(), vs.end(),
                                                                   v.begin(), v.end());
                             });
  if (it != by_valuation_.end() && valuation(*it) == values) return *it;
  std::string wanted;
  for (size_t i = 0; i < values.size(); ++i) {
    absl::StrAppend(&wanted, i == 0 ? "" : ",", variables_[i], "=", values[i]);
  }
  return absl::NotFoundError(absl::StrCat("the model has no state (", wanted, ")"));
}

std::string Mdp::StateName(StateIndex s) const {
  if (variables_.empty()) return absl::StrCat(s);
  std::string name = "(";
  const absl::Span<const int32_t> v = valuation(s);
  for (size_t i = 0; i < v.size(); ++i) {
    absl::StrAppend(&name, i == 0 ? "" : ",", variables_[i], "=", v[i]);
  }
  return name + ")";
}

absl::StatusOr<StateIndex> ParseState(const Mdp& m, absl::string_view text) {
  text = absl::StripAsciiWhitespace(text);
  if (absl::ConsumePrefix(&text, "(")) absl::ConsumeSuffix(&text, ")");
  const std::vector<absl::string_view> items = absl::StrSplit(text, ',');
  if (items.size() == 1 && text.find('=') == absl::string_view::npos) {
    uint64_t index = 0;
    if (!absl::SimpleAtoi(text, &index) || index >= m.num_states()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "`", QuoteExcerpt(text), "` is not a state index below ", m.num_states(),
          m.variables().empty() ? "" : " (or give the state's variables: x=..,y=..)"));
    }
    return static_cast<StateIndex>(index);
  }
  if (m.variables().empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("`", QuoteExcerpt(text),
                     "`: this model has no state variables; give a state index"));
  }
  std::vector<int32_t> values(m.variables().size());
  std::vector<bool> given(values.size(), false);
  for (size_t i = 0; i < items.size(); ++i) {
    absl::string_view item = absl::StripAsciiWhitespace(items[i]);
    size_t var = i;
    const size_t eq = item.find('=');
    if (eq != absl::string_view::npos) {
      const absl::string_view name = absl::StripAsciiWhitespace(item.substr(0, eq));
      auto it = std::find(m.variables().begin(), m.variables().end(), name);
      if (it == m.variables().end()) {
        return absl::InvalidArgumentError(absl::StrCat(
            "`", QuoteExcerpt(name), "` is not a state variable (the model has ",
            absl::StrJoin(m.variables(), ", "), ")"));
      }
      var = static_cast<size_t>(it - m.variables().begin());
      item = absl::StripAsciiWhitespace(item.substr(eq + 1));
    }
    if (var >= values.size() || given[var] || !absl::SimpleAtoi(item, &values[var])) {
      return absl::InvalidArgumentError(absl::StrCat(
          "`", QuoteExcerpt(text), "`: expected one integer per state variable (",
          absl::StrJoin(m.variables(), ", "), ")"));
    }
    given[var] = true;
  }
  if (std::find(given.begin(), given.end(), false) != given.end()) {
    return absl::InvalidArgumentError(
        absl::StrCat("`", QuoteExcerpt(text), "`: give every state variable (",
                     absl::StrJoin(m.variables(), ", "), ")"));
  }
  return m.FindState(values);
}

MdpBuilder::MdpBuilder(std::vector<std::string> propositions, Options options)
    : options_(std::move(options)) {
  m_.propositions_ = std::move(propositions);
  action_ids_[""] = 0;
}

size_t EstimateMdpBytes(size_t states, size_t choices, size_t transitions,
                        size_t variables) {
  // Counts from hostile headers are clamped first: 2^40 of anything is over any budget
  // and keeps every product below inside 64 bits.
  constexpr size_t kClamp = size_t{1} << 40;
  states = std::min(states, kClamp);
  choices = std::min(choices, kClamp);
  transitions = std::min(transitions, kClamp);
  variables = std::min<size_t>(variables, 64);
  const size_t per_state = sizeof(ChoiceIndex) + sizeof(Label) +
                           (variables > 0 ? sizeof(StateIndex) : 0) +
                           variables * sizeof(int32_t);
  const size_t per_choice = sizeof(uint32_t) + sizeof(StateIndex) + sizeof(uint32_t);
  const size_t per_transition = sizeof(StateIndex) + sizeof(double);
  return states * per_state + choices * per_choice + transitions * per_transition;
}

absl::Status CheckVariableNames(const std::vector<std::string>& names) {
  constexpr size_t kMaxVariables = 64;
  constexpr size_t kMaxNameBytes = 64;
  if (names.size() > kMaxVariables) {
    return absl::InvalidArgumentError(absl::StrCat(
        names.size(), " state variables; at most ", kMaxVariables, " are supported"));
  }
  for (size_t i = 0; i < names.size(); ++i) {
    const std::string& n = names[i];
    const bool identifier =
        !n.empty() && n.size() <= kMaxNameBytes && !absl::ascii_isdigit(n[0]) &&
        std::all_of(n.begin(), n.end(), [](char c) {
          return absl::ascii_isalnum(static_cast<unsigned char>(c)) || c == '_';
        });
    if (!identifier) {
      return absl::InvalidArgumentError(absl::StrCat(
          "state variable `", QuoteExcerpt(n),
          "` is not a name (letters, digits and _, not starting with a digit, at most ",
          kMaxNameBytes, " characters)"));
    }
    for (size_t j = 0; j < i; ++j) {
      if (names[j] == n) {
        return absl::InvalidArgumentError(
            absl::StrCat("state variable `", n, "` is declared twice"));
      }
    }
  }
  return absl::OkStatus();
}

absl::Status CheckMemoryBudget(size_t bytes, size_t budget, absl::string_view what) {
  if (bytes <= budget) return absl::OkStatus();
  constexpr double kMiB = 1 << 20;
  return absl::ResourceExhaustedError(absl::StrFormat(
      "%s needs about %.0f MiB, more than the memory budget of %.0f MiB", what,
      static_cast<double>(bytes) / kMiB, static_cast<double>(budget) / kMiB));
}

absl::Status MdpBuilder::Reserve(size_t states, size_t choices, size_t transitions,
                                 size_t variables, absl::string_view what) {
  if (absl::Status s =
          CheckMemoryBudget(EstimateMdpBytes(states, choices, transitions, variables),
                            options_.max_bytes, what);
      !s.ok()) {
    return s;
  }
  m_.choice_begin_.reserve(states + 1);
  m_.label_.reserve(states);
  m_.transition_begin_.reserve(choices + 1);
  m_.state_of_choice_.reserve(choices);
  m_.action_.reserve(choices);
  m_.successor_.reserve(transitions);
  m_.probability_.reserve(transitions);
  return absl::OkStatus();
}

void MdpBuilder::AddState(Label label) {
  if ((m_.label_.size() & 0xFFF) == 0 && options_.should_stop && !stopped_) {
    stopped_ = options_.should_stop();
  }
  if (!m_.label_.empty())
    m_.choice_begin_.push_back(static_cast<ChoiceIndex>(m_.action_.size()));
  m_.label_.push_back(label);
}

void MdpBuilder::AddChoice(const std::string& action) {
  auto [it, inserted] =
      action_ids_.try_emplace(action, static_cast<uint32_t>(m_.action_names_.size()));
  if (inserted) m_.action_names_.push_back(action);
  AddChoiceById(it->second);
}

void MdpBuilder::SetActionNames(std::vector<std::string> names) {
  action_ids_.clear();
  for (uint32_t i = 0; i < names.size(); ++i) action_ids_.try_emplace(names[i], i);
  m_.action_names_ = std::move(names);
}

void MdpBuilder::AddChoiceById(uint32_t action_id) {
  if (!m_.action_.empty()) {
    m_.transition_begin_.push_back(static_cast<uint32_t>(m_.successor_.size()));
  }
  m_.action_.push_back(action_id);
  m_.state_of_choice_.push_back(static_cast<StateIndex>(m_.label_.size() - 1));
}

void MdpBuilder::AddTransition(StateIndex successor, double probability) {
  m_.successor_.push_back(successor);
  m_.probability_.push_back(probability);
}

void MdpBuilder::AddInitialState(StateIndex s) { m_.initial_.push_back(s); }

void MdpBuilder::RenumberSuccessors(absl::Span<const StateIndex> new_id) {
  for (StateIndex& t : m_.successor_) t = new_id[t];
}

void MdpBuilder::SetLabel(StateIndex s, Label label) { m_.label_[s] = label; }

void MdpBuilder::SetVariables(std::vector<std::string> names) {
  m_.variables_ = std::move(names);
}

void MdpBuilder::SetValuation(StateIndex s, absl::Span<const int32_t> values) {
  const size_t k = m_.variables_.size();
  if (m_.values_.size() < (size_t{s} + 1) * k) {
    m_.values_.resize((size_t{s} + 1) * k);
    has_valuation_.resize(size_t{s} + 1);
  }
  std::copy_n(values.begin(), std::min(k, values.size()), m_.values_.begin() + s * k);
  has_valuation_[s] = values.size() == k;
}

absl::StatusOr<Mdp> MdpBuilder::Build() && {
  if (stopped_) return absl::CancelledError("stopped while building the model");
  Mdp& m = m_;
  if (m.label_.empty()) return absl::InvalidArgumentError("the model has no states");
  // Close the row groups.
  m.choice_begin_.push_back(static_cast<ChoiceIndex>(m.action_.size()));
  m.transition_begin_.push_back(static_cast<uint32_t>(m.successor_.size()));
  if (m.action_.empty()) m.transition_begin_.assign(1, 0);
  const size_t n = m.label_.size();
  for (ChoiceIndex c = 0; c < m.action_.size(); ++c) {
    if (m.action_[c] >= m.action_names_.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("choice ", c, ": unknown action id ", m.action_[c]));
    }
  }
  for (StateIndex s = 0; s < n; ++s) {
    if (m.choice_begin_[s] == m.choice_begin_[s + 1]) {
      return absl::InvalidArgumentError(
          absl::StrCat("state ", s,
                       " has no choice (every state needs at least one; give deadlocks a "
                       "self-loop)"));
    }
    if (!options_.allow_duplicate_actions) {
      for (ChoiceIndex c = m.choice_begin_[s]; c < m.choice_begin_[s + 1]; ++c) {
        for (ChoiceIndex d = m.choice_begin_[s]; d < c; ++d) {
          if (m.action_[c] == m.action_[d]) {
            return absl::InvalidArgumentError(
                absl::StrCat("state ", s, ": choices ", d - m.choice_begin_[s], " and ",
                             c - m.choice_begin_[s], " have the same action name `",
                             m.action(c), "`"));
          }
        }
      }
    }
  }
  for (ChoiceIndex c = 0; c < m.action_.size(); ++c) {
    const StateIndex s = m.state_of_choice_[c];
    const size_t local = c - m.choice_begin_[s];

    if (m.transition_begin_[c] == m.transition_begin_[c + 1]) {
      return absl::InvalidArgumentError(
          absl::StrCat("state ", s, ", choice ", local, ": no transitions"));
    }
    double sum = 0;
    for (size_t t = m.transition_begin_[c]; t < m.transition_begin_[c + 1]; ++t) {
      const double p = m.probability_[t];
      if (!(p > 0 && p <= 1)) {  // also rejects NaN
        return absl::InvalidArgumentError(
            absl::StrCat("state ", s, ", choice ", local, ": probability ", p,
                         " to state ", m.successor_[t], " is not in (0, 1]"));
      }
      if (m.successor_[t] >= n) {
        return absl::InvalidArgumentError(
            absl::StrCat("state ", s, ", choice ", local, ": successor ", m.successor_[t],
                         " is out of range (the model has ", n, " states)"));
      }
      sum += p;
    }
    if (std::abs(sum - 1) > kProbabilityTolerance) {
      return absl::InvalidArgumentError(
          absl::StrCat("state ", s, ", choice ", local, ": probabilities sum to ", sum,
                       ", not 1 (tolerance ", kProbabilityTolerance, ")"));
    }
  }
  if (m.initial_.empty())
    return absl::InvalidArgumentError("the model has no initial state");
  for (StateIndex s : m.initial_) {
    if (s >= n) {
      return absl::InvalidArgumentError(absl::StrCat(
          "initial state ", s, " is out of range (the model has ", n, " states)"));
    }
  }
  const size_t props = m.propositions_.size();
  const Label allowed = props >= 64 ? ~Label{0} : (Label{1} << props) - 1;
  for (StateIndex s = 0; s < n; ++s) {
    if ((m.label_[s] & ~allowed) != 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("state ", s, " carries an undeclared proposition"));
    }
  }
  if (absl::Status s = ValidateValuations(); !s.ok()) return s;
  return std::move(m);
}

absl::Status MdpBuilder::ValidateValuations() {
  const size_t k = m_.variables_.size();
  if (k == 0) return absl::OkStatus();
  const size_t n = m_.label_.size();
  for (size_t i = 0; i < k; ++i) {
    for (size_t j = 0; j < i; ++j) {
      if (m_.variables_[i] == m_.variables_[j]) {
        return absl::InvalidArgumentError(
            absl::StrCat("state variable `", m_.variables_[i], "` is declared twice"));
      }
    }
  }
  has_valuation_.resize(std::max(n, has_valuation_.size()));
  for (StateIndex s = 0; s < has_valuation_.size(); ++s) {
    if (s >= n) {
      return absl::InvalidArgumentError(absl::StrCat(
          "a valuation is given for state ", s, " but the model has ", n, " states"));
    }
    if (!has_valuation_[s]) {
      return absl::InvalidArgumentError(
          absl::StrCat("state ", s, " has no valuation of the ", k, " state variables"));
    }
  }
  // The index FindState searches; equal neighbours in it are duplicate valuations.
  std::vector<StateIndex>& index = m_.by_valuation_;
  index.resize(n);
  for (StateIndex s = 0; s < n; ++s) index[s] = s;
  const Mdp& m = m_;
  std::sort(index.begin(), index.end(), [&m](StateIndex a, StateIndex b) {
    const absl::Span<const int32_t> va = m.valuation(a);
    const absl::Span<const int32_t> vb = m.valuation(b);
    return std::lexicographical_compare(va.begin(), va.end(), vb.begin(), vb.end()) ||
           (va == vb && a < b);
  });
  for (size_t i = 1; i < n; ++i) {
    if (m_.valuation(index[i - 1]) == m_.valuation(index[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat("states ", index[i - 1], " and ", index[i],
                       " have the same valuation ", m_.StateName(index[i])));
    }
  }
  return absl::OkStatus();
}

}  // namespace opportune::mdp
