// Escaping: backslashes for the quoted strings of DOT and HOA; entities for XML/SVG.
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

// &, <, >, " and ' as XML entities.
inline std::string EscapeXml(absl::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_ESCAPE_H_
