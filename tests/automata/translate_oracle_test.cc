// Oracle tests of scLTL -> DFA against LTL semantics evaluated directly on lasso
// words (tests/support/lasso.h), which shares no code with the translator.
#include <deque>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "core/automata/dfa.h"
#include "core/automata/translate.h"
#include "gtest/gtest.h"
#include "tests/automata/oracle_util.h"
#include "tests/support/lasso.h"
#include "tests/support/random_formula.h"

namespace opportune::testing {
namespace {

using automata::Dfa;
using automata::Label;
using automata::StateId;

struct Case {
  TFormula formula;
  std::string text;
  std::vector<std::string> names;  // DFA proposition names of the oracle's propositions
  int num_props;
};

// Random formula over 1-3 propositions, printed in one of the three styles; the third
// proposition is sometimes the quoted name "F" (a proposition that collides with the
// eventually keyword, as region F does in the paper).
Case RandomCase(std::mt19937_64& rng) {
  Case c;
  c.num_props = std::uniform_int_distribution<int>(1, 3)(rng);
  c.formula = RandomScLtl(rng, c.num_props, 12);
  const bool quoted_f = std::uniform_int_distribution<int>(0, 3)(rng) == 0;
  std::vector<std::string> printed = {"a", "b", quoted_f ? "\"F\"" : "c"};
  c.names = {"a", "b", quoted_f ? "F" : "c"};
  c.text = Print(c.formula, printed, std::uniform_int_distribution<int>(0, 2)(rng));
  return c;
}

TEST(TranslateOracle, DfaAcceptsAPrefixExactlyOfTheLassosThatSatisfy) {
  std::mt19937_64 rng(20261214);
  constexpr int kFormulas = 6000;
  constexpr int kLassosPerFormula = 16;
  int satisfied = 0;
  int violated = 0;
  int failures = 0;
  for (int i = 0; i < kFormulas && failures < 5; ++i) {
    const Case c = RandomCase(rng);
    absl::StatusOr<Dfa> dfa = automata::TranslateScLtl(c.text);
    ASSERT_TRUE(dfa.ok()) << c.text << "\n" << dfa.status();
    const std::vector<Label> bits = BitsOf(*dfa, c.names);
    for (int k = 0; k < kLassosPerFormula; ++k) {
      const Lasso w = RandomLasso(rng, c.num_props, 4, 4);
      const bool expected = Satisfies(c.formula, w);
      (expected ? satisfied : violated)++;
      if (AcceptsSomePrefix(*dfa, w, bits) != expected) {
        ++failures;
        ADD_FAILURE() << "formula " << c.text << " (NNF " << dfa->formula()
                      << "), lasso stem " << ::testing::PrintToString(w.stem) << " loop "
                      << ::testing::PrintToString(w.loop) << ": oracle says " << expected;
        break;
      }
    }
  }
  // The sample must exercise both verdicts substantially, or the test proves little.
  EXPECT_GT(satisfied, kFormulas * kLassosPerFormula / 5);
  EXPECT_GT(violated, kFormulas * kLassosPerFormula / 5);
}

// Explicit view of a small DFA: every letter over its propositions.
struct Explicit {
  int num_letters;
  std::vector<std::vector<StateId>> delta;  // delta[q][letter]
};

Explicit Explore(const Dfa& dfa) {
  Explicit e{1 << dfa.propositions().size(), {}};
  for (StateId q = 0; q < static_cast<StateId>(dfa.num_states()); ++q) {
    std::vector<StateId> row;
    for (int l = 0; l < e.num_letters; ++l) row.push_back(dfa.Successor(q, l));
    e.delta.push_back(row);
  }
  return e;
}

// Exactness: a prefix is accepted iff it is good. For every reachable non-accepting
// state (with its access word u) the test finds a continuation x.y^w whose run never
// accepts and confirms with the oracle that u.x.y^w violates the formula, so u really
// is not a good prefix. For the accepting state, random continuations of its access
// word must all satisfy the formula.
TEST(TranslateOracle, AcceptedPrefixesAreExactlyTheGoodPrefixes) {
  std::mt19937_64 rng(7);
  constexpr int kFormulas = 2500;
  int witnessed_bad = 0;
  for (int i = 0; i < kFormulas; ++i) {
    const Case c = RandomCase(rng);
    absl::StatusOr<Dfa> dfa = automata::TranslateScLtl(c.text);
    ASSERT_TRUE(dfa.ok()) << c.text << "\n" << dfa.status();
    const std::vector<Label> bits = BitsOf(*dfa, c.names);
    // Oracle letters: map each DFA letter back to an oracle letter.
    auto oracle_letter = [&](int dfa_letter) {
      Letter l = 0;
      for (size_t p = 0; p < bits.size(); ++p) {
        if (bits[p] != 0 && (static_cast<Label>(dfa_letter) & bits[p]) != 0) l |= 1u << p;
      }
      return l;
    };
    const Explicit e = Explore(*dfa);
    // Access words by breadth-first search.
    std::vector<std::vector<Letter>> access(dfa->num_states());
    std::vector<bool> reached(dfa->num_states(), false);
    std::deque<StateId> queue{dfa->initial()};
    reached[dfa->initial()] = true;
    while (!queue.empty()) {
      const StateId q = queue.front();
      queue.pop_front();
      for (int l = 0; l < e.num_letters; ++l) {
        const StateId t = e.delta[q][l];
        if (reached[t]) continue;
        reached[t] = true;
        access[t] = access[q];
        access[t].push_back(oracle_letter(l));
        queue.push_back(t);
      }
    }
    for (StateId q = 0; q < static_cast<StateId>(dfa->num_states()); ++q) {
      ASSERT_TRUE(reached[q]) << c.text << ": state " << q << " unreachable";
      if (dfa->IsAccepting(q)) {
        for (int k = 0; k < 8; ++k) {
          Lasso w = RandomLasso(rng, c.num_props, 3, 3);
          w.stem.insert(w.stem.begin(), access[q].begin(), access[q].end());
          ASSERT_TRUE(Satisfies(c.formula, w))
              << c.text << ": accepted prefix " << ::testing::PrintToString(access[q])
              << " has a violating extension " << ::testing::PrintToString(w.stem) << " "
              << ::testing::PrintToString(w.loop);
        }
        continue;
      }
      // Walk non-accepting states from q until one repeats: that is a lasso.
      std::map<StateId, size_t> position;
      std::vector<Letter> path;
      StateId s = q;
      bool stuck = false;
      while (!position.count(s)) {
        position[s] = path.size();
        int next = -1;
        for (int l = 0; l < e.num_letters && next < 0; ++l) {
          // Prefer a letter that leads to a state from which a non-accepting cycle is
          // certain: any non-accepting successor will do for a minimal DFA, whose only
          // accepting state is the sink and whose other states can all avoid it.
          if (!dfa->IsAccepting(e.delta[s][l])) next = l;
        }
        if (next < 0) {
          stuck = true;  // every letter accepts: s would be a good-prefix state
          break;
        }
        path.push_back(oracle_letter(next));
        s = e.delta[s][next];
      }
      ASSERT_FALSE(stuck) << c.text << ": non-accepting state " << s
                          << " has only accepting successors (not minimal or not exact)";
      Lasso w;
      w.stem = access[q];
      w.stem.insert(w.stem.end(), path.begin(), path.begin() + position[s]);
      w.loop.assign(path.begin() + position[s], path.end());
      ASSERT_FALSE(Satisfies(c.formula, w))
          << c.text << ": prefix " << ::testing::PrintToString(access[q])
          << " is rejected, but its continuation " << ::testing::PrintToString(w.stem)
          << " " << ::testing::PrintToString(w.loop) << " satisfies the formula";
      ++witnessed_bad;
    }
  }
  EXPECT_GT(witnessed_bad, kFormulas);
}

// Structure, checked on the explicit alphabet independently of the minimizer:
// complete and deterministic (each letter satisfies exactly one edge guard of a state),
// accepting states absorbing, at most one accepting state, and minimal (table-filling
// finds a distinguishing word for every pair of states).
TEST(TranslateOracle, DfasAreCompleteAbsorbingAndMinimal) {
  std::mt19937_64 rng(99);
  constexpr int kFormulas = 2500;
  for (int i = 0; i < kFormulas; ++i) {
    const Case c = RandomCase(rng);
    absl::StatusOr<Dfa> dfa = automata::TranslateScLtl(c.text);
    ASSERT_TRUE(dfa.ok()) << c.text << "\n" << dfa.status();
    const int n = dfa->num_states();
    const int letters = 1 << dfa->propositions().size();
    int accepting = 0;
    for (StateId q = 0; q < static_cast<StateId>(n); ++q) {
      accepting += dfa->IsAccepting(q) ? 1 : 0;
      for (int l = 0; l < letters; ++l) {
        // Exactly one edge's guard holds (its cubes may overlap among themselves).
        int matches = 0;
        for (const automata::DfaEdge& edge : dfa->Edges(q)) {
          bool holds = false;
          for (const automata::Cube& cube : dfa->Guard(edge)) {
            holds = holds || cube.Matches(static_cast<Label>(l));
          }
          matches += holds ? 1 : 0;
        }
        ASSERT_EQ(matches, 1) << c.text << ": state " << q << " letter " << l;
        if (dfa->IsAccepting(q)) {
          ASSERT_EQ(dfa->Successor(q, l), q)
              << c.text << ": accepting state not absorbing";
        }
      }
    }
    ASSERT_LE(accepting, 1) << c.text;
    // Table filling: distinguishable[p][q].
    std::vector<std::vector<bool>> dist(n, std::vector<bool>(n, false));
    for (int p = 0; p < n; ++p) {
      for (int q = 0; q < n; ++q) dist[p][q] = dfa->IsAccepting(p) != dfa->IsAccepting(q);
    }
    for (bool changed = true; changed;) {
      changed = false;
      for (int p = 0; p < n; ++p) {
        for (int q = 0; q < n; ++q) {
          if (dist[p][q]) continue;
          for (int l = 0; l < letters; ++l) {
            if (dist[dfa->Successor(p, l)][dfa->Successor(q, l)]) {
              dist[p][q] = true;
              changed = true;
              break;
            }
          }
        }
      }
    }
    for (int p = 0; p < n; ++p) {
      for (int q = p + 1; q < n; ++q) {
        ASSERT_TRUE(dist[p][q])
            << c.text << ": states " << p << " and " << q << " accept the same language";
      }
    }
  }
}

}  // namespace
}  // namespace opportune::testing
