// Seeded random formulas for the oracle tests, in the oracle's own tree (lasso.h).
#ifndef OPPORTUNE_TESTS_SUPPORT_RANDOM_FORMULA_H_
#define OPPORTUNE_TESTS_SUPPORT_RANDOM_FORMULA_H_

#include <random>

#include "tests/support/lasso.h"

namespace opportune::testing {

// A random formula with up to `max_ops` operators over `num_props` propositions that is
// scLTL once negations are pushed inward: every operator of the surface syntax can
// occur (G and R only where an odd number of negations turns them into F and U, <->
// over propositional operands, -> with its left side under negation), so the
// translator's NNF and co-safety check are exercised on all of them.
TFormula RandomScLtl(std::mt19937_64& rng, int num_props, int max_ops);

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SUPPORT_RANDOM_FORMULA_H_
