// The JSON model format: round trips and a catalogue of malformed models.
#include "core/mdp/json_format.h"

#include <string>

#include "core/mdp/prism_explicit.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace opportune::mdp {
namespace {

using ::testing::HasSubstr;

const char* kModel = R"({
  "propositions": ["goal", "wet"],
  "initial": [0],
  "states": [
    {"labels": [], "choices": [
      {"action": "go", "transitions": [[1, 0.5], [2, 0.5]]},
      {"action": "wait", "transitions": [[0, 1]]}]},
    {"labels": ["goal"], "choices": [{"action": "stay", "transitions": [[1, 1]]}]},
    {"labels": ["wet", "goal"], "choices": [{"action": "back", "transitions": [[0, 0.25], [2, 0.75]]}]}
  ]})";

TEST(JsonFormat, ReadsAndRoundTrips) {
  absl::StatusOr<Mdp> m = ParseMdpJson(kModel);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->num_states(), 3u);
  EXPECT_EQ(m->num_choices(), 4u);
  EXPECT_EQ(m->num_transitions(), 6u);
  EXPECT_EQ(m->label(2), Label{0b11});
  EXPECT_EQ(m->action(m->choice_begin(0) + 1), "wait");
  absl::StatusOr<Mdp> again = ParseMdpJson(MdpToJson(*m));
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(MdpToJson(*again), MdpToJson(*m));
}

TEST(JsonFormat, PrismModelsWithUnnamedChoicesConvert) {
  absl::StatusOr<Mdp> m =
      ParsePrismExplicit("2 3 3\n0 0 1 1\n0 1 0 1\n1 0 1 1\n", "0=\"init\"\n0: 0\n");
  ASSERT_TRUE(m.ok()) << m.status();
  const std::string json = MdpToJson(*m);
  EXPECT_THAT(json, HasSubstr("\"#0\""));
  EXPECT_THAT(json, HasSubstr("\"#1\""));
  EXPECT_TRUE(ParseMdpJson(json).ok());
}

TEST(JsonFormat, MalformedModelsNameThePathAndProblem) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"{",
       "not valid JSON ([json.exception.parse_error.101] parse error at line 1, column "
       "2"},
      {"[]", "(top level): expected an object"},
      {R"({"variables": "x", "initial": [0], "states": []})",
       "variables: expected an array of names"},
      {R"({"variables": ["x", ""], "initial": [0], "states": []})",
       "variables[1]: expected a name"},
      {R"({"variables": ["x"], "initial": [0],
          "states": [{"choices": [{"transitions": [[0, 1]]}]}]})",
       "states[0].values: expected an array of 1 integers"},
      {R"({"variables": ["x"], "initial": [0],
          "states": [{"values": [0.5], "choices": [{"transitions": [[0, 1]]}]}]})",
       "states[0].values: expected 32-bit integers"},
      {R"({"variables": ["x", "x"], "initial": [0],
          "states": [{"values": [0, 0], "choices": [{"transitions": [[0, 1]]}]}]})",
       "state variable `x` is declared twice"},
      {R"({"variables": ["x"], "initial": [0],
          "states": [{"values": [3], "choices": [{"transitions": [[1, 1]]}]},
                     {"values": [3], "choices": [{"transitions": [[0, 1]]}]}]})",
       "states 0 and 1 have the same valuation (x=3)"},
      {R"({"initial": [0]})", "states: expected an array"},
      {R"({"states": [{"choices": [{"transitions": [[0, 1]]}]}]})",
       "initial: expected an array"},
      {R"({"initial": [0], "states": [{"choices": []}]})", "state 0 has no choice"},
      {R"({"initial": [0], "states": [{"choices": [{"transitions": [[0, 1.5]]}]}]})",
       "probability 1.5 to state 0 is not in (0, 1]"},
      {R"({"initial": [0], "states": [{"choices": [{"transitions": [[3, 1]]}]}]})",
       "successor 3 is out of range"},
      {R"({"initial": [0], "states": [{"choices": [{"transitions": [[0, 0.5]]}]}]})",
       "probabilities sum to 0.5"},
      {R"({"initial": [0], "states": [{"choices": [{"transitions": [["x", 1]]}]}]})",
       "states[0].choices[0].transitions[0]: expected [successor, probability]"},
      {R"({"initial": [0], "states": [{"labels": ["zz"], "choices": [{"transitions": [[0, 1]]}]}]})",
       "states[0].labels[0]: `zz` is not a declared proposition"},
      {R"({"initial": [0], "states": [{"choices": [{"action": "a", "transitions": [[0, 1]]},
                                                  {"action": "a", "transitions": [[0, 1]]}]}]})",
       "same action name `a`"},
      {R"({"initial": [5], "states": [{"choices": [{"transitions": [[0, 1]]}]}]})",
       "initial state 5 is out of range"},
      {R"({"propositions": ["p", "p"], "initial": [0], "states": []})",
       "`p` is declared twice"},
      {R"({"initial": [], "states": [{"choices": [{"transitions": [[0, 1]]}]}]})",
       "no initial state"},
  };
  for (const auto& [text, mentions] : cases) {
    SCOPED_TRACE(text);
    absl::StatusOr<Mdp> m = ParseMdpJson(text);
    ASSERT_FALSE(m.ok());
    EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(m.status().message()), HasSubstr(mentions));
  }
}

}  // namespace
}  // namespace opportune::mdp
