#include "core/util/outward_decimal.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <system_error>

#include "absl/strings/str_cat.h"

namespace opportune {
namespace {

// Enough places for the exact expansion of every double: the smallest subnormal is
// 2^-1074, whose expansion has 1074 digits after the point.
constexpr int kExactDigits = 1074;

// |x| rounded to `digits` places, towards zero (`away` false) or away from zero.
std::string RoundMagnitude(double magnitude, int digits, bool away) {
  // 309 integer digits at most, the point, the fraction.
  char buffer[309 + 1 + kExactDigits + 8];
  const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof(buffer), magnitude,
                                               std::chars_format::fixed, kExactDigits);
  if (r.ec != std::errc()) return "nan";  // cannot happen: the buffer fits any double
  std::string exact(buffer, r.ptr);
  const size_t point = exact.find('.');
  const size_t keep = point + 1 + size_t(digits);
  const bool inexact = std::any_of(exact.begin() + std::ptrdiff_t(keep), exact.end(),
                                   [](char c) { return c != '0'; });
  std::string out = exact.substr(0, digits == 0 ? point : keep);
  if (away && inexact) {
    // Add one unit in the last kept place, carrying left past the point.
    int i = static_cast<int>(out.size()) - 1;
    for (; i >= 0; --i) {
      if (out[size_t(i)] == '.') continue;
      if (out[size_t(i)] != '9') {
        ++out[size_t(i)];
        break;
      }
      out[size_t(i)] = '0';
    }
    if (i < 0) out.insert(out.begin(), '1');
  }
  return out;
}

std::string Round(double x, int digits, bool up) {
  digits = std::clamp(digits, 0, 17);
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  if (std::signbit(x)) {
    // Rounding a negative number up is rounding its magnitude towards zero.
    std::string magnitude = RoundMagnitude(-x, digits, /*away=*/!up);
    const bool zero = magnitude.find_first_not_of("0.") == std::string::npos;
    return zero ? magnitude : "-" + magnitude;
  }
  return RoundMagnitude(x, digits, /*away=*/up);
}

}  // namespace

std::string RoundDown(double x, int digits) { return Round(x, digits, /*up=*/false); }
std::string RoundUp(double x, int digits) { return Round(x, digits, /*up=*/true); }

std::string OutwardInterval(double lo, double hi, int digits) {
  return absl::StrCat("[", RoundDown(lo, digits), ", ", RoundUp(hi, digits), "]");
}

}  // namespace opportune
