// scLTL -> the minimal complete DFA of its good prefixes.
//
// A prefix u is good for phi iff every infinite word u.w satisfies phi. The DFA accepts
// exactly the good prefixes (not only the informative ones: F p | F !p gets a single
// accepting state), is complete (an explicit rejecting sink where needed), minimal, and
// its only accepting state is absorbing.
//
// Method: progression. The residual of phi after a letter is a positive Boolean
// combination of phi's atoms (arguments of X, F- and U-subformulas); residuals are BDD
// nodes, so there are finitely many, and the successors of a residual for the whole
// alphabet come out of one BDD (no enumeration of 2^AP letters). A residual is valid iff
// all its paths reach `true` (a least fixed point on the residual graph, linear time):
// for co-safe formulas a word satisfies a residual iff its progression reaches `true`,
// so validity is exactly "good prefix". Minimization is partition refinement on the
// residual graph with the successor function of each state as a canonical
// multi-terminal BDD over the propositions (minimize.h).
#ifndef OPPORTUNE_CORE_AUTOMATA_TRANSLATE_H_
#define OPPORTUNE_CORE_AUTOMATA_TRANSLATE_H_

#include <cstddef>
#include <functional>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/automata/dfa.h"
#include "core/logic/formula.h"

namespace opportune::automata {

// What a translation did, for benchmarks and diagnostics.
struct TranslationStats {
  size_t atoms = 0;
  size_t implications = 0;     // atom pairs a -> b proven and used in K
  size_t residual_states = 0;  // before minimization
  size_t bdd_nodes = 0;
  size_t refinement_rounds = 0;
  double explore_seconds = 0;   // residual exploration (progression)
  double minimize_seconds = 0;  // partition refinement and guard covers
};

struct TranslateOptions {
  // Past these limits translation fails with RESOURCE_EXHAUSTED instead of exhausting
  // memory (the conjunction of n F's needs 2^n states).
  size_t max_states = size_t{1} << 20;
  size_t max_bdd_nodes = size_t{1} << 24;  // about 60 bytes each with their tables
  size_t max_cubes = size_t{1} << 26;
  // Polled during long translations; returning true aborts with CANCELLED.
  std::function<bool()> should_stop;
  // If set, filled in by the translation.
  TranslationStats* stats = nullptr;
};

// Translates a co-safe NNF formula of `store` (as made by logic::ParseScLtl).
absl::StatusOr<Dfa> TranslateToDfa(const logic::FormulaStore& store,
                                   logic::Formula formula,
                                   const TranslateOptions& options = {});

// Parses and translates; parse and co-safety errors carry logic::FormulaError payloads.
// Thread-safe: every call uses its own formula store and BDD manager.
absl::StatusOr<Dfa> TranslateScLtl(absl::string_view text,
                                   const TranslateOptions& options = {});

}  // namespace opportune::automata

#endif  // OPPORTUNE_CORE_AUTOMATA_TRANSLATE_H_
