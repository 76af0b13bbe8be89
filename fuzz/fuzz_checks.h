// What every fuzz target asserts besides "no crash, no leak, no undefined behaviour,
// within the time and memory limits": errors are bounded, valid UTF-8 and carry a
// message. A violation traps, so the fuzzer records the input.
#ifndef OPPORTUNE_FUZZ_FUZZ_CHECKS_H_
#define OPPORTUNE_FUZZ_FUZZ_CHECKS_H_

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "core/util/bounded_text.h"

namespace opportune::fuzz {

// Core messages: an excerpt of the input, a position and a sentence or two.
inline constexpr size_t kMaxCoreMessageBytes = 2048;

inline void Require(bool ok, const char* what, absl::string_view detail = "") {
  if (ok) return;
  std::fprintf(stderr, "fuzz check failed: %s\n%.*s\n", what,
               static_cast<int>(std::min<size_t>(detail.size(), 4096)), detail.data());
  __builtin_trap();
}

inline void CheckError(const absl::Status& s, size_t max_bytes = kMaxCoreMessageBytes) {
  if (s.ok()) return;
  Require(!s.message().empty(), "an error without a message");
  Require(s.message().size() <= max_bytes, "an error message above its bound",
          s.message());
  Require(EscapeToUtf8(s.message()) == s.message(),
          "an error message that is not valid UTF-8 (or holds control characters)",
          s.message());
  Require(
      s.code() != absl::StatusCode::kInternal && s.code() != absl::StatusCode::kUnknown,
      "an internal error for input", s.message());
}

// A stop function for work that must end within `seconds` of the input's start: long
// inputs hit it instead of libFuzzer's -timeout (which would report them as hangs).
inline std::function<bool()> StopAfter(double seconds) {
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::microseconds(static_cast<int64_t>(seconds * 1e6));
  return [end] { return std::chrono::steady_clock::now() > end; };
}

// A budget small enough for a fuzzer's process (run with -rss_limit_mb=2048).
inline constexpr size_t kModelBudgetBytes = size_t{64} << 20;

}  // namespace opportune::fuzz

#endif  // OPPORTUNE_FUZZ_FUZZ_CHECKS_H_
