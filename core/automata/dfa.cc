#include "core/automata/dfa.h"

#include <algorithm>

namespace opportune::automata {

StateId Dfa::Successor(StateId q, Label label) const {
  for (const DfaEdge& e : Edges(q)) {
    for (const Cube& c : Guard(e)) {
      if (c.Matches(label)) return e.target;
    }
  }
  // Unreachable for a complete automaton: the guards of a state cover every letter.
  return q;
}

std::vector<StateId> Dfa::Column(Label label) const {
  std::vector<StateId> column(num_states());
  for (StateId q = 0; q < column.size(); ++q) column[q] = Successor(q, label);
  return column;
}

Label Dfa::LabelOf(absl::Span<const std::string> true_propositions) const {
  Label label = 0;
  for (const std::string& name : true_propositions) {
    auto it = std::find(p_.propositions.begin(), p_.propositions.end(), name);
    if (it != p_.propositions.end()) label |= Label{1} << (it - p_.propositions.begin());
  }
  return label;
}

}  // namespace opportune::automata
