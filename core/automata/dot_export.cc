#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/automata/dfa_export.h"
#include "core/util/escape.h"

namespace opportune::automata {
std::string ToDot(const Dfa& dfa) {
  std::string out = "digraph dfa {\n  rankdir=LR;\n";
  absl::StrAppend(&out, "  label=\"", EscapeQuotes(dfa.formula()),
                  "\";\n  labelloc=t;\n");
  out += "  node [shape=circle];\n  start [shape=point];\n";
  for (StateId q = 0; q < static_cast<StateId>(dfa.num_states()); ++q) {
    absl::StrAppend(&out, "  ", q,
                    dfa.IsAccepting(q) ? " [shape=doublecircle];\n" : ";\n");
  }
  absl::StrAppend(&out, "  start -> ", dfa.initial(), ";\n");
  for (StateId q = 0; q < static_cast<StateId>(dfa.num_states()); ++q) {
    for (const DfaEdge& e : dfa.Edges(q)) {
      absl::StrAppend(&out, "  ", q, " -> ", e.target, " [label=\"",
                      EscapeQuotes(dfa.GuardText(e)), "\"];\n");
    }
  }
  out += "}\n";
  return out;
}

std::string ToSummary(const Dfa& dfa) {
  size_t accepting = 0;
  for (StateId q = 0; q < static_cast<StateId>(dfa.num_states()); ++q) {
    accepting += dfa.IsAccepting(q) ? 1 : 0;
  }
  std::string out = absl::StrCat("formula:      ", dfa.formula(), "\n");
  absl::StrAppend(&out, "propositions: ", dfa.propositions().size(), " (",
                  absl::StrJoin(dfa.propositions(), ", "), ")\n");
  absl::StrAppend(&out, "states:       ", dfa.num_states(), " (", accepting,
                  " accepting, initial ", dfa.initial(), ")\n");
  absl::StrAppend(&out, "edges:        ", dfa.num_edges(), " (", dfa.num_cubes(),
                  " guard cubes)\n");
  constexpr int kMaxListed = 64;
  for (StateId q = 0; q < static_cast<StateId>(dfa.num_states()) && q < kMaxListed; ++q) {
    absl::StrAppend(&out, "  ", q, q == dfa.initial() ? " (initial)" : "",
                    dfa.IsAccepting(q) ? " (accepting)" : "", ":\n");
    for (const DfaEdge& e : dfa.Edges(q)) {
      absl::StrAppend(&out, "    -> ", e.target, " on ", dfa.GuardText(e), "\n");
    }
  }
  if (dfa.num_states() > kMaxListed) {
    absl::StrAppend(&out, "  ... ", dfa.num_states() - kMaxListed,
                    " more states (use --format json, dot or hoa for all)\n");
  }
  return out;
}

}  // namespace opportune::automata
