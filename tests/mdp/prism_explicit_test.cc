// PRISM explicit import: a small model read correctly, and malformed files rejected
// with the file, line and what is wrong.
#include "core/mdp/prism_explicit.h"

#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace opportune::mdp {
namespace {

using ::testing::HasSubstr;

const char* kTra =
    "# Transitions (MDP)\n"
    "3 4 6\n"
    "0 0 1 0.5 go\n"
    "0 0 2 0.5 go\n"
    "0 1 0 1 wait\n"
    "1 0 1 1\n"
    "2 0 0 0.25 back\n"
    "2 0 2 0.75 back\n";
const char* kLab = "0=\"init\" 1=\"deadlock\" 2=\"goal\"\n0: 0\n1: 1 2\n";

TEST(PrismExplicit, ReadsAModel) {
  absl::StatusOr<Mdp> m = ParsePrismExplicit(kTra, kLab);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->num_states(), 3u);
  EXPECT_EQ(m->num_choices(), 4u);
  EXPECT_EQ(m->num_transitions(), 6u);
  EXPECT_EQ(m->propositions(), (std::vector<std::string>{"init", "deadlock", "goal"}));
  EXPECT_EQ(m->initial_states(), (std::vector<StateIndex>{0}));
  EXPECT_EQ(m->choice_end(0) - m->choice_begin(0), 2u);
  EXPECT_EQ(m->action(m->choice_begin(0)), "go");
  EXPECT_EQ(m->action(m->choice_begin(0) + 1), "wait");
  EXPECT_EQ(m->action(m->choice_begin(1)), "");
  EXPECT_EQ(m->label(1), Label{0b110});
  EXPECT_EQ(m->successor(m->transition_begin(m->choice_begin(2))), 0u);
  EXPECT_DOUBLE_EQ(m->probability(m->transition_begin(m->choice_begin(2))), 0.25);
}

struct Bad {
  const char* name;
  std::string tra;
  std::string lab;
  std::string mentions;
};

TEST(PrismExplicit, MalformedFilesAreRejectedPrecisely) {
  const std::string lab = kLab;
  const std::vector<Bad> cases = {
      {"header", "3 4\n", lab, "model.tra:1: expected `states choices transitions`"},
      {"counts", "3 4 7\n0 0 1 0.5 go\n0 0 2 0.5 go\n0 1 0 1\n1 0 1 1\n2 0 0 1\n", lab,
       "announces 4 choices and 7 transitions, the file has 4 and 5"},
      {"probability", "3 3 3\n0 0 1 1.5\n1 0 1 1\n2 0 2 1\n", lab,
       "model.tra:2: probability 1.5 is not in (0, 1]"},
      {"zero probability", "3 3 3\n0 0 1 0\n1 0 1 1\n2 0 2 1\n", lab, "is not in (0, 1]"},
      {"sum", "3 3 4\n0 0 1 0.5\n0 0 2 0.4\n1 0 1 1\n2 0 2 1\n", lab,
       "state 0, choice 0: probabilities sum to 0.9"},
      {"target range", "3 3 3\n0 0 7 1\n1 0 1 1\n2 0 2 1\n", lab,
       "model.tra:2: state 7 is out of range"},
      {"unsorted", "3 3 3\n1 0 1 1\n0 0 1 1\n2 0 2 1\n", lab,
       "model.tra:3: transitions are not sorted"},
      {"choice gap", "3 3 3\n0 0 1 1\n0 2 1 1\n2 0 2 1\n", lab,
       "model.tra:3: state 0: choice 2 follows choice 0"},
      {"no choice", "3 2 2\n0 0 1 1\n2 0 2 1\n", lab, "state 1 has no choice"},
      {"fields", "3 3 3\n0 0 1\n", lab,
       "model.tra:2: expected `source choice target probability"},
      {"label header", kTra, "0=init 1=\"goal\"\n", "model.lab:1: expected `0=\"name\"`"},
      {"unknown label", kTra, "0=\"init\" 1=\"goal\"\n0: 0 5\n",
       "model.lab:2: unknown label `5`"},
      {"label state", kTra, "0=\"init\"\n9: 0\n", "model.lab:2: state 9 is out of range"},
      {"no initial", kTra, "0=\"init\" 1=\"goal\"\n1: 1\n", "no initial state"},
      {"empty", "", lab, "empty transition file"},
  };
  for (const Bad& c : cases) {
    SCOPED_TRACE(c.name);
    absl::StatusOr<Mdp> m = ParsePrismExplicit(c.tra, c.lab);
    ASSERT_FALSE(m.ok());
    EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(m.status().message()), HasSubstr(c.mentions));
  }
}

TEST(PrismExplicit, MissingFilesAreNotFound) {
  absl::StatusOr<Mdp> m = ReadPrismExplicit("/nonexistent/x.tra", "/nonexistent/x.lab");
  EXPECT_EQ(m.status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace opportune::mdp
