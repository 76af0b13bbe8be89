#include "core/logic/formula_error.h"

#include <algorithm>
#include <array>
#include <vector>

#include "absl/strings/cord.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/types/optional.h"
#include "core/util/bounded_text.h"

namespace opportune::logic {
namespace {

constexpr absl::string_view kPayloadUrl = "type.opportune.dev/opportune.FormulaError";

}  // namespace

absl::string_view FormulaErrorKindName(FormulaErrorKind kind) {
  switch (kind) {
    case FormulaErrorKind::kEmpty:
      return "empty";
    case FormulaErrorKind::kUnexpectedCharacter:
      return "unexpected_character";
    case FormulaErrorKind::kUnterminatedQuote:
      return "unterminated_quote";
    case FormulaErrorKind::kEmptyName:
      return "empty_name";
    case FormulaErrorKind::kUnexpectedToken:
      return "unexpected_token";
    case FormulaErrorKind::kUnexpectedEnd:
      return "unexpected_end";
    case FormulaErrorKind::kUnclosedParenthesis:
      return "unclosed_parenthesis";
    case FormulaErrorKind::kNestingTooDeep:
      return "nesting_too_deep";
    case FormulaErrorKind::kTooManyPropositions:
      return "too_many_propositions";
    case FormulaErrorKind::kNotCoSafe:
      return "not_co_safe";
  }
  return "unknown";
}

std::string SourceErrorMessage(absl::string_view source, size_t offset, size_t length,
                               absl::string_view what, int* line_out, int* column_out) {
  offset = std::min(offset, source.size());
  const size_t line_start = offset == 0 ? 0 : [&] {
    const size_t nl = source.rfind('\n', offset - 1);
    return nl == absl::string_view::npos ? size_t{0} : nl + 1;
  }();
  size_t line_end = source.find('\n', offset);
  if (line_end == absl::string_view::npos) line_end = source.size();
  const int64_t line =
      1 +
      std::count(source.begin(), source.begin() + static_cast<ptrdiff_t>(offset), '\n');
  const int64_t column = 1 + static_cast<int64_t>(offset - line_start);
  length =
      std::max<size_t>(1, std::min(length, line_end > offset ? line_end - offset : 1));
  // A bounded window of the line around the fault: a megabyte-long line quotes a few
  // dozen bytes on either side, cut at character boundaries.
  auto is_continuation = [&](size_t i) {
    return i < source.size() && (static_cast<unsigned char>(source[i]) & 0xC0) == 0x80;
  };
  size_t begin = offset - std::min(offset - line_start, kExcerptBytes);
  while (begin < offset && is_continuation(begin)) ++begin;
  size_t end = offset + std::min(line_end - offset, kExcerptBytes);
  while (end > offset && end < line_end && is_continuation(end)) --end;
  std::string before = EscapeToUtf8(source.substr(begin, offset - begin));
  std::string after = EscapeToUtf8(source.substr(offset, end - offset));
  // Tabs would misalign the caret; show them as single spaces.
  std::replace(before.begin(), before.end(), '\t', ' ');
  std::replace(after.begin(), after.end(), '\t', ' ');
  const absl::string_view lead = begin > line_start ? "..." : "";
  const absl::string_view trail = end < line_end ? "..." : "";
  // The caret goes under characters, not bytes.
  auto width = [](absl::string_view s) {
    return static_cast<size_t>(std::count_if(s.begin(), s.end(), [](char c) {
      return (static_cast<unsigned char>(c) & 0xC0) != 0x80;
    }));
  };
  std::string caret(lead.size() + width(before), ' ');
  caret += '^';
  const size_t shown = std::max<size_t>(1, std::min(length, width(after)));
  if (shown > 1) caret.append(shown - 1, '~');
  if (line_out != nullptr)
    *line_out = static_cast<int>(std::min<int64_t>(line, INT32_MAX));
  if (column_out != nullptr) {
    *column_out = static_cast<int>(std::min<int64_t>(column, INT32_MAX));
  }
  return absl::StrCat(line, ":", column,
                      ": error: ", BoundedText(what, kMaxMessageBytes / 2), "\n  ", lead,
                      before, after, trail, "\n  ", caret);
}

absl::string_view ErrorWhat(absl::string_view message) {
  const size_t start = message.find(": error: ");
  if (start == absl::string_view::npos) return message.substr(0, message.find('\n'));
  const absl::string_view rest = message.substr(start + 9);
  return rest.substr(0, rest.find('\n'));
}

absl::Status MakeFormulaError(FormulaErrorKind kind, absl::string_view source,
                              size_t offset, size_t length, absl::string_view what) {
  int line = 0;
  int column = 0;
  std::string message = SourceErrorMessage(source, offset, length, what, &line, &column);
  // The caret's length, as SourceErrorMessage clamped it.
  const size_t tilde = message.rfind('^');
  const int shown = 1 + static_cast<int>(message.size() - tilde - 1);
  absl::Status status(kind == FormulaErrorKind::kTooManyPropositions
                          ? absl::StatusCode::kResourceExhausted
                          : absl::StatusCode::kInvalidArgument,
                      message);
  status.SetPayload(kPayloadUrl, absl::Cord(absl::StrCat(static_cast<int>(kind), ":",
                                                         line, ":", column, ":", shown)));
  return status;
}

std::optional<FormulaError> GetFormulaError(const absl::Status& status) {
  absl::optional<absl::Cord> payload = status.GetPayload(kPayloadUrl);
  if (!payload.has_value()) return std::nullopt;
  const std::vector<std::string> parts = absl::StrSplit(std::string(*payload), ':');
  std::array<int, 4> values{};
  if (parts.size() != 4) return std::nullopt;
  for (int i = 0; i < 4; ++i) {
    if (!absl::SimpleAtoi(parts[i], &values[i])) return std::nullopt;
  }
  return FormulaError{static_cast<FormulaErrorKind>(values[0]), values[1], values[2],
                      values[3]};
}

}  // namespace opportune::logic
