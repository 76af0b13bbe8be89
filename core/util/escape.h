// Backslash-escaping of `"` and `\` for the quoted strings of DOT and HOA.
#ifndef OPPORTUNE_CORE_UTIL_ESCAPE_H_
#define OPPORTUNE_CORE_UTIL_ESCAPE_H_

#include <string>

#include "absl/strings/string_view.h"

namespace opportune {

inline std::string EscapeQuotes(absl::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out;
}

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_ESCAPE_H_
