// The outward rounding of printed bounds, against exact rationals (GMP): for doubles
// of every kind (thirds and sixths as the solver's doubles hold them, values one ulp
// away, exact binary fractions, subnormals, negatives, carries into the integer part)
// the printed lower bound read back as an exact decimal is at most the double, the
// upper bound at least, and each is within one unit of the last place shown.
#include "core/util/outward_decimal.h"

#include <gmpxx.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "tests/support/exact_decimal.h"

namespace opportune {
namespace {

using testing::ExactDecimal;

size_t Places(const std::string& text) {
  const size_t point = text.find('.');
  return point == std::string::npos ? 0 : text.size() - point - 1;
}

void ExpectBrackets(double x, int digits) {
  const std::string down = RoundDown(x, digits);
  const std::string up = RoundUp(x, digits);
  const mpq_class exact(x);
  mpz_class scale;
  mpz_ui_pow_ui(scale.get_mpz_t(), 10, size_t(digits));
  const mpq_class unit(1, scale);
  EXPECT_LE(ExactDecimal(down), exact) << x << " down to " << digits << ": " << down;
  EXPECT_GE(ExactDecimal(up), exact) << x << " up to " << digits << ": " << up;
  EXPECT_LT(exact - ExactDecimal(down), unit) << x << " " << down;
  EXPECT_LT(ExactDecimal(up) - exact, unit) << x << " " << up;
  EXPECT_EQ(Places(down), size_t(digits)) << down;
  EXPECT_EQ(Places(up), size_t(digits)) << up;
  // Equal exactly when the double is a decimal of that many places.
  EXPECT_EQ(down == up, ExactDecimal(down) == exact) << x << " " << down << " " << up;
}

TEST(OutwardDecimal, SixthsAndThirdsAreBracketedNotRoundedToNearest) {
  EXPECT_EQ(RoundDown(1.0 / 6), "0.166666");
  EXPECT_EQ(RoundUp(1.0 / 6), "0.166667");
  EXPECT_EQ(RoundDown(1.0 / 3), "0.333333");
  EXPECT_EQ(RoundUp(1.0 / 3), "0.333334");
  EXPECT_EQ(RoundDown(2.0 / 3), "0.666666");
  EXPECT_EQ(RoundUp(2.0 / 3), "0.666667");
  EXPECT_EQ(OutwardInterval(1.0 / 6, 1.0 / 6), "[0.166666, 0.166667]");
  EXPECT_EQ(OutwardInterval(0.5, 0.5), "[0.500000, 0.500000]");
  EXPECT_EQ(OutwardInterval(0, 1), "[0.000000, 1.000000]");
  // The rationals themselves, not only the doubles, lie inside.
  for (const auto& [p, q] : {std::pair{1, 6}, {1, 3}, {2, 3}, {5, 6}, {1, 7}}) {
    const double x = double(p) / q;
    for (double d : {std::nextafter(x, 0.0), x, std::nextafter(x, 1.0)}) {
      EXPECT_LE(ExactDecimal(RoundDown(d)), mpq_class(p, q)) << p << "/" << q;
      EXPECT_GE(ExactDecimal(RoundUp(d)), mpq_class(p, q)) << p << "/" << q;
    }
  }
}

TEST(OutwardDecimal, CarriesAndSigns) {
  EXPECT_EQ(RoundUp(0.9999999), "1.000000");
  EXPECT_EQ(RoundUp(9.9999999, 2), "10.00");
  EXPECT_EQ(RoundDown(0.9999999), "0.999999");
  EXPECT_EQ(RoundUp(std::numeric_limits<double>::denorm_min()), "0.000001");
  EXPECT_EQ(RoundDown(std::numeric_limits<double>::denorm_min()), "0.000000");
  EXPECT_EQ(RoundDown(-1.0 / 6), "-0.166667");
  EXPECT_EQ(RoundUp(-1.0 / 6), "-0.166666");
  EXPECT_EQ(RoundUp(-1e-9), "0.000000");  // no "-0.000000"
  EXPECT_EQ(RoundDown(-0.0), "0.000000");
  EXPECT_EQ(RoundDown(2.5, 0), "2");
  EXPECT_EQ(RoundUp(2.5, 0), "3");
  EXPECT_EQ(RoundDown(std::nan("")), "nan");
  EXPECT_EQ(RoundUp(-std::numeric_limits<double>::infinity()), "-inf");
}

TEST(OutwardDecimal, EveryKindOfDoubleIsBracketedExactly) {
  std::vector<double> values = {0,       1,
                                0.5,     0.1,
                                0.3,     1.0 / 3,
                                2.0 / 3, 1.0 / 6,
                                1e-7,    5e-7,
                                1e-300,  1 - std::numeric_limits<double>::epsilon() / 2,
                                0.125,   12345.678901234,
                                -0.7,    -2.0 / 3};
  std::mt19937_64 random(29);
  std::uniform_real_distribution<double> unit(0, 1);
  for (int i = 0; i < 3000; ++i) {
    const double x = unit(random);
    values.push_back(x);
    values.push_back(std::nextafter(x, 1.0));
    values.push_back(std::ldexp(x, -int(random() % 60)));  // small ones
    values.push_back(double(random() % 1000000) / 1e6);    // decimals as parsed
  }
  for (double x : values) {
    for (int digits : {0, 1, 2, 6, 9, 17}) ExpectBrackets(x, digits);
  }
}

}  // namespace
}  // namespace opportune
