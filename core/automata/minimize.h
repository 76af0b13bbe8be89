// Minimization of a residual automaton into the final Dfa.
#ifndef OPPORTUNE_CORE_AUTOMATA_MINIMIZE_H_
#define OPPORTUNE_CORE_AUTOMATA_MINIMIZE_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/automata/dfa.h"
#include "core/automata/residual_automaton.h"
#include "core/automata/translate.h"

namespace opportune::automata {

// Moore-style partition refinement. The signature of a state in a round is its class
// and the canonical multi-terminal BDD of its successor function (letter -> class of
// successor), built by reducing the proposition part of its step BDD with the frontier
// nodes replaced by their classes; canonical form makes "same function of the letter"
// an integer comparison, and memoization per BDD node shares the work between states.
// Only states reachable from the initial one exist, so the quotient is the minimal DFA.
// States are numbered breadth-first from the initial state (which is state 0); the
// edges of a state are sorted by target, one per target, with an irredundant cover of
// its guard. `rounds` (if not null) receives the number of refinement rounds.
absl::StatusOr<Dfa> MinimizeResiduals(const ResidualAutomaton& residuals,
                                      std::string formula,
                                      std::vector<std::string> propositions,
                                      const TranslateOptions& options, size_t* rounds);

}  // namespace opportune::automata

#endif  // OPPORTUNE_CORE_AUTOMATA_MINIMIZE_H_
