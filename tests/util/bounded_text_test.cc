// Bounded, valid UTF-8 text: the UTF-8 check against a by-definition decoder on every
// 1- to 3-byte string and on random longer ones; the bounds of BoundedText and
// QuoteExcerpt at every size; and the source excerpts of errors on hostile lines.
#include "core/util/bounded_text.h"

#include <random>
#include <string>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "core/logic/formula_error.h"
#include "core/logic/scltl.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace opportune {
namespace {

using ::testing::HasSubstr;

// UTF-8 by definition: decode a code point and check it re-encodes to the same bytes
// with the shortest form, is no surrogate and is at most U+10FFFF.
size_t OracleLength(const std::string& s, size_t i) {
  const auto b = [&](size_t k) { return static_cast<unsigned char>(s[k]); };
  size_t n = 0;
  uint32_t cp = 0;
  if (b(i) < 0x80) return 1;
  if ((b(i) & 0xE0) == 0xC0) {
    n = 2;
    cp = b(i) & 0x1F;
  } else if ((b(i) & 0xF0) == 0xE0) {
    n = 3;
    cp = b(i) & 0x0F;
  } else if ((b(i) & 0xF8) == 0xF0) {
    n = 4;
    cp = b(i) & 0x07;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  for (size_t k = 1; k < n; ++k) {
    if ((b(i + k) & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (b(i + k) & 0x3F);
  }
  const size_t shortest = cp < 0x80 ? 1 : cp < 0x800 ? 2 : cp < 0x10000 ? 3 : 4;
  if (shortest != n || (cp >= 0xD800 && cp <= 0xDFFF) || cp > 0x10FFFF) return 0;
  return n;
}

bool OracleValid(const std::string& s) {
  for (size_t i = 0; i < s.size();) {
    const size_t n = OracleLength(s, i);
    if (n == 0) return false;
    i += n;
  }
  return true;
}

TEST(Utf8, SequenceLengthsAgreeWithTheDefinition) {
  // Every string of one to three bytes from a set that covers each lead and
  // continuation boundary, and 200,000 random strings of up to 8 bytes.
  const std::vector<unsigned char> bytes = {
      0x00, 0x41, 0x7F, 0x80, 0x8F, 0x90, 0x9F, 0xA0, 0xBF, 0xC0, 0xC1, 0xC2,
      0xDF, 0xE0, 0xE1, 0xED, 0xEE, 0xEF, 0xF0, 0xF1, 0xF4, 0xF5, 0xFF};
  auto check = [](const std::string& s) {
    EXPECT_EQ(Utf8SequenceLength(s), OracleLength(s, 0)) << absl::CEscape(s);
  };
  for (unsigned char a : bytes) {
    check(std::string(1, static_cast<char>(a)));
    for (unsigned char b : bytes) {
      check(std::string{static_cast<char>(a), static_cast<char>(b)});
      for (unsigned char c : bytes) {
        check(std::string{static_cast<char>(a), static_cast<char>(b),
                          static_cast<char>(c)});
        for (unsigned char d : {0x80, 0xBF, 0x41}) {
          check(std::string{static_cast<char>(a), static_cast<char>(b),
                            static_cast<char>(c), static_cast<char>(d)});
        }
      }
    }
  }
  std::mt19937 rng(18);
  for (int i = 0; i < 200000; ++i) {
    std::string s(1 + rng() % 8, '\0');
    for (char& c : s)
      c = static_cast<char>(rng() % 2 ? 0x80 + rng() % 0x80 : rng() % 256);
    check(s);
    const std::string escaped = EscapeToUtf8(s);
    EXPECT_TRUE(OracleValid(escaped)) << absl::CEscape(s);
    // Valid text without control characters passes unchanged.
    bool controls = false;
    for (char c : s) {
      const auto u = static_cast<unsigned char>(c);
      controls |= (u < 0x20 && c != '\n' && c != '\t') || u == 0x7F;
    }
    if (OracleValid(s) && !controls) {
      EXPECT_EQ(escaped, s);
    }
  }
}

TEST(Utf8, EscapesInvalidBytesAndControlsReadably) {
  EXPECT_EQ(EscapeToUtf8("\xff\xfe{{{"), "\\xff\\xfe{{{");
  EXPECT_EQ(EscapeToUtf8("caf\xc3\xa9"), "caf\xc3\xa9");  // é stays é
  EXPECT_EQ(EscapeToUtf8("a\x1b[31mb\n\tc"), "a\\x1b[31mb\n\tc");
  EXPECT_EQ(EscapeToUtf8("\xed\xa0\x80"), "\\xed\\xa0\\x80");  // a surrogate
  EXPECT_EQ(EscapeToUtf8("\xc0\xaf"), "\\xc0\\xaf");           // an overlong /
}

TEST(BoundedText, NeverExceedsItsBoundAndSaysHowLongTheTextWas) {
  std::mt19937 rng(7);
  for (size_t max : {64u, 100u, 1024u}) {
    for (size_t len : {0u, 1u, 63u, 64u, 65u, 1000u, 1024u, 1025u, 12000000u}) {
      std::string s(len, 'a');
      for (char& c : s)
        c = static_cast<char>(rng() % 3 == 0 ? 0xC3 : rng() % 3 ? 0xA9 : 'x');
      const std::string b = BoundedText(s, max);
      EXPECT_LE(b.size(), max);
      EXPECT_TRUE(OracleValid(b));
      if (EscapeToUtf8(s).size() > max) {
        EXPECT_THAT(b, HasSubstr(absl::StrCat("(", len, " bytes in all)")));
      } else {
        EXPECT_EQ(b, EscapeToUtf8(s));
      }
    }
  }
}

TEST(QuoteExcerpt, CutsAtACharacterBoundary) {
  EXPECT_EQ(QuoteExcerpt("short"), "short");
  const std::string e = "\xc3\xa9";
  std::string s;
  for (int i = 0; i < 100; ++i) s += e;
  const std::string q = QuoteExcerpt(s, 41);  // 41 falls inside the 21st é
  EXPECT_EQ(q, s.substr(0, 40) + "...");
  EXPECT_TRUE(OracleValid(q));
}

TEST(SourceErrors, ALongLineIsQuotedAroundTheFaultOnly) {
  // 12 MB on one line with the fault in the middle: the message names line and column
  // and shows a few dozen bytes each side, with the caret under the fault.
  std::string source(6000000, 'a');
  source += " & & b ";
  source += std::string(6000000, 'c');
  int line = 0;
  int column = 0;
  const std::string m =
      logic::SourceErrorMessage(source, 6000003, 1, "unexpected `&`", &line, &column);
  EXPECT_EQ(line, 1);
  EXPECT_EQ(column, 6000004);
  EXPECT_LE(m.size(), 300u);
  EXPECT_THAT(m, HasSubstr("1:6000004: error: unexpected `&`"));
  EXPECT_THAT(m, HasSubstr("..." + std::string(37, 'a') + " & & b " +
                           std::string(36, 'c') + "..."));
  // The caret sits under the second `&`: after "  ...", 37 a's and " & ".
  const size_t caret_line = m.rfind('\n');
  EXPECT_EQ(m.substr(caret_line + 1), std::string(2 + 3 + 37 + 3, ' ') + "^");
}

TEST(SourceErrors, FormulasWithHostileBytesGiveValidBoundedMessages) {
  const std::vector<std::string> inputs = {
      std::string(10000, '(') + "a",    // unclosed parentheses, deeply nested
      std::string(200000, '!'),         // negations without an operand
      "a & \xff\xfe",                   // invalid UTF-8
      "caf\xc3\xa9 & b",                // é in a name
      "G " + std::string(100000, 'p'),  // a long non-co-safe subformula
      "\"" + std::string(100000, 'q'),  // an unterminated quote
  };
  for (const std::string& in : inputs) {
    logic::FormulaStore store;
    absl::StatusOr<logic::Formula> f = logic::ParseScLtl(in, store);
    ASSERT_FALSE(f.ok());
    EXPECT_LE(f.status().message().size(), 1024u) << f.status().message().substr(0, 200);
    EXPECT_TRUE(OracleValid(std::string(f.status().message())));
  }
}

}  // namespace
}  // namespace opportune
