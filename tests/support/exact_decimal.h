// The exact rational that a printed decimal ("-0.166667", "1", "12.50") stands for:
// tests read printed bounds back with it to check that they contain exact values.
#ifndef OPPORTUNE_TESTS_SUPPORT_EXACT_DECIMAL_H_
#define OPPORTUNE_TESTS_SUPPORT_EXACT_DECIMAL_H_

#include <gmpxx.h>

#include <string>

namespace opportune::testing {

inline mpq_class ExactDecimal(const std::string& text) {
  const bool negative = !text.empty() && text[0] == '-';
  std::string digits = text.substr(negative ? 1 : 0);
  const size_t point = digits.find('.');
  size_t places = 0;
  if (point != std::string::npos) {
    places = digits.size() - point - 1;
    digits.erase(point, 1);
  }
  mpz_class scale;
  mpz_ui_pow_ui(scale.get_mpz_t(), 10, places);
  mpq_class value(mpz_class(digits, 10), scale);
  value.canonicalize();
  return negative ? mpq_class(-value) : value;
}

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SUPPORT_EXACT_DECIMAL_H_
