// Preference specifications as written: outcomes (named scLTL formulas) and the
// relations stated between them, with their source positions. Two formats:
//
// The opportune format (docs/preferences.md):
//   # PO1 of the paper
//   outcome A = F a
//   outcome B = F b
//   outcome E = F e
//   B > A          # strictly preferred
//   E > A
//   B <> E         # incomparable, stated explicitly (also: B || E)
//   completion = minimal
// Relations: `>` strict, `>=` at least as good (strict unless the converse is stated
// too), `~` indifferent, `<>` / `||` incomparable; chains `D > B > A`, `B ~ C > A`.
//
// The authors' exchange format: a header `prefscltl N` (or `prefltlf N`), N formula
// lines (outcomes 0 .. N-1, named phi0 .. phi<N-1>), then lines `op, i, j` with op one
// of >, >=, ~, <>. `#` starts a comment; blank lines are ignored.
#ifndef OPPORTUNE_CORE_PREFERENCES_SPECIFICATION_H_
#define OPPORTUNE_CORE_PREFERENCES_SPECIFICATION_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace opportune::preferences {

struct SourcePosition {
  int line = 0;       // 1-based
  int column = 0;     // 1-based, bytes
  size_t offset = 0;  // byte offset in Specification::source
};

enum class Relation { kStrict, kWeak, kIndifferent, kIncomparable };

// How the "nothing satisfied" class relates to the outcome classes (paper notes,
// section 4): below every class (kMinimal, the default), incomparable to all
// (kIncomparable), or not a node at all (kNone, the paper's literal reading).
enum class Completion { kMinimal, kIncomparable, kNone };

struct OutcomeDecl {
  std::string name;
  std::string formula;      // as written
  SourcePosition position;  // of the name
  SourcePosition formula_position;
};

struct RelationDecl {
  Relation relation;
  int left;  // index into Specification::outcomes
  int right;
  SourcePosition position;  // of the operator
};

struct Specification {
  std::string file;    // for messages
  std::string source;  // the text, for error excerpts
  std::vector<OutcomeDecl> outcomes;
  std::vector<RelationDecl> relations;
  Completion completion = Completion::kMinimal;
};

absl::string_view RelationSymbol(Relation r);
absl::string_view CompletionName(Completion c);

// Either format, recognized by its first non-comment line. Errors are InvalidArgument
// with "FILE:LINE:COLUMN: error: ..." and the offending line with a caret.
absl::StatusOr<Specification> ParseSpecification(absl::string_view text,
                                                 absl::string_view file = "<spec>");

}  // namespace opportune::preferences

#endif  // OPPORTUNE_CORE_PREFERENCES_SPECIFICATION_H_
