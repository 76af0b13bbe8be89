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
      {"no choice", "3 3 3\n0 0 1 1\n0 1 1 1\n2 0 2 1\n", lab, "state 1 has no choice"},
      {"fewer choices than states", "3 2 2\n0 0 1 1\n2 0 2 1\n", lab,
       "model.tra:1: the header announces 3 states, 2 choices and 2 transitions; every "
       "state needs a choice"},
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

TEST(PrismExplicit, StateFilesNameTheStates) {
  absl::StatusOr<Mdp> m =
      ParsePrismExplicit(kTra, kLab, "(s,done)\n0:(0,false)\n1:(1,true)\n2:(-2,false)\n");
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->variables(), (std::vector<std::string>{"s", "done"}));
  EXPECT_EQ(m->StateName(1), "(s=1,done=1)");
  EXPECT_EQ(m->StateName(2), "(s=-2,done=0)");
  EXPECT_EQ(*m->FindState(std::vector<int32_t>{-2, 0}), 2u);
  EXPECT_EQ(m->FindState(std::vector<int32_t>{5, 0}).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(m->FindState(std::vector<int32_t>{5}).status().code(),
            absl::StatusCode::kInvalidArgument);
  // Written back, the three files read to the same model.
  const PrismFiles files = MdpToPrismExplicit(*m);
  absl::StatusOr<Mdp> again = ParsePrismExplicit(files.tra, files.lab, files.sta);
  ASSERT_TRUE(again.ok()) << again.status();
  const PrismFiles files_again = MdpToPrismExplicit(*again);
  EXPECT_EQ(files_again.tra, files.tra);
  EXPECT_EQ(files_again.lab, files.lab);
  EXPECT_EQ(files_again.sta, files.sta);
  EXPECT_EQ(again->propositions(), m->propositions());
}

TEST(PrismExplicit, MalformedStateFilesAreRejectedPrecisely) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"s\n0:(0)\n", "model.sta:1: expected `(var1,var2,...)`"},
      {"()\n", "model.sta:1: expected `(var1,var2,...)`"},
      {"(s)\n0:(0)\n1:(1)\n", "model.sta: state 2 has no line"},
      {"(s)\n0:(0)\n0:(1)\n", "model.sta:3: state 0 is listed twice"},
      {"(s)\n0:(0)\n7:(1)\n", "model.sta:3: state 7 is out of range"},
      {"(s)\n0 (0)\n", "model.sta:2: expected `state:(value,...)`"},
      {"(s)\n0:(0,1)\n", "model.sta:2: state 0 has 2 values for 1 variables"},
      {"(s)\n0:(0.5)\n", "value `0.5` of state 0 is not an integer or a boolean"},
      {"(s)\n0:(1)\n1:(1)\n2:(2)\n", "states 0 and 1 have the same valuation (s=1)"},
  };
  for (const auto& [sta, mentions] : cases) {
    absl::StatusOr<Mdp> m = ParsePrismExplicit(kTra, kLab, sta);
    ASSERT_FALSE(m.ok()) << sta;
    EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument) << sta;
    EXPECT_THAT(std::string(m.status().message()), HasSubstr(mentions)) << sta;
  }
}

TEST(PrismExplicit, MissingFilesAreNotFound) {
  absl::StatusOr<Mdp> m = ReadPrismExplicit("/nonexistent/x.tra", "/nonexistent/x.lab");
  EXPECT_EQ(m.status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace opportune::mdp
