#include <string>

#include "absl/strings/str_cat.h"
#include "core/automata/dfa_export.h"
#include "core/util/escape.h"

namespace opportune::automata {
namespace {

std::string Quoted(absl::string_view s) {
  return absl::StrCat("\"", EscapeQuotes(s), "\"");
}

// HOA label syntax: proposition numbers, `!`, `&`, `|`, `t`.
std::string HoaGuard(absl::Span<const Cube> cubes, size_t num_props) {
  std::string out;
  for (size_t k = 0; k < cubes.size(); ++k) {
    if (k > 0) out += " | ";
    if (cubes[k].care == 0) {
      out += 't';
      continue;
    }
    bool first = true;
    for (size_t i = 0; i < num_props; ++i) {
      const Label bit = Label{1} << i;
      if ((cubes[k].care & bit) == 0) continue;
      if (!first) out += '&';
      first = false;
      if ((cubes[k].value & bit) == 0) out += '!';
      absl::StrAppend(&out, i);
    }
  }
  return out;
}

}  // namespace

std::string ToHoa(const Dfa& dfa) {
  std::string out = "HOA: v1\n";
  absl::StrAppend(&out, "name: ", Quoted(dfa.formula()), "\n");
  absl::StrAppend(&out, "States: ", dfa.num_states(), "\n");
  absl::StrAppend(&out, "Start: ", dfa.initial(), "\n");
  absl::StrAppend(&out, "AP: ", dfa.propositions().size());
  for (const std::string& p : dfa.propositions()) absl::StrAppend(&out, " ", Quoted(p));
  out += "\nacc-name: Buchi\nAcceptance: 1 Inf(0)\n";
  out +=
      "properties: trans-labels explicit-labels state-acc deterministic complete "
      "terminal\n";
  out += "--BODY--\n";
  for (StateId q = 0; q < static_cast<StateId>(dfa.num_states()); ++q) {
    absl::StrAppend(&out, "State: ", q, dfa.IsAccepting(q) ? " {0}" : "", "\n");
    for (const DfaEdge& e : dfa.Edges(q)) {
      absl::StrAppend(&out, "[", HoaGuard(dfa.Guard(e), dfa.propositions().size()), "] ",
                      e.target, "\n");
    }
  }
  out += "--END--\n";
  return out;
}

}  // namespace opportune::automata
