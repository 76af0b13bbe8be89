// The automaton of residuals (formula progressions) before minimization: the hand-off
// from translate.cc to minimize.cc.
//
// Each state q is a residual formula, a monotone Boolean function of the formula's
// "atoms" (the temporal subformulas that can outlive a step), kept as a BDD node so
// that propositionally equal residuals are one state. step[q] is a BDD over the letter's
// propositions (variables 0 .. num_props-1, the top of the order) and the atoms: for a
// letter, following it through the proposition variables ends at a frontier node (a
// node over atoms only, or a terminal), which is the residual after that letter, and
// so a state. Letters are never enumerated: one step BDD covers the whole alphabet.
#ifndef OPPORTUNE_CORE_AUTOMATA_RESIDUAL_AUTOMATON_H_
#define OPPORTUNE_CORE_AUTOMATA_RESIDUAL_AUTOMATON_H_

#include <limits>
#include <memory>
#include <vector>

#include "core/automata/bdd.h"
#include "core/automata/dfa.h"

namespace opportune::automata {

inline constexpr StateId kNoState = std::numeric_limits<StateId>::max();

struct ResidualAutomaton {
  std::unique_ptr<BddManager> bdd;
  int num_props = 0;
  StateId initial = 0;
  std::vector<BddManager::Ref> step;   // per state
  std::vector<StateId> state_of_node;  // BDD node -> state, kNoState if not a residual
  // A residual is valid (every infinite word satisfies it) iff every path from it
  // reaches the residual `true`; exactly these states accept (good prefixes).
  std::vector<bool> accepting;

  StateId StateOf(BddManager::Ref node) const { return state_of_node[node]; }
  bool IsFrontier(BddManager::Ref node) const { return bdd->VarOf(node) >= num_props; }
};

}  // namespace opportune::automata

#endif  // OPPORTUNE_CORE_AUTOMATA_RESIDUAL_AUTOMATON_H_
