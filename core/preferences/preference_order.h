// A processed preference: indifferent outcomes merged by disjunction, strict preference
// transitively closed and checked for consistency, and the semantics of the paper
// (Def. "Semantics", with the MP fix of the paper notes, section 1).
#ifndef OPPORTUNE_CORE_PREFERENCES_PREFERENCE_ORDER_H_
#define OPPORTUNE_CORE_PREFERENCES_PREFERENCE_ORDER_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/preferences/specification.h"

namespace opportune::preferences {

// A set of (merged) outcomes: bit i for outcome i. At most 64 outcomes.
using OutcomeSet = uint64_t;
inline constexpr int kMaxOutcomes = 64;

enum class Verdict { kBetter, kWorse, kIndifferent, kIncomparable };
absl::string_view VerdictName(Verdict v);

struct MergedOutcome {
  std::vector<std::string> names;  // the declared outcomes merged here (~)
  std::string formula;             // their disjunction, parsable
  std::string canonical;           // canonical NNF text (order-independent)
  std::string Label() const;       // "A" or "B~C"
};

class PreferenceOrder {
 public:
  // Outcomes in canonical order (sorted by canonical formula) and the closed strict
  // relation; the constructor derives the rest.
  struct Parts {
    std::vector<MergedOutcome> outcomes;
    std::vector<OutcomeSet> worse_than;  // worse_than[i]: outcomes i is preferred to
    Completion completion = Completion::kMinimal;
  };
  explicit PreferenceOrder(Parts parts);

  int size() const { return static_cast<int>(outcomes_.size()); }
  const MergedOutcome& outcome(int i) const { return outcomes_[i]; }
  Completion completion() const { return completion_; }

  // (i, j) in P: outcome i is strictly preferred to outcome j (closed transitively).
  bool Prefers(int i, int j) const { return ((worse_than_[i] >> j) & 1) != 0; }

  // MP(S) = { phi in S | no phi' in S with (phi', phi) in P }: the satisfied outcomes
  // nothing satisfied beats (paper notes, section 1: the paper's text has it reversed).
  OutcomeSet MostPreferred(OutcomeSet satisfied) const;

  // Def. Semantics on the outcome sets two words satisfy: `a` is better iff some
  // phi_i in MP(a) is preferred to some phi_j in MP(b) and no phi_j in MP(b) is
  // preferred to any phi_i in MP(a); indifferent iff MP(a) = MP(b). An empty set
  // ("nothing satisfied") is below every non-empty one under completion `minimal`, and
  // incomparable to it otherwise (paper notes, section 4).
  Verdict Compare(OutcomeSet a, OutcomeSet b) const;
  // The same rule on two MP sets (as the preference graph's nodes carry them).
  Verdict CompareMostPreferred(OutcomeSet mp_a, OutcomeSet mp_b) const;

  // The processed preferences in a canonical text: outcomes sorted by canonical
  // formula, the closed relation, the completion. Equal preferences written
  // differently (other names, order, format, redundant relations) give equal text.
  const std::string& canonical_form() const { return canonical_form_; }
  // A stable 128-bit content hash of canonical_form(), as 32 hex digits (not
  // cryptographic: caches must compare canonical_form() on a hit).
  const std::string& hash() const { return hash_; }

 private:
  std::vector<MergedOutcome> outcomes_;
  std::vector<OutcomeSet> worse_than_;   // worse_than_[i]: outcomes i is preferred to
  std::vector<OutcomeSet> better_than_;  // better_than_[j]: outcomes preferred to j
  Completion completion_ = Completion::kMinimal;
  std::string canonical_form_;
  std::string hash_;
};

// Merges indifferent outcomes, closes strict preference, and rejects inconsistencies
// with errors naming the outcomes and source lines: cycles (a > b > c > a), strict
// preference inside an indifference class (a ~ b with a > b), incomparability stated
// for a pair that is indifferent or ordered (also by derivation), `a > b` with
// `b >= a`, formulas that do not parse or are not co-safe (positions mapped into the
// file), two non-indifferent outcomes with the same formula, more than 64 outcomes.
absl::StatusOr<PreferenceOrder> BuildPreferenceOrder(const Specification& spec);

}  // namespace opportune::preferences

#endif  // OPPORTUNE_CORE_PREFERENCES_PREFERENCE_ORDER_H_
