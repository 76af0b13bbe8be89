// Hash-consing, simplification, NNF and printing of formulas.
#include "core/logic/formula.h"

#include <random>
#include <string>

#include "core/logic/scltl.h"
#include "gtest/gtest.h"
#include "tests/support/lasso.h"
#include "tests/support/random_formula.h"

namespace opportune::logic {
namespace {

std::string Nnf(const std::string& text) {
  FormulaStore store;
  absl::StatusOr<Formula> f = ParseScLtl(text, store);
  EXPECT_TRUE(f.ok()) << text << ": " << f.status();
  return f.ok() ? store.ToString(*f) : "";
}

TEST(Formula, EqualSubformulasShareOneNode) {
  FormulaStore store;
  absl::StatusOr<Formula> f = ParseScLtl("(a U b) | X (a U b) | F (a U b)", store);
  ASSERT_TRUE(f.ok());
  // false, true, a, b, a U b, X(a U b), F(a U b), the parser's inner (a U b) | X(a U b)
  // and the final chain's two | nodes: ten.
  EXPECT_EQ(store.size(), 10u);
  // Any association and order of the same operands is the same node.
  absl::StatusOr<Formula> g =
      ParseScLtl("F (a U b) | ((a U b) | X (a U b)) | (a U b)", store);
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(*f, *g);
  absl::StatusOr<Formula> h = ParseScLtl("F b & F a", store);
  absl::StatusOr<Formula> k = ParseScLtl("F a & F b", store);
  EXPECT_EQ(*h, *k);  // commutativity of & by operand order
}

TEST(Formula, NegationIsPushedToThePropositions) {
  EXPECT_EQ(Nnf("!(a & X b)"), "!a | X !b");
  EXPECT_EQ(Nnf("!G a"), "F !a");
  EXPECT_EQ(Nnf("!(a R b)"), "!a U !b");
  EXPECT_EQ(Nnf("!(a -> b)"), "a & !b");
  EXPECT_EQ(Nnf("!!a"), "a");
  EXPECT_EQ(Nnf("!X !X a"), "X X a");
  EXPECT_EQ(Nnf("!(a <-> b)"), "!a & b | a & !b");
}

TEST(Formula, ConstantsFoldAndIdempotentOperatorsCollapse) {
  EXPECT_EQ(Nnf("X true"), "true");
  EXPECT_EQ(Nnf("a U false"), "false");
  EXPECT_EQ(Nnf("false U a"), "a");
  EXPECT_EQ(Nnf("true U a"), "F a");
  EXPECT_EQ(Nnf("F F a"), "F a");
  EXPECT_EQ(Nnf("a & a"), "a");
  EXPECT_EQ(Nnf("a & !a"), "false");
  EXPECT_EQ(Nnf("a | !a"), "true");
  EXPECT_EQ(Nnf("G true"), "true");
  EXPECT_EQ(Nnf("!(false R !a)"), "F a");
}

// ToString prints in the parser's syntax: parsing it back yields the same node, for
// random formulas of every shape.
TEST(Formula, PrintingRoundTrips) {
  std::mt19937_64 rng(3);
  for (int i = 0; i < 3000; ++i) {
    const testing::TFormula t = testing::RandomScLtl(rng, 3, 12);
    const std::string text = testing::Print(t, {"a", "b", "\"F\""}, i % 3);
    FormulaStore store;
    absl::StatusOr<Formula> f = ParseScLtl(text, store);
    ASSERT_TRUE(f.ok()) << text << ": " << f.status();
    const std::string printed = store.ToString(*f);
    absl::StatusOr<Formula> g = ParseScLtl(printed, store);
    ASSERT_TRUE(g.ok()) << printed << ": " << g.status();
    EXPECT_EQ(*f, *g) << text << " printed as " << printed;
  }
}

}  // namespace
}  // namespace opportune::logic
