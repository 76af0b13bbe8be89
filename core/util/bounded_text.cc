#include "core/util/bounded_text.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace opportune {
namespace {

bool IsContinuation(unsigned char c) { return (c & 0xC0) == 0x80; }

// Appends the escaped form of s[0 .. end) to out and returns the bytes of s consumed,
// stopping before a character that would make out longer than `limit`.
size_t AppendEscaped(absl::string_view s, size_t limit, std::string& out) {
  size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    const size_t n = Utf8SequenceLength(s.substr(i));
    const bool control = n == 1 && (c < 0x20 || c == 0x7F) && c != '\n' && c != '\t';
    if (n == 0 || control) {
      if (out.size() + 4 > limit) break;
      absl::StrAppendFormat(&out, "\\x%02x", c);
      ++i;
      continue;
    }
    if (out.size() + n > limit) break;
    out.append(s.data() + i, n);
    i += n;
  }
  return i;
}

}  // namespace

size_t Utf8SequenceLength(absl::string_view s) {
  if (s.empty()) return 0;
  const auto b = [&](size_t i) { return static_cast<unsigned char>(s[i]); };
  const unsigned char c = b(0);
  if (c < 0x80) return 1;
  size_t n = 0;
  unsigned char lo = 0x80;  // the second byte's range, narrowed to exclude overlong
  unsigned char hi = 0xBF;  // forms, surrogates and code points above U+10FFFF
  if (c >= 0xC2 && c <= 0xDF) {
    n = 2;
  } else if (c >= 0xE0 && c <= 0xEF) {
    n = 3;
    if (c == 0xE0) lo = 0xA0;
    if (c == 0xED) hi = 0x9F;
  } else if (c >= 0xF0 && c <= 0xF4) {
    n = 4;
    if (c == 0xF0) lo = 0x90;
    if (c == 0xF4) hi = 0x8F;
  } else {
    return 0;
  }
  if (s.size() < n || b(1) < lo || b(1) > hi) return 0;
  for (size_t i = 2; i < n; ++i) {
    if (!IsContinuation(b(i))) return 0;
  }
  return n;
}

std::string EscapeToUtf8(absl::string_view s) {
  std::string out;
  out.reserve(s.size());
  AppendEscaped(s, std::string::npos, out);
  return out;
}

std::string BoundedText(absl::string_view s, size_t max_bytes) {
  max_bytes = std::max<size_t>(max_bytes, 64);
  std::string out;
  out.reserve(std::min(max_bytes, s.size() * 4));
  const std::string tail = absl::StrCat(" ... (", s.size(), " bytes in all)");
  if (AppendEscaped(s, max_bytes, out) == s.size()) return out;
  // Did not fit: cut again leaving room for the tail.
  out.clear();
  AppendEscaped(s, max_bytes - std::min(max_bytes, tail.size()), out);
  return out + tail;
}

std::string QuoteExcerpt(absl::string_view s, size_t max_bytes) {
  size_t cut = std::min(max_bytes, s.size());
  // Cut before a character, not inside one (at most 3 continuation bytes back).
  for (int back = 0; back < 3 && cut > 0 && cut < s.size() &&
                     IsContinuation(static_cast<unsigned char>(s[cut]));
       ++back) {
    --cut;
  }
  std::string out;
  AppendEscaped(s.substr(0, cut), std::string::npos, out);
  if (cut < s.size()) out += "...";
  return out;
}

}  // namespace opportune
