// Sound, incomplete syntactic implication between NNF formulas, in the style of
// Somenzi & Bloem's rules: Implies(a, b) == true guarantees that every word satisfying
// a satisfies b; false means "not shown". The translator uses it to identify residuals
// that are equal modulo implications between their atoms (e.g. in p1 U (p2 U p3) the
// inner until implies the outer one).
#ifndef OPPORTUNE_CORE_LOGIC_IMPLICATION_H_
#define OPPORTUNE_CORE_LOGIC_IMPLICATION_H_

#include <cstdint>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "core/logic/formula.h"

namespace opportune::logic {

class ImplicationOracle {
 public:
  bool Implies(Formula a, Formula b);

 private:
  bool Compute(Formula a, Formula b);
  absl::flat_hash_map<std::pair<uint32_t, uint32_t>, bool> memo_;
};

}  // namespace opportune::logic

#endif  // OPPORTUNE_CORE_LOGIC_IMPLICATION_H_
