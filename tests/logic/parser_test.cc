// The grammar's precedences and associativity, aliases, names and positions.
#include "core/logic/parser.h"

#include <string>

#include "core/logic/formula.h"
#include "core/logic/scltl.h"
#include "gtest/gtest.h"

namespace opportune::logic {
namespace {

// Both texts denote the same hash-consed formula in one store.
void ExpectSame(const std::string& a, const std::string& b) {
  FormulaStore store;
  absl::StatusOr<Formula> fa = ParseScLtl(a, store);
  absl::StatusOr<Formula> fb = ParseScLtl(b, store);
  ASSERT_TRUE(fa.ok()) << a << ": " << fa.status();
  ASSERT_TRUE(fb.ok()) << b << ": " << fb.status();
  EXPECT_EQ(*fa, *fb) << a << " parsed as " << store.ToString(*fa) << ", " << b << " as "
                      << store.ToString(*fb);
}

void ExpectDifferent(const std::string& a, const std::string& b) {
  FormulaStore store;
  absl::StatusOr<Formula> fa = ParseScLtl(a, store);
  absl::StatusOr<Formula> fb = ParseScLtl(b, store);
  ASSERT_TRUE(fa.ok() && fb.ok());
  EXPECT_NE(*fa, *fb) << a << " vs " << b;
}

TEST(Parser, UnaryOperatorsBindTightest) {
  ExpectSame("!a U b", "(!a) U b");
  ExpectSame("F a U b", "(F a) U b");
  ExpectSame("X a & b", "(X a) & b");
  ExpectSame("F a | b", "(F a) | b");
  ExpectSame("!a & b", "(!a) & b");
  ExpectSame("X F a", "X (F a)");
  ExpectDifferent("F a U b", "F (a U b)");
  ExpectDifferent("!a U b", "!(a | !b) | b");
}

TEST(Parser, UntilBindsTighterThanAndAndIsRightAssociative) {
  ExpectSame("a & b U c", "a & (b U c)");
  ExpectSame("a U b & c", "(a U b) & c");
  ExpectSame("a U b U c", "a U (b U c)");
  ExpectDifferent("a U b U c", "(a U b) U c");
  ExpectSame("a | b U c", "a | (b U c)");
}

TEST(Parser, AndBindsTighterThanOr) {
  ExpectSame("a | b & c", "a | (b & c)");
  ExpectSame("a & b | c", "(a & b) | c");
  ExpectDifferent("a | b & c", "(a | b) & c");
}

TEST(Parser, ImplicationAndEquivalence) {
  ExpectSame("a -> b -> c", "a -> (b -> c)");
  ExpectDifferent("a -> b -> c", "(a -> b) -> c");
  ExpectSame("a -> b | c", "a -> (b | c)");
  ExpectSame("a | b -> c", "(a | b) -> c");
  ExpectSame("a <-> b -> c", "a <-> (b -> c)");
  ExpectSame("a -> b <-> c", "(a -> b) <-> c");
  ExpectSame("a -> F b", "!a | F b");
  ExpectSame("a <-> b", "(!a | b) & (a | !b)");
}

TEST(Parser, AliasesAndConstants) {
  ExpectSame("a && b || c", "a & b | c");
  ExpectSame("a => F b", "a -> F b");
  ExpectSame("a <=> b", "a <-> b");
  ExpectSame("1 U a", "F a");
  ExpectSame("0 | a", "a");
  ExpectSame("true U a", "F a");
}

TEST(Parser, KeywordsAreCaseSensitiveAndQuotesNameAnything) {
  FormulaStore store;
  absl::StatusOr<Formula> f = ParseScLtl("f U x", store);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ((*f)->op(), Op::kUntil);
  EXPECT_EQ(store.propositions(), (std::vector<std::string>{"f", "x"}));
  absl::StatusOr<Formula> g = ParseScLtl("!(\"B\" | \"F\") U \"A\"", store);
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_EQ(store.propositions(), (std::vector<std::string>{"f", "x", "B", "F", "A"}));
  // Printing quotes what would not re-parse as a plain name.
  EXPECT_EQ(store.ToString(*g), "(!B & !\"F\") U A");
  absl::StatusOr<Formula> h = ParseScLtl("F \"door open\" & F Fa", store);
  ASSERT_TRUE(h.ok()) << h.status();
  EXPECT_EQ(store.propositions().back(), "Fa");  // a name, not F a
}

TEST(Parser, PropositionsAreNumberedInOrderOfFirstOccurrence) {
  FormulaStore store;
  ASSERT_TRUE(ParseScLtl("F c & (b U a) & X c", store).ok());
  EXPECT_EQ(store.propositions(), (std::vector<std::string>{"c", "b", "a"}));
}

TEST(Parser, SyntaxTreeKeepsSourceSpans) {
  absl::StatusOr<SyntaxTree> tree = ParseSyntaxTree("F (a U b) & X c");
  ASSERT_TRUE(tree.ok());
  const SyntaxNode& root = tree->nodes[tree->root];
  EXPECT_EQ(root.op, SyntaxOp::kAnd);
  EXPECT_EQ(root.begin, 0u);
  EXPECT_EQ(root.end, 15u);
  const SyntaxNode& left = tree->nodes[root.left];
  EXPECT_EQ(left.op, SyntaxOp::kEventually);
  const SyntaxNode& until = tree->nodes[left.left];
  EXPECT_EQ(tree->source.substr(until.begin, until.end - until.begin), "(a U b)");
}

TEST(Parser, LongChainsStayShallow) {
  // 20,000 conjuncts of one proposition: the chain is balanced, so nothing recurses
  // 20,000 deep, and hash-consing folds it to one node.
  std::string s = "a";
  for (int i = 0; i < 20000; ++i) s += " & a";
  FormulaStore store;
  absl::StatusOr<Formula> f = ParseScLtl(s, store);
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ((*f)->op(), Op::kProp);
}

}  // namespace
}  // namespace opportune::logic
