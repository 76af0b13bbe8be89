// Certified bounds printed as decimals without losing the certificate: a lower bound
// is rounded down and an upper bound up, so the printed interval, read as exact
// decimals, contains the interval of doubles it prints, and with it the value the
// doubles certify. Rounding to nearest (printf's "%.6f") can move a bound past the
// value: 1/6 in [0.16666666666666666, 0.16666666666666669] prints as
// [0.166667, 0.166667], which excludes 1/6.
//
// Exact: a double is a dyadic rational with a finite decimal expansion, which
// std::to_chars prints in full; the rounding then acts on those digits alone.
#ifndef OPPORTUNE_CORE_UTIL_OUTWARD_DECIMAL_H_
#define OPPORTUNE_CORE_UTIL_OUTWARD_DECIMAL_H_

#include <string>

namespace opportune {

// The digits after the point that bounds are shown with: the solver certifies
// intervals to 1e-6 by default, so six digits keep an interval's width visible.
inline constexpr int kBoundDigits = 6;

// `x` rounded towards negative infinity (RoundDown) or positive infinity (RoundUp) to
// `digits` places after the point (0 to 17), in fixed notation: RoundDown(1.0 / 6, 6)
// is "0.166666", RoundUp(1.0 / 6, 6) is "0.166667". NaN and infinities print as
// "nan", "inf", "-inf".
std::string RoundDown(double x, int digits = kBoundDigits);
std::string RoundUp(double x, int digits = kBoundDigits);

// "[lo, hi]", lo rounded down and hi up: what every printed probability interval
// goes through.
std::string OutwardInterval(double lo, double hi, int digits = kBoundDigits);

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_OUTWARD_DECIMAL_H_
