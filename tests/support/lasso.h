// Test oracle: LTL semantics evaluated directly on lasso words u.v^w.
//
// Deliberately independent of core/: its own formula tree (with every operator of the
// surface syntax, negation anywhere), its own printer, and fixpoint evaluation on the
// lasso's positions. Nothing here uses the library's parser, NNF or automata.
#ifndef OPPORTUNE_TESTS_SUPPORT_LASSO_H_
#define OPPORTUNE_TESTS_SUPPORT_LASSO_H_

#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace opportune::testing {

enum class TKind {
  kTrue,
  kFalse,
  kProp,
  kNot,
  kAnd,
  kOr,
  kImplies,
  kEquiv,
  kX,
  kF,
  kG,
  kU,
  kR
};

struct TNode {
  TKind kind;
  int prop = -1;  // kProp
  int a = -1;     // operands, indices into TFormula::nodes
  int b = -1;
};

struct TFormula {
  std::vector<TNode> nodes;
  int root = -1;
  int Add(TNode n) {
    nodes.push_back(n);
    return static_cast<int>(nodes.size()) - 1;
  }
};

// A letter is the set of true propositions, bit i for proposition i.
using Letter = uint32_t;

struct Lasso {
  std::vector<Letter> stem;  // u
  std::vector<Letter> loop;  // v, non-empty
};

// Whether u.v^w satisfies the formula (standard LTL semantics on infinite words).
bool Satisfies(const TFormula& f, const Lasso& w);

// Prints in the parser's surface syntax. `style` 0: fully parenthesized; 1: minimal
// parentheses by the documented precedences; 2: minimal with the alias spellings
// (&&, ||, =>, <=>, 1, 0). `names` gives the proposition names.
std::string Print(const TFormula& f, const std::vector<std::string>& names, int style);

Lasso RandomLasso(std::mt19937_64& rng, int num_props, int max_stem, int max_loop);

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SUPPORT_LASSO_H_
