// Hostile model files, each a finding of a mutation fuzzer: counts that overflow,
// numbers out of range, headers that ask for gigabytes, lines without end. Each must be
// a precise error, found before anything large is allocated (the sanitizer build aborts
// on an allocation above its limit, so "before" is checked there too), and every
// message must be valid UTF-8 of bounded size.
#include <cstdio>
#include <fstream>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/mdp/gridworld.h"
#include "core/mdp/json_format.h"
#include "core/mdp/line_reader.h"
#include "core/mdp/model_files.h"
#include "core/mdp/prism_explicit.h"
#include "core/util/bounded_text.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace opportune::mdp {
namespace {

using ::testing::HasSubstr;

constexpr size_t kSmallBudget = size_t{64} << 20;  // what a fuzzer's process affords

bool IsValidUtf8(absl::string_view s) { return EscapeToUtf8(s) == s; }

void ExpectBoundedError(const absl::Status& s, absl::StatusCode code,
                        absl::string_view mentions) {
  EXPECT_EQ(s.code(), code) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr(std::string(mentions)));
  EXPECT_LE(s.message().size(), 1024u);
  EXPECT_TRUE(IsValidUtf8(s.message())) << s.message();
}

absl::Status BuildGrid(const std::string& text, size_t budget = kSmallBudget) {
  absl::StatusOr<GridworldSpec> spec = ParseGridworld(text, "g.grid");
  if (!spec.ok()) return spec.status();
  return BuildGridworld(*spec, nullptr, budget).status();
}

TEST(HostileGridworld, CellsAtTheEdgesOfInt32AreErrorsNotOverflows) {
  // Each used to overflow a 32-bit counter (UBSan) or loop forever eating memory.
  ExpectBoundedError(BuildGrid("size 5 5\nregion f 4,2147483647\n"),
                     absl::StatusCode::kInvalidArgument, "cell 4,2147483647 is outside");
  ExpectBoundedError(BuildGrid("size 5 5\nobstacle 2147483647,0\n"),
                     absl::StatusCode::kInvalidArgument, "cell 2147483647,0 is outside");
  ExpectBoundedError(BuildGrid("size 5 5\nregion a -2147483648..2147483647,0\n"),
                     absl::StatusCode::kInvalidArgument, "is too large");
  ExpectBoundedError(BuildGrid("size 5 5\nregion a 0..2147483647,0..2147483647\n"),
                     absl::StatusCode::kInvalidArgument, "is too large");
  // Ranges that fit one by one but not together.
  std::string many = "size 5 5\n";
  for (int i = 0; i < 9; ++i) absl::StrAppend(&many, "region r", i, " 0..3999,0..3999\n");
  ExpectBoundedError(BuildGrid(many), absl::StatusCode::kInvalidArgument, "cells in all");
  ExpectBoundedError(BuildGrid("size 5 5\nbattery 2147483647\n"),
                     absl::StatusCode::kInvalidArgument, "more than 134217728 states");
}

TEST(HostileGridworld, NanAndInfinityAreNotProbabilities) {
  for (const char* p : {"nan", "-nan", "inf", "-inf", "1.5", "-0.5"}) {
    SCOPED_TRACE(p);
    ExpectBoundedError(
        BuildGrid(absl::StrCat("size 3 3\nstochastic 1,1 stay ", p, " N 1\n")),
        absl::StatusCode::kInvalidArgument, "is not in [0, 1]");
    ExpectBoundedError(
        BuildGrid(absl::StrCat("size 3 3\nstochastic 1,1 stay 0.5 N ", p, "\n")),
        absl::StatusCode::kInvalidArgument, "is not in [0, 1]");
  }
  // The stay outcome is kept when it is a real probability.
  absl::StatusOr<GridworldSpec> spec =
      ParseGridworld("size 3 3\nstochastic 1,1 stay 0.25 N 0.75\n", "g.grid");
  ASSERT_TRUE(spec.ok()) << spec.status();
  EXPECT_TRUE(BuildGridworld(*spec).ok());
}

TEST(HostileGridworld, GridsWithinTheStateLimitButOverTheBudgetAreRefusedUpFront) {
  // Both are within 2^27 states; neither fits 64 MiB, and neither may allocate first.
  ExpectBoundedError(BuildGrid("size 4096 4096\n"), absl::StatusCode::kResourceExhausted,
                     "more than the memory budget of 64 MiB");
  ExpectBoundedError(BuildGrid("size 1 1\nbattery 134217727\n"),
                     absl::StatusCode::kResourceExhausted, "memory budget");
  // The same grid builds under a budget that holds it.
  EXPECT_TRUE(BuildGrid("size 64 64\nbattery 10\n", kSmallBudget).ok());
  // The estimate is an upper bound of what is built: a budget just above it suffices.
  absl::StatusOr<GridworldSpec> spec =
      ParseGridworld("size 64 64\nbattery 10\nstochastic 3,3 N 0.5\n", "g.grid");
  ASSERT_TRUE(spec.ok());
  absl::StatusOr<Mdp> m = BuildGridworld(*spec);
  ASSERT_TRUE(m.ok());
  EXPECT_GE(
      EstimateMdpBytes(64 * 64 * 11, 4 * 64 * 64 * 11, 4 * 64 * 64 * 11 + 16 * 11, 3),
      EstimateMdpBytes(m->num_states(), m->num_choices(), m->num_transitions(), 3));
}

