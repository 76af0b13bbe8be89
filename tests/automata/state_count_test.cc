// Exact sizes of minimal complete good-prefix DFAs for formula families whose minimal
// automata are known. The last group only comes out right if the good prefixes are
// exact rather than informative.
#include <string>

#include "absl/strings/str_cat.h"
#include "core/automata/translate.h"
#include "gtest/gtest.h"

namespace opportune::automata {
namespace {

std::string P(int i) { return absl::StrCat("p", i); }

std::string Conjunction(int n) {  // F p1 & ... & F pn
  std::string s;
  for (int i = 1; i <= n; ++i) absl::StrAppend(&s, i > 1 ? " & " : "", "F ", P(i));
  return s;
}
std::string Sequenced(int n, bool with_next) {  // F(p1 & [X] F(p2 & ... F pn))
  std::string s = absl::StrCat("F ", P(n));
  for (int i = n - 1; i >= 1; --i) {
    s = absl::StrCat("F(", P(i), " & ", with_next ? "X " : "", s, ")");
  }
  return s;
}
std::string RightUntil(int n) {  // p1 U (p2 U (... U pn))
  std::string s = P(n);
  for (int i = n - 1; i >= 1; --i) s = absl::StrCat(P(i), " U (", s, ")");
  return s;
}
std::string LeftUntil(int n) {  // ((p1 U p2) U p3) ... U pn
  std::string s = P(1);
  for (int i = 2; i <= n; ++i) s = absl::StrCat("(", s, ") U ", P(i));
  return s;
}
std::string AvoidUntil(int n) {  // !(o1 | ... | on) U a
  std::string s;
  for (int i = 1; i <= n; ++i) absl::StrAppend(&s, i > 1 ? " | " : "", "o", i);
  return absl::StrCat("!(", s, ") U a");
}

int States(const std::string& formula) {
  absl::StatusOr<Dfa> dfa = TranslateScLtl(formula);
  EXPECT_TRUE(dfa.ok()) << formula << ": " << dfa.status();
  return dfa.ok() ? dfa->num_states() : -1;
}

TEST(StateCount, ConjunctionOfEventuallyHasTwoToTheN) {
  // One state per subset of propositions still to be seen.
  for (int n = 1; n <= 10; ++n) EXPECT_EQ(States(Conjunction(n)), 1 << n) << n;
}

TEST(StateCount, SequencedEventuallyHasNPlusOne) {
  // One state per number of targets already met in order; no rejecting sink.
  for (int n = 1; n <= 24; ++n) {
    EXPECT_EQ(States(Sequenced(n, false)), n + 1) << n;
    EXPECT_EQ(States(Sequenced(n, true)), n + 1) << n;
  }
}

TEST(StateCount, RightNestedUntilHasNPlusOne) {
  // One state per until still pending (n - 1 of them, the outermost being initial),
  // the accepting state, and the rejecting sink: n + 1.
  for (int n = 2; n <= 24; ++n) EXPECT_EQ(States(RightUntil(n)), n + 1) << n;
}

TEST(StateCount, LeftNestedUntilHasTwoToTheNMinusOnePlusOne) {
  for (int n = 2; n <= 10; ++n) EXPECT_EQ(States(LeftUntil(n)), (1 << (n - 1)) + 1) << n;
}

TEST(StateCount, AvoidUntilHasThree) {
  // Waiting, accepting, and the sink after an obstacle.
  for (int n = 1; n <= 10; ++n) EXPECT_EQ(States(AvoidUntil(n)), 3) << n;
}

TEST(StateCount, ExactGoodPrefixesNotInformativeOnes) {
  // Valid formulas: the empty prefix is already good.
  EXPECT_EQ(States("F p | F !p"), 1);
  EXPECT_EQ(States("X(F q | F !q)"), 1);
  EXPECT_EQ(States("true"), 1);
  EXPECT_EQ(States("G true"), 1);
  // After one !p the rest (X q | X !q) is valid: initial + accepting.
  EXPECT_EQ(States("F(!p & (X q | X !q))"), 2);
  // a is needed, then anything: initial, accepting, sink.
  EXPECT_EQ(States("(a & X b) | (a & X !b)"), 3);
  // Unsatisfiable formulas: one rejecting state.
  EXPECT_EQ(States("false"), 1);
  EXPECT_EQ(States("a & !a"), 1);
}

TEST(StateCount, SmallFormulas) {
  EXPECT_EQ(States("a"), 3);    // initial, accepting, sink
  EXPECT_EQ(States("X a"), 4);  // initial, "a next", accepting, sink
  EXPECT_EQ(States("F a"), 2);  // no sink: a can always still come
  EXPECT_EQ(States("a U b"), 3);
  EXPECT_EQ(States("!G a"), 2);         // F !a
  EXPECT_EQ(States("!(a R b)"), 3);     // !a U !b
  EXPECT_EQ(States("G !a -> F b"), 2);  // F a | F b
}

}  // namespace
}  // namespace opportune::automata
