// Exports of a Dfa: HOA v1 (for Spot's autfilt and other omega-automata tools), DOT
// (Graphviz) and JSON (the service's and the tests' machine-readable form).
#ifndef OPPORTUNE_CORE_AUTOMATA_DFA_EXPORT_H_
#define OPPORTUNE_CORE_AUTOMATA_DFA_EXPORT_H_

#include <string>

#include "core/automata/dfa.h"

namespace opportune::automata {

// HOA v1 with state-based Buchi acceptance on the accepting sink. Because the sink is
// absorbing, the infinite words it accepts are exactly those with a good prefix; the
// header declares `deterministic complete terminal`.
std::string ToHoa(const Dfa& dfa);

// Graphviz digraph: accepting states as double circles, guards as edge labels.
std::string ToDot(const Dfa& dfa);

// {"formula", "propositions", "initial", "num_states", "num_edges", "states": [{"id",
// "accepting", "edges": [{"target", "guard", "cubes": [{"true": [...], "false":
// [...]}]}]}]}; documented in docs/formats.md.
std::string ToJson(const Dfa& dfa);

// A few lines for people: sizes and the transition table.
std::string ToSummary(const Dfa& dfa);

}  // namespace opportune::automata

#endif  // OPPORTUNE_CORE_AUTOMATA_DFA_EXPORT_H_
