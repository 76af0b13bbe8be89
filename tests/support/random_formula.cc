#include "tests/support/random_formula.h"

namespace opportune::testing {
namespace {

class Generator {
 public:
  Generator(std::mt19937_64& rng, int num_props) : rng_(rng), num_props_(num_props) {}

  // A formula that is co-safe in positive polarity (`negated` false) or whose negation
  // is co-safe (`negated` true), with exactly `ops` operators.
  int Gen(int ops, bool negated) {
    if (ops == 0) return Leaf();
    // Choices valid in this polarity.
    enum Choice { kAnd, kOr, kX, kFG, kUR, kNot, kImplies, kEquiv };
    const Choice choices[] = {kAnd, kOr, kX, kFG, kUR, kNot, kImplies, kEquiv};
    const Choice c = choices[Pick(8)];
    switch (c) {
      case kAnd:
      case kOr: {
        const int left = Pick(ops);  // 0 .. ops-1 operators on the left
        const int a = Gen(left, negated);
        const int b = Gen(ops - 1 - left, negated);
        return f_.Add({c == kAnd ? TKind::kAnd : TKind::kOr, -1, a, b});
      }
      case kX:
        return f_.Add({TKind::kX, -1, Gen(ops - 1, negated), -1});
      case kFG: {
        const int a = Gen(ops - 1, negated);
        return f_.Add({negated ? TKind::kG : TKind::kF, -1, a, -1});
      }
      case kUR: {
        const int left = Pick(ops);
        const int a = Gen(left, negated);
        const int b = Gen(ops - 1 - left, negated);
        return f_.Add({negated ? TKind::kR : TKind::kU, -1, a, b});
      }
      case kNot:
        return f_.Add({TKind::kNot, -1, Gen(ops - 1, !negated), -1});
      case kImplies: {
        // !a | b in positive polarity, a & !b in negative: the left side flips.
        const int left = Pick(ops);
        const int a = Gen(left, !negated);
        const int b = Gen(ops - 1 - left, negated);
        return f_.Add({TKind::kImplies, -1, a, b});
      }
      case kEquiv: {
        const int left = Pick(ops);
        const int a = Propositional(left);
        const int b = Propositional(ops - 1 - left);
        return f_.Add({TKind::kEquiv, -1, a, b});
      }
    }
    return Leaf();
  }

  TFormula Take(int root) {
    f_.root = root;
    return std::move(f_);
  }

 private:
  int Pick(int n) { return std::uniform_int_distribution<int>(0, n - 1)(rng_); }

  int Leaf() {
    if (Pick(12) == 0) return f_.Add({Pick(2) == 0 ? TKind::kTrue : TKind::kFalse});
    return f_.Add({TKind::kProp, Pick(num_props_)});
  }

  int Propositional(int ops) {
    if (ops == 0) return Leaf();
    const int kind = Pick(3);
    if (kind == 0) return f_.Add({TKind::kNot, -1, Propositional(ops - 1), -1});
    const int left = Pick(ops);
    const int a = Propositional(left);
    const int b = Propositional(ops - 1 - left);
    return f_.Add({kind == 1 ? TKind::kAnd : TKind::kOr, -1, a, b});
  }

  std::mt19937_64& rng_;
  int num_props_;
  TFormula f_;
};

}  // namespace

TFormula RandomScLtl(std::mt19937_64& rng, int num_props, int max_ops) {
  Generator g(rng, num_props);
  const int ops = std::uniform_int_distribution<int>(0, max_ops)(rng);
  const int root = g.Gen(ops, false);
  return g.Take(root);
}

}  // namespace opportune::testing
