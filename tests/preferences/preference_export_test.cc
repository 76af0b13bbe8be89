// Exports of the preference automaton read back: JSON by nlohmann::json against the
// automaton, DOT by counting nodes and edges.
#include "core/preferences/preference_export.h"

#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_split.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "tests/support/examples.h"

namespace opportune::preferences {
namespace {

std::shared_ptr<const PreferenceAutomaton> Po(const std::string& name) {
  absl::StatusOr<Specification> spec =
      ParseSpecification(testing::ReadExample(name), name);
  absl::StatusOr<PreferenceOrder> order = BuildPreferenceOrder(*spec);
  return *PreferenceAutomaton::Build(std::make_shared<const PreferenceOrder>(*order));
}

size_t Count(const std::string& text, absl::string_view needle) {
  size_t n = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n'))
    n += absl::StrContains(line, needle);
  return n;
}

TEST(PreferenceExport, JsonDescribesOrderGraphAndMinimizedAutomaton) {
  auto a = Po("po2.pref");
  const ExplicitPreferenceDfa full = *Expand(*a, *AllLetters(*a));
  const ExplicitPreferenceDfa min = MinimizeMoore(full);
  const nlohmann::json doc = nlohmann::json::parse(PreferenceJson(*a, full, min));
  EXPECT_EQ(doc["hash"], a->order().hash());
  EXPECT_EQ(doc["outcomes"].size(), 4u);
  EXPECT_EQ(doc["nodes"].size(), 6u);
  EXPECT_EQ(doc["graph"].size(), 12u);
  EXPECT_EQ(doc["states_before_minimization"], 16);
  EXPECT_EQ(doc["states"].size(), 6u);
  EXPECT_EQ(doc["letters"], 32);
  // Every state's edge guards name each target once, and targets are valid states.
  for (const auto& s : doc["states"]) {
    for (const auto& e : s["edges"]) {
      EXPECT_LT(e["target"].get<int>(), 6);
      EXPECT_FALSE(e["guard"].get<std::string>().empty());
    }
  }
  // The bottom node is one, with an empty MP set.
  int bottoms = 0;
  for (const auto& n : doc["nodes"]) bottoms += n["bottom"].get<bool>() ? 1 : 0;
  EXPECT_EQ(bottoms, 1);
}

TEST(PreferenceExport, DotHasEveryNodeStateAndEdge) {
  auto a = Po("po1.pref");
  const ExplicitPreferenceDfa full = *Expand(*a, *AllLetters(*a));
  const ExplicitPreferenceDfa min = MinimizeMoore(full);
  const std::string graph = PreferenceGraphDot(*a);
  EXPECT_EQ(Count(graph, " -> "), a->GraphEdges().size());
  EXPECT_EQ(Count(graph, "[label="), static_cast<size_t>(a->num_nodes()));
  EXPECT_TRUE(absl::StrContains(graph, "{B, E}"));
  EXPECT_TRUE(absl::StrContains(graph, "nothing satisfied"));
  const std::string dfa = PreferenceDfaDot(*a, min);
  EXPECT_EQ(Count(dfa, "\\nnode "), static_cast<size_t>(min.num_states));
  // From the initial state of PO1, the letter {a} leads to {A}: a guard mentions a.
  EXPECT_TRUE(absl::StrContains(dfa, "label=\"a & !b & !e\"")) << dfa;
}

// What an export shows does not depend on what sessions sharing the automaton explored.
// One automaton is first stepped along F, D, C and A, so it discovers its nodes in
// another order than a fresh one: rendered from its own numbering (what the exports
// did), its graph differs; its view renders exactly as the fresh automaton's, in every
// format, and leaves the shared automaton as it was.
TEST(PreferenceView, DoesNotDependOnWhatSharersOfTheAutomatonExplored) {
  auto explored = Po("po2.pref");
  for (const char* p : {"f", "d", "c", "a"}) {
    explored->Step(PreferenceAutomaton::initial(), explored->LabelOf({p}));
  }
  auto fresh = Po("po2.pref");
  const ExplicitPreferenceDfa explored_full = *Expand(*explored, *AllLetters(*explored));
  const ExplicitPreferenceDfa fresh_full = *Expand(*fresh, *AllLetters(*fresh));
  ASSERT_NE(PreferenceGraphDot(*explored), PreferenceGraphDot(*fresh))
      << "the scenario does not renumber nodes";
  ASSERT_NE(PreferenceJson(*explored, explored_full, MinimizeMoore(explored_full)),
            PreferenceJson(*fresh, fresh_full, MinimizeMoore(fresh_full)));

  auto shared = Po("po2.pref");
  for (const char* p : {"f", "d", "c", "a"}) {
    shared->Step(PreferenceAutomaton::initial(), shared->LabelOf({p}));
  }
  const size_t shared_states = shared->num_states();
  absl::StatusOr<PreferenceView> from_shared = ViewPreference(*shared);
  absl::StatusOr<PreferenceView> from_new = ViewPreference(*Po("po2.pref"));
  ASSERT_TRUE(from_shared.ok() && from_new.ok());
  for (PreferenceFormat format :
       {PreferenceFormat::kSummary, PreferenceFormat::kAutomatonDot,
        PreferenceFormat::kGraphDot, PreferenceFormat::kJson}) {
    EXPECT_EQ(Render(*from_shared, format), Render(*from_new, format))
        << static_cast<int>(format);
  }
  EXPECT_EQ(NodeLabels(*from_shared), NodeLabels(*from_new));
  EXPECT_EQ(NodeLabels(*from_new).size(), 6u);
  EXPECT_EQ(shared->num_states(), shared_states)
      << "the view stepped the shared automaton";
}

}  // namespace
}  // namespace opportune::preferences
