#include "core/logic/scltl.h"

#include <vector>

#include "absl/strings/str_cat.h"
#include "core/logic/formula_error.h"
#include "core/logic/parser.h"
#include "core/util/bounded_text.h"

namespace opportune::logic {
namespace {

class NnfConverter {
 public:
  NnfConverter(const SyntaxTree& tree, FormulaStore& store)
      : tree_(tree), store_(store), memo_(2 * tree.nodes.size(), nullptr) {}

  // `negated` is the polarity: true when the node stands under an odd number of
  // negations. Memoized per (node, polarity), so nested <-> stays linear.
  absl::StatusOr<Formula> Convert(int index, bool negated) {
    Formula& slot = memo_[2 * static_cast<size_t>(index) + (negated ? 1 : 0)];
    if (slot != nullptr) return slot;
    absl::StatusOr<Formula> result = Build(index, negated);
    if (!result.ok()) return result;
    const Op op = (*result)->op();
    if (op == Op::kAlways || op == Op::kRelease)
      return NotCoSafe(index, negated, *result);
    slot = *result;
    return slot;
  }

 private:
  absl::StatusOr<Formula> Build(int index, bool negated) {
    const SyntaxNode& n = tree_.nodes[index];
    auto sub = [&](int child, bool neg) { return Convert(child, neg); };
    switch (n.op) {
      case SyntaxOp::kTrue:
        return negated ? store_.False() : store_.True();
      case SyntaxOp::kFalse:
        return negated ? store_.True() : store_.False();
      case SyntaxOp::kProp: {
        const int prop = store_.InternProposition(n.name);
        if (prop >= kMaxPropositions) {
          return MakeFormulaError(
              FormulaErrorKind::kTooManyPropositions, tree_.source, n.begin,
              n.end - n.begin,
              absl::StrCat("proposition `", QuoteExcerpt(n.name), "` is the ", prop + 1,
                           "th distinct one; a formula may use at most ",
                           kMaxPropositions));
        }
        return negated ? store_.NotProp(prop) : store_.Prop(prop);
      }
      case SyntaxOp::kNot:
        // Built in place (not through Convert) so that a co-safety violation is
        // reported on the negation as written, e.g. `!F b`, not on `F b`.
        return Build(n.left, !negated);
      case SyntaxOp::kNext: {
        absl::StatusOr<Formula> a = sub(n.left, negated);  // !X a = X !a
        if (!a.ok()) return a;
        return store_.Next(*a);
      }
      case SyntaxOp::kEventually:
      case SyntaxOp::kAlways: {
        absl::StatusOr<Formula> a = sub(n.left, negated);
        if (!a.ok()) return a;
        const bool eventually = (n.op == SyntaxOp::kEventually) != negated;
        return eventually ? store_.Eventually(*a) : store_.Always(*a);
      }
      case SyntaxOp::kAnd:
      case SyntaxOp::kOr:
      case SyntaxOp::kUntil:
      case SyntaxOp::kRelease: {
        absl::StatusOr<Formula> a = sub(n.left, negated);
        if (!a.ok()) return a;
        absl::StatusOr<Formula> b = sub(n.right, negated);
        if (!b.ok()) return b;
        // Negation swaps each operator with its dual.
        switch (n.op) {
          case SyntaxOp::kAnd:
            return negated ? store_.Or(*a, *b) : store_.And(*a, *b);
          case SyntaxOp::kOr:
            return negated ? store_.And(*a, *b) : store_.Or(*a, *b);
          case SyntaxOp::kUntil:
            return negated ? store_.Release(*a, *b) : store_.Until(*a, *b);
          default:
            return negated ? store_.Until(*a, *b) : store_.Release(*a, *b);
        }
      }
      case SyntaxOp::kImplies: {
        // a -> b == !a | b;  !(a -> b) == a & !b.
        absl::StatusOr<Formula> a = sub(n.left, !negated);
        if (!a.ok()) return a;
        absl::StatusOr<Formula> b = sub(n.right, negated);
        if (!b.ok()) return b;
        return negated ? store_.And(*a, *b) : store_.Or(*a, *b);
      }
      case SyntaxOp::kEquiv: {
        // a <-> b == (!a | b) & (a | !b);  !(a <-> b) == (a & !b) | (!a & b).
        absl::StatusOr<Formula> pa = sub(n.left, false);
        if (!pa.ok()) return pa;
        absl::StatusOr<Formula> na = sub(n.left, true);
        if (!na.ok()) return na;
        absl::StatusOr<Formula> pb = sub(n.right, false);
        if (!pb.ok()) return pb;
        absl::StatusOr<Formula> nb = sub(n.right, true);
        if (!nb.ok()) return nb;
        if (negated) {
          return store_.Or(store_.And(*pa, *nb), store_.And(*na, *pb));
        }
        return store_.And(store_.Or(*na, *pb), store_.Or(*pa, *nb));
      }
    }
    return absl::InternalError("unknown syntax operator");
  }

  absl::Status NotCoSafe(int index, bool negated, Formula nnf) {
    const SyntaxNode& n = tree_.nodes[index];
    const absl::string_view text =
        absl::string_view(tree_.source).substr(n.begin, n.end - n.begin);
    const bool is_g = nnf->op() == Op::kAlways;
    return MakeFormulaError(
        FormulaErrorKind::kNotCoSafe, tree_.source, n.begin, n.end - n.begin,
        absl::StrCat(
            "`", QuoteExcerpt(text), "`", negated ? " (under a negation)" : "",
            " is not syntactically co-safe: with negations pushed inward it is `",
            QuoteExcerpt(store_.ToString(nnf)), "`, ",
            is_g ? "and G (always) " : "and R (release) ",
            "cannot be decided on a finite prefix; scLTL allows only !, &, |, X, "
            "F and U once negations reach the propositions"));
  }

  const SyntaxTree& tree_;
  FormulaStore& store_;
  std::vector<Formula> memo_;
};

}  // namespace

absl::StatusOr<Formula> ToCoSafeNnf(const SyntaxTree& tree, FormulaStore& store) {
  return NnfConverter(tree, store).Convert(tree.root, false);
}

absl::StatusOr<Formula> ParseScLtl(absl::string_view text, FormulaStore& store) {
  absl::StatusOr<SyntaxTree> tree = ParseSyntaxTree(text);
  if (!tree.ok()) return tree.status();
  return ToCoSafeNnf(*tree, store);
}

}  // namespace opportune::logic
