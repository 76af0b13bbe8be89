#include "core/preferences/preference_export.h"

#include <map>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/automata/bdd.h"
#include "core/util/escape.h"
#include "nlohmann/json.hpp"

namespace opportune::preferences {
namespace {

// Per state: target -> guard text (an irredundant cover of the letters leading there).
std::vector<std::map<StateId, std::string>> GroupedEdges(
    const PreferenceAutomaton& a, const ExplicitPreferenceDfa& dfa) {
  const int num_props = static_cast<int>(a.propositions().size());
  const bool full = dfa.letters.size() == (size_t{1} << num_props);
  std::vector<std::map<StateId, std::string>> out(dfa.num_states);
  for (int q = 0; q < dfa.num_states; ++q) {
    std::map<StateId, std::vector<Label>> letters;
    for (size_t l = 0; l < dfa.letters.size(); ++l) {
      letters[dfa.Next(q, l)].push_back(dfa.letters[l]);
    }
    for (const auto& [target, ls] : letters) {
      if (!full) {
        // Only some letters are known: list them as sets of true propositions.
        std::vector<std::string> sets;
        for (Label l : ls) {
          std::vector<std::string> props;
          for (int p = 0; p < num_props; ++p) {
            if (((l >> p) & 1) != 0) props.push_back(a.propositions()[p]);
          }
          sets.push_back(absl::StrCat("{", absl::StrJoin(props, ","), "}"));
        }
        out[q][target] = absl::StrJoin(sets, " ");
        continue;
      }
      automata::BddManager bdd(num_props, size_t{1} << 22);
      automata::BddManager::Ref guard = automata::BddManager::kFalse;
      const Label all = num_props >= 64 ? ~Label{0} : (Label{1} << num_props) - 1;
      for (Label l : ls) guard = bdd.Or(guard, bdd.CubeBdd(automata::Cube{all, l}));
      const std::vector<automata::Cube> cover = bdd.IrredundantCover(guard);
      out[q][target] = automata::GuardToString(cover.data(), cover.data() + cover.size(),
                                               a.propositions());
    }
  }
  return out;
}

std::string StateLabel(const PreferenceAutomaton& a, const ExplicitPreferenceDfa& dfa,
                       int q) {
  if (dfa.node[q] == kNoNode) return "no node";
  return absl::StrCat("node ", dfa.node[q], " ",
                      NodeLabel(a.order(), a.node(dfa.node[q])));
}

std::vector<std::string> Labels(const PreferenceOrder& order, OutcomeSet set) {
  std::vector<std::string> labels;
  for (int i = 0; i < order.size(); ++i) {
    if (((set >> i) & 1) != 0) labels.push_back(order.outcome(i).Label());
  }
  return labels;
}

}  // namespace

std::string NodeLabel(const PreferenceOrder& order, const PreferenceNode& node) {
  if (node.IsBottom()) return "nothing satisfied";
  return absl::StrCat("{", absl::StrJoin(Labels(order, node.mp), ", "), "}");
}

std::string PreferenceGraphDot(const PreferenceAutomaton& a) {
  std::string out =
      "digraph preferences {\n  rankdir=BT;\n  node [shape=box, style=rounded];\n"
      "  label=\"preference graph: an edge points to the better node\";\n  labelloc=t;\n";
  for (int n = 0; n < a.num_nodes(); ++n) {
    absl::StrAppend(&out, "  n", n, " [label=\"",
                    EscapeQuotes(NodeLabel(a.order(), a.node(n))), "\"];\n");
  }
  for (const auto& [worse, better] : a.GraphEdges()) {
    absl::StrAppend(&out, "  n", worse, " -> n", better, ";\n");
  }
  out += "}\n";
  return out;
}

std::string PreferenceDfaDot(const PreferenceAutomaton& a,
                             const ExplicitPreferenceDfa& dfa) {
  std::string out =
      "digraph preference_dfa {\n  rankdir=LR;\n  node [shape=box, style=rounded];\n"
      "  start [shape=point];\n";
  for (int q = 0; q < dfa.num_states; ++q) {
    absl::StrAppend(&out, "  ", q, " [label=\"", q, "\\n",
                    EscapeQuotes(StateLabel(a, dfa, q)), "\"",
                    dfa.satisfied[q] != 0 ? ", peripheries=2" : "", "];\n");
  }
  absl::StrAppend(&out, "  start -> ", dfa.initial, ";\n");
  const auto edges = GroupedEdges(a, dfa);
  for (int q = 0; q < dfa.num_states; ++q) {
    for (const auto& [target, guard] : edges[q]) {
      absl::StrAppend(&out, "  ", q, " -> ", target, " [label=\"", EscapeQuotes(guard),
                      "\"];\n");
    }
  }
  out += "}\n";
  return out;
}

std::string PreferenceJson(const PreferenceAutomaton& a,
                           const ExplicitPreferenceDfa& expanded,
                           const ExplicitPreferenceDfa& minimized) {
  using nlohmann::json;
  const PreferenceOrder& order = a.order();
  json outcomes = json::array();
  for (int i = 0; i < order.size(); ++i) {
    json better_than = json::array();
    for (int j = 0; j < order.size(); ++j) {
      if (order.Prefers(i, j)) better_than.push_back(j);
    }
    outcomes.push_back({{"id", i},
                        {"label", order.outcome(i).Label()},
                        {"names", order.outcome(i).names},
                        {"formula", order.outcome(i).formula},
                        {"canonical", order.outcome(i).canonical},
                        {"preferred_to", better_than}});
  }
  json nodes = json::array();
  for (int n = 0; n < a.num_nodes(); ++n) {
    nodes.push_back({{"id", n},
                     {"bottom", a.node(n).IsBottom()},
                     {"mp", Labels(order, a.node(n).mp)}});
  }
  json graph = json::array();
  for (const auto& [worse, better] : a.GraphEdges()) {
    graph.push_back({{"from", worse}, {"to", better}});
  }
  json states = json::array();
  const auto edges = GroupedEdges(a, minimized);
  for (int q = 0; q < minimized.num_states; ++q) {
    json out_edges = json::array();
    for (const auto& [target, guard] : edges[q]) {
      out_edges.push_back({{"target", target}, {"guard", guard}});
    }
    states.push_back({{"id", q},
                      {"node", minimized.node[q]},
                      {"final", minimized.satisfied[q] != 0},
                      {"edges", out_edges}});
  }
  json doc = {
      {"hash", order.hash()},
      {"completion", std::string(CompletionName(order.completion()))},
      {"propositions", a.propositions()},
      {"outcomes", outcomes},
      {"nodes", nodes},
      {"graph", graph},
      {"letters", expanded.letters.size()},
      {"states_before_minimization", expanded.num_states},
      {"states", states},
  };
  return doc.dump(2) + "\n";
}

std::string PreferenceSummary(const PreferenceAutomaton& a,
                              const ExplicitPreferenceDfa& expanded,
                              const ExplicitPreferenceDfa& minimized) {
  const PreferenceOrder& order = a.order();
  std::string out =
      absl::StrCat("outcomes (", order.size(), ", indifferent ones merged):\n");
  for (int i = 0; i < order.size(); ++i) {
    absl::StrAppend(&out, "  ", order.outcome(i).Label(), " = ", order.outcome(i).formula,
                    "\n");
  }
  out += "strict preference (transitively closed):\n";
  for (int i = 0; i < order.size(); ++i) {
    for (int j = 0; j < order.size(); ++j) {
      if (order.Prefers(i, j)) {
        absl::StrAppend(&out, "  ", order.outcome(i).Label(), " > ",
                        order.outcome(j).Label(), "\n");
      }
    }
  }
  absl::StrAppend(&out, "completion: ", CompletionName(order.completion()), "\n");
  absl::StrAppend(&out, "hash: ", order.hash(), "\n");
  size_t final_states = 0;
  for (OutcomeSet s : expanded.satisfied) final_states += s != 0 ? 1 : 0;
  const size_t all = size_t{1} << a.propositions().size();
  absl::StrAppend(&out, "automaton over ", expanded.letters.size(),
                  expanded.letters.size() == all ? " letters (the full alphabet)"
                                                 : " letters (those in use)",
                  ": ", expanded.num_states, " reachable states (", final_states,
                  " final), ", minimized.num_states, " after minimization\n");
  absl::StrAppend(&out, "preference graph: ", a.num_nodes(), " nodes\n");
  for (int n = 0; n < a.num_nodes(); ++n) {
    absl::StrAppend(&out, "  node ", n, ": ", NodeLabel(order, a.node(n)), "\n");
  }
  const auto edges = a.GraphEdges();
  absl::StrAppend(&out, "  ", edges.size(), " edges (worse -> better):\n");
  for (const auto& [worse, better] : edges) {
    absl::StrAppend(&out, "    ", NodeLabel(order, a.node(worse)), " -> ",
                    NodeLabel(order, a.node(better)), "\n");
  }
  return out;
}

absl::StatusOr<PreferenceView> ViewPreference(const PreferenceAutomaton& automaton,
                                              size_t max_transitions) {
  PreferenceView view;
  view.automaton = automaton.Fresh();
  absl::StatusOr<std::vector<Label>> letters = AllLetters(*view.automaton);
  if (!letters.ok()) return letters.status();
  absl::StatusOr<ExplicitPreferenceDfa> expanded =
      Expand(*view.automaton, *std::move(letters), max_transitions);
  if (!expanded.ok()) return expanded.status();
  view.expanded = *std::move(expanded);
  view.minimized = MinimizeMoore(view.expanded);
  return view;
}

std::string Render(const PreferenceView& view, PreferenceFormat format) {
  const PreferenceAutomaton& a = *view.automaton;
  switch (format) {
    case PreferenceFormat::kSummary:
      return PreferenceSummary(a, view.expanded, view.minimized);
    case PreferenceFormat::kAutomatonDot:
      return PreferenceDfaDot(a, view.minimized);
    case PreferenceFormat::kGraphDot:
      return PreferenceGraphDot(a);
    case PreferenceFormat::kJson:
      return PreferenceJson(a, view.expanded, view.minimized);
  }
  return "";
}

std::vector<std::string> NodeLabels(const PreferenceView& view) {
  const PreferenceAutomaton& a = *view.automaton;
  std::vector<std::string> labels;
  labels.reserve(static_cast<size_t>(a.num_nodes()));
  for (int n = 0; n < a.num_nodes(); ++n)
    labels.push_back(NodeLabel(a.order(), a.node(n)));
  return labels;
}

}  // namespace opportune::preferences
