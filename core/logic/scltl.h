// The scLTL front door: text -> hash-consed, co-safe formula in negation normal form.
#ifndef OPPORTUNE_CORE_LOGIC_SCLTL_H_
#define OPPORTUNE_CORE_LOGIC_SCLTL_H_

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/logic/formula.h"
#include "core/logic/syntax_tree.h"

namespace opportune::logic {

// Pushes negations to the propositions (!X a = X !a, !F a = G !a, !(a U b) = !a R !b,
// a -> b = !a | b, a <-> b = (!a | b) & (a | !b), ...) and checks syntactic co-safety:
// no G or R may remain after the store's simplifications (so `G true` is accepted).
// The first offending subformula (innermost first) is reported with its position, the
// text as written and its NNF. Registers the tree's propositions in `store`, in order
// of first occurrence; more than kMaxPropositions is an error.
absl::StatusOr<Formula> ToCoSafeNnf(const SyntaxTree& tree, FormulaStore& store);

// ParseSyntaxTree followed by ToCoSafeNnf.
absl::StatusOr<Formula> ParseScLtl(absl::string_view text, FormulaStore& store);

}  // namespace opportune::logic

#endif  // OPPORTUNE_CORE_LOGIC_SCLTL_H_
