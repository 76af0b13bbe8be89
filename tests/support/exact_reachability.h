// Exact maximal reachability probabilities on small explicit MDPs, in rationals (GMP):
// the oracle of core/planning/max_reachability. Shares no code with core/: its own
// MDP type, its own qualitative precomputation (by definition: fixed points over sets,
// found backwards from the target), and policy iteration with exact linear solves, one
// strongly connected component at a time, successors first, so that chains of 10^5
// components cost their length (and the rationals stay as small as the values are).
//
// A transition may "exit": it reaches the target by itself, whatever its successor
// (the improvement MDP's improving transitions). Probabilities are the doubles the
// algorithm under test reads, converted exactly, each choice's divided by their exact
// sum (a model's doubles sum to 1 only within a tolerance; the distribution meant is
// the normalized one).
#ifndef OPPORTUNE_TESTS_SUPPORT_EXACT_REACHABILITY_H_
#define OPPORTUNE_TESTS_SUPPORT_EXACT_REACHABILITY_H_

#include <gmpxx.h>

#include <cstdint>
#include <vector>

namespace opportune::testing {

struct ExactTransition {
  int successor;
  double probability;
  bool exits = false;
};
struct ExactChoice {
  std::vector<ExactTransition> transitions;
};
struct ExactMdp {
  std::vector<std::vector<ExactChoice>> choices;  // per state
  std::vector<bool> target;                       // per state
  int num_states() const { return static_cast<int>(choices.size()); }
};

// Pmax of reaching a target state or taking an exiting transition, per state.
std::vector<mpq_class> ExactMaxReachability(const ExactMdp& m);
// The probability that the memoryless strategy (a choice index per state; ignored at
// target states; -1 where the state has no choice to play) reaches the target.
std::vector<mpq_class> ExactStrategyValue(const ExactMdp& m,
                                          const std::vector<int>& strategy);

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SUPPORT_EXACT_REACHABILITY_H_