TEST(HostileJson, NumbersBeyondDoubleAreInvalidArgumentNotInternalErrors) {
  for (const char* n : {"1e309", "-1e309", "1E400"}) {
    SCOPED_TRACE(n);
    const std::string text =
        absl::StrCat(R"({"states": [{"choices": [{"action": "a", "transitions": [[0, )",
                     n, R"(]]}]}], "initial": [0]})");
    ExpectBoundedError(ParseMdpJson(text).status(), absl::StatusCode::kInvalidArgument,
                       "model.json");
  }
}

TEST(HostileJson, InvalidUtf8AndLongTokensGiveBoundedValidMessages) {
  for (const std::string& text :
       {std::string("\xff\xfe{{{"), std::string("{\"propositions\": [\"\xc3\xa9\", 1]}"),
        std::string("\xc3\xa9"), std::string(100000, '[') + "\xff",
        "{\"a\": tru" + std::string(100000, 'e')}) {
    absl::Status s = ParseMdpJson(text).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_LE(s.message().size(), 1024u);
    EXPECT_TRUE(IsValidUtf8(s.message())) << s.message();
  }
}

absl::Status Prism(const std::string& tra, size_t budget = kSmallBudget) {
  return ParsePrismExplicit(tra, "0=\"init\"\n0: 0\n", "", nullptr, budget).status();
}

TEST(HostilePrism, HeaderCountsAreCheckedBeforeTheyDriveAllocation) {
  // 23 bytes that used to ask for 48 GB.
  ExpectBoundedError(Prism("2147483648 1 1\n"), absl::StatusCode::kInvalidArgument,
                     "every state needs a choice");
  ExpectBoundedError(Prism("4294967296 4294967296 4294967296\n"),
                     absl::StatusCode::kInvalidArgument, "out of range");
  ExpectBoundedError(Prism("1 99999999999999999 1\n"), absl::StatusCode::kInvalidArgument,
                     "out of range");
  ExpectBoundedError(Prism("1 2 1\n0 0 0 1\n"), absl::StatusCode::kInvalidArgument,
                     "every choice a transition");
  // Used to take 16 s and 3.5 GB before its error.
  ExpectBoundedError(Prism("100000000 1 1\n"), absl::StatusCode::kInvalidArgument,
                     "every state needs a choice");
  // Consistent, but more than the budget: refused before the label file is read.
  ExpectBoundedError(Prism("100000000 100000000 100000000\n"),
                     absl::StatusCode::kResourceExhausted, "memory budget of 64 MiB");
  EXPECT_TRUE(Prism("1 1 1\n0 0 0 1\n").ok());
  // Within the budget alone, over it with the valuations of 64 variables per state.
  std::string vars = "(v0";
  for (int i = 1; i < 64; ++i) absl::StrAppend(&vars, ",v", i);
  vars += ")\n";
  const std::string header = "1000000 1000000 1000000\n";
  EXPECT_EQ(ParsePrismExplicit(header, "0=\"init\"\n0: 0\n", "", nullptr, kSmallBudget)
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);  // read, then short of transitions
  ExpectBoundedError(
      ParsePrismExplicit(header, "0=\"init\"\n0: 0\n", vars, nullptr, kSmallBudget)
          .status(),
      absl::StatusCode::kResourceExhausted, "model.sta: the model with its valuations");
}

TEST(HostilePrism, LinesLongerThanAMebibyteAreErrors) {
  const std::string comment(LineReader::kMaxLineBytes + 10, 'x');
  ExpectBoundedError(Prism("1 1 1\n" + comment + "\n0 0 0 1\n"),
                     absl::StatusCode::kInvalidArgument,
                     "model.tra:2: the line is longer");
  // The same through a file, read in chunks (the reader must not rescan the line from
  // its start per chunk, nor keep it whole).
  const std::string path = ::testing::TempDir() + "/long-line.tra";
  {
    std::ofstream out(path, std::ios::binary);
    out << "1 1 1\n# " << std::string(3 * LineReader::kMaxLineBytes, 'y') << "\n";
  }
  absl::StatusOr<std::unique_ptr<LineReader>> r = LineReader::Open(path);
  ASSERT_TRUE(r.ok());
  absl::string_view line;
  ASSERT_TRUE(*(*r)->Next(line));
  EXPECT_EQ(line, "1 1 1");
  ExpectBoundedError((*r)->Next(line).status(), absl::StatusCode::kInvalidArgument,
                     ":2: the line is longer");
  std::remove(path.c_str());
  // Lines just under the bound still read.
  const std::string ok_line(LineReader::kMaxLineBytes - 1, 'z');
  std::unique_ptr<LineReader> s = LineReader::FromString("a\n" + ok_line + "\nb", "t");
  ASSERT_TRUE(*s->Next(line));
  ASSERT_TRUE(*s->Next(line));
  EXPECT_EQ(line.size(), ok_line.size());
  ASSERT_TRUE(*s->Next(line));
  EXPECT_EQ(line, "b");
}

TEST(HostilePrism, MalformedLinesQuoteABoundedExcerpt) {
  const std::string tra = "1 1 1\n0 0 0 " + std::string(500000, '7') + " \xff\n";
  ExpectBoundedError(Prism(tra), absl::StatusCode::kInvalidArgument,
                     "model.tra:2: expected `source choice target probability");
}

}  // namespace
}  // namespace opportune::mdp
