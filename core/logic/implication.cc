#include "core/logic/implication.h"

namespace opportune::logic {

bool ImplicationOracle::Implies(Formula a, Formula b) {
  const auto key = std::make_pair(a->id(), b->id());
  auto it = memo_.find(key);
  if (it != memo_.end()) return it->second;
  const bool result = Compute(a, b);
  memo_.emplace(key, result);
  return result;
}

// Each rule is sound on infinite words; the rules are tried until one applies.
bool ImplicationOracle::Compute(Formula a, Formula b) {
  if (a == b || a->op() == Op::kFalse || b->op() == Op::kTrue) return true;
  if (a->op() == Op::kTrue || b->op() == Op::kFalse) return false;
  // Decompose the Boolean structure first.
  if (b->op() == Op::kAnd) return Implies(a, b->left()) && Implies(a, b->right());
  if (a->op() == Op::kOr) return Implies(a->left(), b) && Implies(a->right(), b);
  if (a->op() == Op::kAnd && (Implies(a->left(), b) || Implies(a->right(), b)))
    return true;
  if (b->op() == Op::kOr && (Implies(a, b->left()) || Implies(a, b->right())))
    return true;
  switch (b->op()) {
    case Op::kEventually:                      // b = F y
      if (Implies(a, b->left())) return true;  // a -> y -> F y
      // F x and x U z make x (z) hold some time; if that implies F y, so does a.
      if (a->op() == Op::kEventually) return Implies(a->left(), b);
      if (a->op() == Op::kUntil && Implies(a->right(), b)) return true;
      if (a->op() == Op::kNext && Implies(a->left(), b)) return true;  // X x, x -> F y
      break;
    case Op::kUntil:                            // b = x U y
      if (Implies(a, b->right())) return true;  // a -> y -> x U y
      if (a->op() == Op::kUntil && Implies(a->left(), b->left()) &&
          Implies(a->right(), b->right())) {
        return true;
      }
      break;
    case Op::kNext:  // b = X y
      if (a->op() == Op::kNext) return Implies(a->left(), b->left());
      break;
    default:
      break;
  }
  // x U y holds now only if x or y holds now: both implying b suffices, for any b.
  if (a->op() == Op::kUntil) return Implies(a->left(), b) && Implies(a->right(), b);
  return false;
}

}  // namespace opportune::logic
