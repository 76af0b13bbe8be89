// A catalogue of malformed and non-co-safe formulas: each must be rejected with the
// exact error kind and position, a message that shows the position and a caret, and
// never a crash (the suite also runs under ASan and UBSan).
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/automata/translate.h"
#include "core/logic/formula_error.h"
#include "gtest/gtest.h"

namespace opportune::logic {
namespace {

struct BadCase {
  std::string text;
  FormulaErrorKind kind;
  int line;
  int column;
  std::string mentions;  // a fragment the message must contain
};

std::string Repeat(const std::string& s, int n) {
  std::string out;
  for (int i = 0; i < n; ++i) out += s;
  return out;
}

std::string ManyPropositions(int n) {
  std::string s;
  for (int i = 0; i < n; ++i) absl::StrAppend(&s, i > 0 ? " | " : "", "p", i);
  return s;
}

const std::vector<BadCase>& Catalogue() {
  using K = FormulaErrorKind;
  static const auto* cases = new std::vector<BadCase>{
      {"", K::kEmpty, 1, 1, "empty formula"},
      {"   \n  ", K::kEmpty, 1, 1, "empty formula"},
      {"a &", K::kUnexpectedEnd, 1, 4, "expected a formula"},
      {"& a", K::kUnexpectedToken, 1, 1, "unexpected `&`"},
      {"(a", K::kUnclosedParenthesis, 1, 1, "never closed"},
      {"a)", K::kUnexpectedToken, 1, 2, "unmatched `)`"},
      {"a b", K::kUnexpectedToken, 1, 3, "expected an operator"},
      {"a $ b", K::kUnexpectedCharacter, 1, 3, "unexpected character `$`"},
      {"\"abc", K::kUnterminatedQuote, 1, 1, "unterminated"},
      {"\"a\nb\"", K::kUnterminatedQuote, 1, 1, "unterminated"},
      {"\"\" U a", K::kEmptyName, 1, 1, "empty proposition name"},
      {"G a", K::kNotCoSafe, 1, 1, "`G a` is not syntactically co-safe"},
      {"a R b", K::kNotCoSafe, 1, 1, "R (release)"},
      {"F a & !F b", K::kNotCoSafe, 1, 7, "`!F b`"},
      {"!(a U b)", K::kNotCoSafe, 1, 1, "`!a R !b`"},
      {"F G a", K::kNotCoSafe, 1, 3, "`G a`"},
      {"a U G b", K::kNotCoSafe, 1, 5, "`G b`"},
      {"!(a -> F b)", K::kNotCoSafe, 1, 8, "under a negation"},
      {"a <-> F b", K::kNotCoSafe, 1, 7, "`G !b`"},
      {"X", K::kUnexpectedEnd, 1, 2, "unexpected end of input"},
      {"a U", K::kUnexpectedEnd, 1, 4, "unexpected end of input"},
      {"U a", K::kUnexpectedToken, 1, 1, "unexpected `U`"},
      {"()", K::kUnexpectedToken, 1, 2, "unexpected `)`"},
      {"a & (b | )", K::kUnexpectedToken, 1, 10, "expected a formula"},
      {"F a &\n  (b | c\n", K::kUnclosedParenthesis, 2, 3, "never closed"},
      {"F a &\n  (b |\n", K::kUnexpectedEnd, 3, 1, "unexpected end of input"},
      {"F a\n& G b", K::kNotCoSafe, 2, 3, "`G b`"},
      {"1a", K::kUnexpectedCharacter, 1, 1, "cannot start with a digit"},
      {"a -", K::kUnexpectedCharacter, 1, 3, "unexpected character `-`"},
      {"a <- b", K::kUnexpectedCharacter, 1, 3, "unexpected character `<`"},
      {"a\t\tb", K::kUnexpectedToken, 1, 4, "unexpected `b`"},
      {"a \x01", K::kUnexpectedCharacter, 1, 3, "unexpected byte 0x01"},
      {"F a | X", K::kUnexpectedEnd, 1, 8, "unexpected end"},
      {"a ->", K::kUnexpectedEnd, 1, 5, "unexpected end"},
      {"(a U b", K::kUnclosedParenthesis, 1, 1, "never closed"},
      {"(a U b))", K::kUnexpectedToken, 1, 8, "unmatched `)`"},
      {"F (a & b c)", K::kUnexpectedToken, 1, 10, "to close the `(` at column 3"},
      {"!", K::kUnexpectedEnd, 1, 2, "unexpected end"},
      {"true false", K::kUnexpectedToken, 1, 6, "unexpected `false`"},
      {"G(a -> F b)", K::kNotCoSafe, 1, 1, "G (always)"},
      {"(a U b) R c", K::kNotCoSafe, 1, 1, "R (release)"},
      {Repeat("(", 3000) + "a" + Repeat(")", 3000), K::kNestingTooDeep, 1, 0,
       "nested too deeply"},
      {Repeat("!", 5000) + "a", K::kNestingTooDeep, 1, 0, "nested too deeply"},
      {ManyPropositions(65), K::kTooManyPropositions, 1, 375, "at most 64"},
  };
  return *cases;
}

TEST(BadInput, EveryCaseHasItsKindPositionAndCaret) {
  ASSERT_GE(Catalogue().size(), 25u);
  for (const BadCase& c : Catalogue()) {
    SCOPED_TRACE(c.text.size() > 60 ? c.text.substr(0, 60) + "..." : c.text);
    absl::StatusOr<automata::Dfa> dfa = automata::TranslateScLtl(c.text);
    ASSERT_FALSE(dfa.ok());
    const std::optional<FormulaError> error = GetFormulaError(dfa.status());
    ASSERT_TRUE(error.has_value()) << dfa.status();
    EXPECT_EQ(FormulaErrorKindName(error->kind), FormulaErrorKindName(c.kind))
        << dfa.status();
    EXPECT_EQ(error->line, c.line) << dfa.status();
    // Column 0 in the table: "somewhere"; the exact column depends on the depth limit.
    if (c.column > 0 && c.kind != FormulaErrorKind::kNestingTooDeep) {
      EXPECT_EQ(error->column, c.column) << dfa.status();
    }
    const std::string message(dfa.status().message());
    EXPECT_NE(message.find(absl::StrCat(error->line, ":", error->column, ": error: ")),
              std::string::npos)
        << message;
    EXPECT_NE(message.find('^'), std::string::npos) << message;
    EXPECT_NE(message.find(c.mentions), std::string::npos) << message;
    EXPECT_EQ(dfa.status().code(), c.kind == FormulaErrorKind::kTooManyPropositions
                                       ? absl::StatusCode::kResourceExhausted
                                       : absl::StatusCode::kInvalidArgument);
  }
}

TEST(BadInput, CaretPointsAtTheOffendingText) {
  absl::StatusOr<automata::Dfa> dfa = automata::TranslateScLtl("F a & !F b");
  ASSERT_FALSE(dfa.ok());
  EXPECT_NE(std::string(dfa.status().message()).find("  F a & !F b\n        ^~~~"),
            std::string::npos)
      << dfa.status().message();
}

TEST(BadInput, CoSafeDespiteGAndRAsWritten) {
  // G and R are fine where negation turns them into F and U, or where they simplify.
  for (const char* ok : {"!G a", "!(a R b)", "G true", "G !a -> F b", "a R true",
                         "!(a -> G b)", "!(G a & G b)", "X !G a", "!(G a | G b)"}) {
    EXPECT_TRUE(automata::TranslateScLtl(ok).ok()) << ok;
  }
}

TEST(BadInput, RandomGarbageNeverCrashes) {
  // Random byte strings from the formula alphabet: every one parses or fails cleanly.
  const std::string alphabet = "abFGXUR!&|()<->\"01 \n\t$";
  uint64_t state = 12345;
  int rejected = 0;
  for (int i = 0; i < 5000; ++i) {
    std::string s;
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    const int len = static_cast<int>((state >> 33) % 24);
    for (int k = 0; k < len; ++k) {
      state = state * 6364136223846793005ULL + 1442695040888963407ULL;
      s += alphabet[(state >> 33) % alphabet.size()];
    }
    absl::StatusOr<automata::Dfa> dfa = automata::TranslateScLtl(s);
    if (!dfa.ok()) {
      ++rejected;
      EXPECT_TRUE(GetFormulaError(dfa.status()).has_value()) << s << ": " << dfa.status();
    }
  }
  EXPECT_GT(rejected, 1000);
}

}  // namespace
}  // namespace opportune::logic
