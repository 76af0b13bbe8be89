// Structured errors of the formula front end.
//
// Every error is an InvalidArgument (or ResourceExhausted) absl::Status whose message
// reads "LINE:COLUMN: error: WHAT" followed by the offending source line and a caret,
// and which carries a FormulaError payload so that callers (tests, the server's field
// violations) can read the kind and position without parsing the message.
#ifndef OPPORTUNE_CORE_LOGIC_FORMULA_ERROR_H_
#define OPPORTUNE_CORE_LOGIC_FORMULA_ERROR_H_

#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace opportune::logic {

enum class FormulaErrorKind {
  kEmpty,                // nothing but white space
  kUnexpectedCharacter,  // a character that starts no token
  kUnterminatedQuote,    // "name without its closing quote
  kEmptyName,            // ""
  kUnexpectedToken,      // a token where the grammar expects something else
  kUnexpectedEnd,        // the input stops where the grammar expects more
  kUnclosedParenthesis,  // a ( whose ) never comes; the position is the (
  kNestingTooDeep,       // more nested operators than the parser allows
  kTooManyPropositions,  // more than kMaxPropositions distinct propositions
  kNotCoSafe,            // G or R (or U under negation) remains after NNF
};

absl::string_view FormulaErrorKindName(FormulaErrorKind kind);

struct FormulaError {
  FormulaErrorKind kind;
  int line;    // 1-based
  int column;  // 1-based, in bytes
  int length;  // bytes of the offending text (at least 1)
};

// Builds the status: message with position and caret excerpt of `source`, plus payload.
// `offset` and `length` are byte positions in `source`.
absl::Status MakeFormulaError(FormulaErrorKind kind, absl::string_view source,
                              size_t offset, size_t length, absl::string_view what);

// "LINE:COLUMN: error: WHAT\n  <source line>\n  ^~~" for the byte range
// [offset, offset + length) of `source`; also returns the 1-based line and column.
std::string SourceErrorMessage(absl::string_view source, size_t offset, size_t length,
                               absl::string_view what, int* line, int* column);

// The first line of a message made by SourceErrorMessage, without its position: WHAT.
absl::string_view ErrorWhat(absl::string_view message);

// The payload of a status made by MakeFormulaError, if any.
std::optional<FormulaError> GetFormulaError(const absl::Status& status);

}  // namespace opportune::logic

#endif  // OPPORTUNE_CORE_LOGIC_FORMULA_ERROR_H_
