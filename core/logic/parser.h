// Parser of the formula language (grammar and precedences: docs/formulas.md).
//
//   formula := equiv
//   equiv   := implies [ "<->" equiv ]          (right-associative, binds loosest)
//   implies := or [ "->" implies ]              (right-associative)
//   or      := and { "|" and }
//   and     := until { "&" until }
//   until   := unary [ ("U" | "R") until ]      (right-associative)
//   unary   := ("!" | "X" | "F" | "G") unary | atom
//   atom    := "true" | "false" | "1" | "0" | name | "(" formula ")"
//   name    := [A-Za-z_][A-Za-z0-9_]* (not a keyword) | '"' any characters but '"' '"'
//
// Aliases: "&&" for "&", "||" for "|", "=>" for "->", "<=>" for "<->". Keywords are
// case-sensitive, so "f" and "x" are propositions; a proposition literally named F (as
// in the paper's region F) is written "F" in quotes.
#ifndef OPPORTUNE_CORE_LOGIC_PARSER_H_
#define OPPORTUNE_CORE_LOGIC_PARSER_H_

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/logic/syntax_tree.h"

namespace opportune::logic {

// Deepest recursion of the parser (about four levels per parenthesis, one per unary
// operator); deeper input is rejected, so the stack stays bounded on any input.
inline constexpr int kMaxParseDepth = 2000;

// Parses `text` into a syntax tree, or fails with a FormulaError status (kind, line,
// column, caret excerpt and what was expected).
absl::StatusOr<SyntaxTree> ParseSyntaxTree(absl::string_view text);

}  // namespace opportune::logic

#endif  // OPPORTUNE_CORE_LOGIC_PARSER_H_
