#include <string>

#include "absl/strings/str_cat.h"
#include "core/automata/dfa_export.h"
#include "core/util/json_string.h"

namespace opportune::automata {

// Written as it goes, compact: time and memory linear in the output (a JSON DOM of a
// 16,000-state automaton took 1.9 GB, and pretty-printing made it 15 times its HOA).
std::string ToJson(const Dfa& dfa) {
  const std::vector<std::string>& props = dfa.propositions();
  std::string out = "{\"formula\":";
  AppendJsonString(dfa.formula(), out);
  out += ",\"propositions\":[";
  for (size_t i = 0; i < props.size(); ++i) {
    if (i > 0) out += ',';
    AppendJsonString(props[i], out);
  }
  absl::StrAppend(&out, "],\"initial\":", dfa.initial(),
                  ",\"num_states\":", dfa.num_states(),
                  ",\"num_edges\":", dfa.num_edges(), ",\"states\":[");
  for (StateId q = 0; q < static_cast<StateId>(dfa.num_states()); ++q) {
    absl::StrAppend(&out, q > 0 ? "," : "", "\n{\"id\":", q,
                    ",\"accepting\":", dfa.IsAccepting(q) ? "true" : "false",
                    ",\"edges\":[");
    bool first_edge = true;
    for (const DfaEdge& e : dfa.Edges(q)) {
      absl::StrAppend(&out, first_edge ? "" : ",", "{\"target\":", e.target,
                      ",\"guard\":");
      first_edge = false;
      AppendJsonString(dfa.GuardText(e), out);
      out += ",\"cubes\":[";
      bool first_cube = true;
      for (const Cube& c : dfa.Guard(e)) {
        out += first_cube ? "{" : ",{";
        first_cube = false;
        for (const bool polarity : {true, false}) {
          out += polarity ? "\"true\":[" : ",\"false\":[";
          bool first = true;
          for (size_t i = 0; i < props.size(); ++i) {
            const Label bit = Label{1} << i;
            if ((c.care & bit) == 0 || ((c.value & bit) != 0) != polarity) continue;
            if (!first) out += ',';
            first = false;
            AppendJsonString(props[i], out);
          }
          out += ']';
        }
        out += '}';
      }
      out += "]}";
    }
    out += "]}";
  }
  out += "]}\n";
  return out;
}

}  // namespace opportune::automata
