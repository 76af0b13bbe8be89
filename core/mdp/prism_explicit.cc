#include "core/mdp/prism_explicit.h"

#include <array>
#include <charconv>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/types/span.h"
#include "core/mdp/line_reader.h"
#include "core/mdp/number_token.h"
#include "core/util/bounded_text.h"

namespace opportune::mdp {
namespace {

absl::Status At(const LineReader& r, absl::string_view what) {
  return absl::InvalidArgumentError(
      absl::StrCat(r.name(), ":", r.line_number(), ": ", what));
}

// The next line that is neither blank nor a # comment.
absl::StatusOr<bool> NextContent(LineReader& r, absl::string_view& line) {
  while (true) {
    absl::StatusOr<bool> more = r.Next(line);
    if (!more.ok() || !*more) return more;
    line = absl::StripAsciiWhitespace(line);
    if (!line.empty() && line[0] != '#') return true;
  }
}

// A "state: rest" line of a label or state file: the state (checked against the
// model's size) and what follows the colon. `form` is the expected form, for errors.
absl::Status SplitStateLine(const LineReader& r, absl::string_view line,
                            size_t num_states, absl::string_view form, StateIndex& s,
                            absl::string_view& rest) {
  const size_t colon = line.find(':');
  if (colon == absl::string_view::npos || !ParseNumberToken(line.substr(0, colon), s)) {
    return At(r, absl::StrCat("expected `", QuoteExcerpt(form), "` but found `",
                              QuoteExcerpt(line), "`"));
  }
  if (s >= num_states) {
    return At(r, absl::StrCat("state ", s, " is out of range (the model has ", num_states,
                              " states)"));
  }
  rest = line.substr(colon + 1);
  return absl::OkStatus();
}

struct Labels {
  std::vector<std::string> names;
  std::vector<Label> of_state;  // bit i: label i holds
};

absl::StatusOr<Labels> ReadLabels(LineReader& r, size_t num_states) {
  Labels labels;
  labels.of_state.resize(num_states);
  absl::string_view line;
  absl::StatusOr<bool> more = NextContent(r, line);
  if (!more.ok()) return more.status();
  if (!*more) return At(r, R"(empty label file: expected `0="init" 1="..."`)");
  // 0="init" 1="deadlock" ...
  for (absl::string_view item : absl::StrSplit(line, ' ', absl::SkipEmpty())) {
    const size_t eq = item.find('=');
    int index = -1;
    if (eq == absl::string_view::npos || !ParseNumberToken(item.substr(0, eq), index) ||
        index != static_cast<int>(labels.names.size()) || item.size() < eq + 3 ||
        item[eq + 1] != '"' || item.back() != '"') {
      return At(r, absl::StrCat("expected `", labels.names.size(),
                                "=\"name\"` but found `", QuoteExcerpt(item), "`"));
    }
    labels.names.emplace_back(item.substr(eq + 2, item.size() - eq - 3));
  }
  if (labels.names.size() > 64) {
    return At(r, absl::StrCat(labels.names.size(), " labels; at most 64 are supported"));
  }
  while (true) {
    more = NextContent(r, line);
    if (!more.ok()) return more.status();
    if (!*more) break;
    StateIndex s = 0;
    absl::string_view rest;
    if (absl::Status st =
            SplitStateLine(r, line, num_states, "state: label ...", s, rest);
        !st.ok()) {
      return st;
    }
    for (absl::string_view item : absl::StrSplit(rest, ' ', absl::SkipEmpty())) {
      int index = -1;
      if (!ParseNumberToken(item, index) || index < 0 ||
          index >= static_cast<int>(labels.names.size())) {
        return At(r, absl::StrCat("unknown label `", QuoteExcerpt(item),
                                  "` (the header declares ", labels.names.size(), ")"));
      }
      labels.of_state[s] |= Label{1} << index;
    }
  }
  return labels;
}

// .sta: "(x,y,b)", then "state:(v1,v2,v3)" for every state; booleans read as 1/0.
absl::Status ReadStates(LineReader& r, size_t num_states, size_t num_choices,
                        size_t num_transitions, size_t max_bytes, MdpBuilder& builder) {
  absl::string_view line;
  absl::StatusOr<bool> more = NextContent(r, line);
  if (!more.ok()) return more.status();
  if (!*more) return At(r, "empty state file: expected `(var1,var2,...)`");
  auto tuple = [](absl::string_view text, std::vector<absl::string_view>& out) {
    if (text.size() < 2 || text.front() != '(' || text.back() != ')') return false;
    out = absl::StrSplit(text.substr(1, text.size() - 2), ',');
    return true;
  };
  std::vector<absl::string_view> items;
  if (!tuple(line, items) || items.empty() || items[0].empty()) {
    return At(r, absl::StrCat("expected `(var1,var2,...)` but found `",
                              QuoteExcerpt(line), "`"));
  }
  std::vector<std::string> names(items.begin(), items.end());
  if (absl::Status s = CheckVariableNames(names); !s.ok()) return At(r, s.message());
  if (absl::Status s = CheckMemoryBudget(
          EstimateMdpBytes(num_states, num_choices, num_transitions, names.size()) +
              num_states * sizeof(Label),
          max_bytes, absl::StrCat(r.name(), ": the model with its valuations"));
      !s.ok()) {
    return s;
  }
  builder.SetVariables(std::move(names));
  const size_t k = items.size();
  std::vector<int32_t> values(k);
  std::vector<bool> seen(num_states);
  while (true) {
    more = NextContent(r, line);
    if (!more.ok()) return more.status();
    if (!*more) break;
    StateIndex s = 0;
    absl::string_view rest;
    if (absl::Status st =
            SplitStateLine(r, line, num_states, "state:(value,...)", s, rest);
        !st.ok()) {
      return st;
    }
    if (!tuple(rest, items)) {
      return At(r, absl::StrCat("expected `state:(value,...)` but found `",
                                QuoteExcerpt(line), "`"));
    }
    if (seen[s]) return At(r, absl::StrCat("state ", s, " is listed twice"));
    seen[s] = true;
    if (items.size() != k) {
      return At(r, absl::StrCat("state ", s, " has ", items.size(), " values for ", k,
                                " variables"));
    }
    for (size_t i = 0; i < k; ++i) {
      if (items[i] == "true" || items[i] == "false") {
        values[i] = items[i] == "true" ? 1 : 0;
      } else if (!ParseNumberToken(items[i], values[i])) {
        return At(r, absl::StrCat("value `", QuoteExcerpt(items[i]), "` of state ", s,
                                  " is not an integer or a boolean"));
      }
    }
    builder.SetValuation(s, values);
  }
  for (size_t s = 0; s < num_states; ++s) {
    if (!seen[s]) {
      return absl::InvalidArgumentError(
          absl::StrCat(r.name(), ": state ", s, " has no line (every state needs one)"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Mdp> Read(LineReader& tra, LineReader& lab, LineReader* sta,
                         size_t max_bytes) {
  absl::string_view line;
  absl::StatusOr<bool> more = NextContent(tra, line);
  if (!more.ok()) return more.status();
  if (!*more)
    return At(tra, "empty transition file: expected `states choices transitions`");
  std::vector<absl::string_view> header = absl::StrSplit(line, ' ', absl::SkipEmpty());
  std::array<size_t, 3> counts{};
  if (header.size() != 3 || !ParseNumberToken(header[0], counts[0]) ||
      !ParseNumberToken(header[1], counts[1]) ||
      !ParseNumberToken(header[2], counts[2])) {
    return At(tra, absl::StrCat("expected `states choices transitions` but found `",
                                QuoteExcerpt(line), "`"));
  }
  const auto [num_states, num_choices, num_transitions] =
      std::tuple(counts[0], counts[1], counts[2]);
  // The counts drive allocation: they must be consistent (every state has a choice,
  // every choice a transition) and affordable before anything is allocated.
  if (num_states == 0 || num_states > (size_t{1} << 31) ||
      num_choices > (size_t{1} << 32) - 1 || num_transitions > (size_t{1} << 31)) {
    return At(tra, absl::StrCat("the header's counts (", num_states, " states, ",
                                num_choices, " choices, ", num_transitions,
                                " transitions) are out of range"));
  }
  if (num_choices < num_states || num_transitions < num_choices) {
    return At(tra, absl::StrCat("the header announces ", num_states, " states, ",
                                num_choices, " choices and ", num_transitions,
                                " transitions; every state needs a choice and every "
                                "choice a transition"));
  }
  MdpBuilder::Options options;
  options.allow_duplicate_actions = true;
  options.max_bytes = max_bytes;
  // The model and the label bitsets read beside it; a state file's valuations are
  // checked once its header says how many variables it has (ReadStates).
  if (absl::Status s = CheckMemoryBudget(
          EstimateMdpBytes(num_states, num_choices, num_transitions, 0) +
              num_states * sizeof(Label),
          max_bytes, absl::StrCat(tra.name(), ": the model its header announces"));
      !s.ok()) {
    return s;
  }
  absl::StatusOr<Labels> labels = ReadLabels(lab, num_states);
  if (!labels.ok()) return labels.status();

  MdpBuilder builder(labels->names, options);
  if (absl::Status s =
          builder.Reserve(num_states, num_choices, num_transitions, 0, tra.name());
      !s.ok()) {
    return s;
  }
  if (sta != nullptr) {
    if (absl::Status s = ReadStates(*sta, num_states, num_choices, num_transitions,
                                    max_bytes, builder);
        !s.ok()) {
      return s;
    }
  }
  auto label_of = [&](size_t s) { return labels->of_state[s]; };
  size_t states = 0;
  size_t choices = 0;
  size_t transitions = 0;
  int64_t current_state = -1;
  int64_t current_choice = -1;
  while (true) {
    more = NextContent(tra, line);
    if (!more.ok()) return more.status();
    if (!*more) break;
    // At most 5 fields; a sixth means the line is malformed. No allocation per line.
    std::array<absl::string_view, 6> fields;
    size_t count = 0;
    for (absl::string_view field : absl::StrSplit(line, ' ', absl::SkipEmpty())) {
      fields[count++] = field;
      if (count == fields.size()) break;
    }
    const absl::Span<const absl::string_view> f(fields.data(), count);
    StateIndex source = 0;
    int64_t choice = 0;
    StateIndex target = 0;
    double p = 0;
    if ((f.size() != 4 && f.size() != 5) || !ParseNumberToken(f[0], source) ||
        !ParseNumberToken(f[1], choice) || !ParseNumberToken(f[2], target) ||
        !ParseNumberToken(f[3], p)) {
      return At(tra,
                absl::StrCat("expected `source choice target probability [action]` but "
                             "found `",
                             QuoteExcerpt(line), "`"));
    }
    if (source >= num_states || target >= num_states) {
      return At(tra, absl::StrCat("state ", source >= num_states ? source : target,
                                  " is out of range (the header says ", num_states,
                                  " states)"));
    }
    if (source < current_state || (source == current_state && choice < current_choice)) {
      return At(tra, "transitions are not sorted by source and choice");
    }
    while (current_state <
           static_cast<int64_t>(source)) {  // states without lines fail later
      ++current_state;
      builder.AddState(label_of(current_state));
      ++states;
      current_choice = -1;
    }
    if (choice != current_choice) {
      if (choice != current_choice + 1) {
        return At(tra,
                  absl::StrCat("state ", source, ": choice ", choice, " follows choice ",
                               current_choice, " (choices are numbered 0, 1, ...)"));
      }
      builder.AddChoice(f.size() == 5 ? std::string(f[4]) : "");
      current_choice = choice;
      ++choices;
    }
    if (!(p > 0 && p <= 1)) {
      return At(tra, absl::StrCat("probability ", f[3], " is not in (0, 1]"));
    }
    builder.AddTransition(target, p);
    ++transitions;
  }
  while (current_state + 1 < static_cast<int64_t>(num_states)) {
    ++current_state;
    builder.AddState(label_of(current_state));
    ++states;
  }
  if (choices != num_choices || transitions != num_transitions) {
    return absl::InvalidArgumentError(absl::StrCat(
        tra.name(), ": the header announces ", num_choices, " choices and ",
        num_transitions, " transitions, the file has ", choices, " and ", transitions));
  }
  for (int i = 0; i < static_cast<int>(labels->names.size()); ++i) {
    if (labels->names[i] != "init") continue;
    for (size_t s = 0; s < num_states; ++s) {
      if (((labels->of_state[s] >> i) & 1) != 0) {
        builder.AddInitialState(static_cast<StateIndex>(s));
      }
    }
  }
  absl::StatusOr<Mdp> mdp = std::move(builder).Build();
  if (!mdp.ok()) {  // keeps the code: CANCELLED stays CANCELLED
    return absl::Status(mdp.status().code(),
                        absl::StrCat(tra.name(), ": ", mdp.status().message()));
  }
  return mdp;
}

}  // namespace

absl::StatusOr<Mdp> ReadPrismExplicit(const std::string& tra_path,
                                      const std::string& lab_path,
                                      const std::string& sta_path, size_t max_bytes) {
  absl::StatusOr<std::unique_ptr<LineReader>> tra = LineReader::Open(tra_path);
  if (!tra.ok()) return tra.status();
  absl::StatusOr<std::unique_ptr<LineReader>> lab = LineReader::Open(lab_path);
  if (!lab.ok()) return lab.status();
  std::unique_ptr<LineReader> sta;
  if (!sta_path.empty()) {
    absl::StatusOr<std::unique_ptr<LineReader>> opened = LineReader::Open(sta_path);
    if (!opened.ok()) return opened.status();
    sta = *std::move(opened);
  }
  return Read(**tra, **lab, sta.get(), max_bytes);
}

absl::StatusOr<Mdp> ParsePrismExplicit(const std::string& tra_text,
                                       const std::string& lab_text,
                                       const std::string& sta_text,
                                       const std::function<bool()>& should_stop,
                                       size_t max_bytes) {
  std::unique_ptr<LineReader> tra = LineReader::FromString(tra_text, "model.tra");
  std::unique_ptr<LineReader> lab = LineReader::FromString(lab_text, "model.lab");
  std::unique_ptr<LineReader> sta;
  if (!sta_text.empty()) sta = LineReader::FromString(sta_text, "model.sta");
  tra->set_should_stop(should_stop);
  lab->set_should_stop(should_stop);
  if (sta != nullptr) sta->set_should_stop(should_stop);
  return Read(*tra, *lab, sta.get(), max_bytes);
}

PrismFiles MdpToPrismExplicit(const Mdp& m) {
  PrismFiles files;
  const int init = m.proposition_index("init");
  files.tra =
      absl::StrCat(m.num_states(), " ", m.num_choices(), " ", m.num_transitions(), "\n");
  for (StateIndex s = 0; s < m.num_states(); ++s) {
    for (ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
      for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
        absl::StrAppend(&files.tra, s, " ", c - m.choice_begin(s), " ", m.successor(t),
                        " ", absl::StrFormat("%.17g", m.probability(t)));
        if (!m.action(c).empty()) absl::StrAppend(&files.tra, " ", m.action(c));
        files.tra += '\n';
      }
    }
  }
  // Label 0 is "init" and says which states are initial; a proposition of that name
  // is folded into it (PRISM's own exports have init == the initial states).
  files.lab = "0=\"init\"";
  std::vector<int> number(m.propositions().size(), 0);
  int next = 1;
  for (size_t p = 0; p < m.propositions().size(); ++p) {
    if (static_cast<int>(p) == init) continue;
    number[p] = next++;
    absl::StrAppend(&files.lab, " ", number[p], "=\"", m.propositions()[p], "\"");
  }
  files.lab += '\n';
  std::vector<bool> initial(m.num_states());
  for (StateIndex s : m.initial_states()) initial[s] = true;
  for (StateIndex s = 0; s < m.num_states(); ++s) {
    std::string items = initial[s] ? " 0" : "";
    for (size_t p = 0; p < m.propositions().size(); ++p) {
      if (static_cast<int>(p) != init && ((m.label(s) >> p) & 1) != 0) {
        absl::StrAppend(&items, " ", number[p]);
      }
    }
    if (!items.empty()) absl::StrAppend(&files.lab, s, ":", items, "\n");
  }
  if (!m.variables().empty()) {
    files.sta = absl::StrCat("(", absl::StrJoin(m.variables(), ","), ")\n");
    for (StateIndex s = 0; s < m.num_states(); ++s) {
      absl::StrAppend(&files.sta, s, ":(", absl::StrJoin(m.valuation(s), ","), ")\n");
    }
  }
  return files;
}

}  // namespace opportune::mdp
