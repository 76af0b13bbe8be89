// Text that leaves the process (status messages, error details, logs) must be valid
// UTF-8 and of bounded size whatever the input held: protobuf refuses invalid UTF-8 in
// string fields, and gRPC refuses trailers above its metadata limit (8 KiB by default),
// so an error quoting hostile input verbatim never reaches the client.
#ifndef OPPORTUNE_CORE_UTIL_BOUNDED_TEXT_H_
#define OPPORTUNE_CORE_UTIL_BOUNDED_TEXT_H_

#include <cstddef>
#include <string>

#include "absl/strings/string_view.h"

namespace opportune {

// The longest status message the service sends, in bytes (well below gRPC's 8 KiB
// metadata limit, with room for the details that repeat it).
inline constexpr size_t kMaxMessageBytes = 1024;
// The most bytes of user input an error message quotes around a fault.
inline constexpr size_t kExcerptBytes = 40;

// The length of the well-formed UTF-8 sequence (RFC 3629: no overlong forms, no
// surrogates, nothing above U+10FFFF) starting at s[0], or 0 when there is none.
size_t Utf8SequenceLength(absl::string_view s);

// `s` with every byte that is not part of a well-formed UTF-8 sequence written as
// `\xNN`, and control characters other than newline and tab as `\xNN` too.
std::string EscapeToUtf8(absl::string_view s);

// At most `max_bytes` bytes of valid UTF-8 saying what `s` holds: EscapeToUtf8(s) when
// that fits, else its head cut at a character boundary and
// " ... (N bytes in all)". Never longer than max_bytes (max_bytes >= 64).
std::string BoundedText(absl::string_view s, size_t max_bytes = kMaxMessageBytes);

// A quotation of user input for an error message: `s` itself when it has at most
// `max_bytes` bytes, else its first max_bytes bytes (at a character boundary) and
// "...". Escaped as EscapeToUtf8 does.
std::string QuoteExcerpt(absl::string_view s, size_t max_bytes = kExcerptBytes);

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_BOUNDED_TEXT_H_
