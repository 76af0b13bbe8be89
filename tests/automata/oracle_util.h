// Helpers shared by the automata oracle tests: running a Dfa on the oracle's letters.
#ifndef OPPORTUNE_TESTS_AUTOMATA_ORACLE_UTIL_H_
#define OPPORTUNE_TESTS_AUTOMATA_ORACLE_UTIL_H_

#include <set>
#include <string>
#include <vector>

#include "core/automata/dfa.h"
#include "tests/support/lasso.h"

namespace opportune::testing {

// The Dfa's label bit of each oracle proposition (0 if the formula does not use it).
inline std::vector<automata::Label> BitsOf(const automata::Dfa& dfa,
                                           const std::vector<std::string>& names) {
  std::vector<automata::Label> bits;
  for (const std::string& n : names) {
    bits.push_back(dfa.LabelOf(std::vector<std::string>{n}));
  }
  return bits;
}

inline automata::Label ToLabel(Letter l, const std::vector<automata::Label>& bits) {
  automata::Label x = 0;
  for (size_t i = 0; i < bits.size(); ++i) {
    if ((l >> i) & 1) x |= bits[i];
  }
  return x;
}

// Whether the DFA accepts some prefix of stem.loop^k: run the stem, then the loop until
// the state at the start of a loop iteration repeats.
inline bool AcceptsSomePrefix(const automata::Dfa& dfa, const Lasso& w,
                              const std::vector<automata::Label>& bits) {
  automata::StateId q = dfa.initial();
  if (dfa.IsAccepting(q)) return true;
  for (Letter l : w.stem) {
    q = dfa.Successor(q, ToLabel(l, bits));
    if (dfa.IsAccepting(q)) return true;
  }
  std::set<automata::StateId> seen;
  while (seen.insert(q).second) {
    for (Letter l : w.loop) {
      q = dfa.Successor(q, ToLabel(l, bits));
      if (dfa.IsAccepting(q)) return true;
    }
  }
  return false;
}

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_AUTOMATA_ORACLE_UTIL_H_
