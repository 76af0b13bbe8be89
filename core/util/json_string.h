// JSON string literals written directly into an output buffer, for exports that stream
// (a DOM of the whole document costs many times its text). Text that is not valid
// UTF-8 (a quoted proposition may hold any bytes) is written as EscapeToUtf8 shows it:
// JSON cannot carry such bytes.
#ifndef OPPORTUNE_CORE_UTIL_JSON_STRING_H_
#define OPPORTUNE_CORE_UTIL_JSON_STRING_H_

#include <string>

#include "absl/strings/str_format.h"
#include "absl/strings/string_view.h"
#include "core/util/bounded_text.h"

namespace opportune {

inline void AppendJsonString(absl::string_view s, std::string& out) {
  const std::string valid = EscapeToUtf8(s);
  out += '"';
  for (char c : valid) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          absl::StrAppendFormat(&out, "\\u%04x", static_cast<unsigned char>(c));
        } else {
          out += c;
        }
    }
  }
  out += '"';
}

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_JSON_STRING_H_
