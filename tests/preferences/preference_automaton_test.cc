// The preference automaton: the paper's PO1 and PO2 (numbers derived in comments),
// completions, lazy expansion, threads, and a property test against Def. Semantics
// evaluated independently on lasso words.
#include "core/preferences/preference_automaton.h"

#include <algorithm>
#include <map>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "tests/support/examples.h"
#include "tests/support/lasso.h"
#include "tests/support/random_formula.h"

namespace opportune::preferences {
namespace {

using testing::ReadExample;

std::shared_ptr<const PreferenceAutomaton> Automaton(const std::string& text) {
  absl::StatusOr<Specification> spec = ParseSpecification(text, "test.pref");
  EXPECT_TRUE(spec.ok()) << spec.status();
  absl::StatusOr<PreferenceOrder> order = BuildPreferenceOrder(*spec);
  EXPECT_TRUE(order.ok()) << order.status();
  absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>> a =
      PreferenceAutomaton::Build(
          std::make_shared<const PreferenceOrder>(*std::move(order)));
  EXPECT_TRUE(a.ok()) << a.status();
  return *a;
}

struct Sizes {
  int states = 0;
  int final_states = 0;
  std::set<std::set<std::string>> final_classes;  // MP sets of final states, by label
  int nodes = 0;
  size_t edges = 0;
  int minimized = 0;
};

Sizes Measure(const PreferenceAutomaton& a) {
  absl::StatusOr<ExplicitPreferenceDfa> full = Expand(a, *AllLetters(a));
  EXPECT_TRUE(full.ok());
  Sizes s;
  s.states = full->num_states;
  for (int q = 0; q < full->num_states; ++q) {
    if (full->satisfied[q] == 0) continue;
    ++s.final_states;
    std::set<std::string> mp;
    const OutcomeSet set = a.order().MostPreferred(full->satisfied[q]);
    for (int i = 0; i < a.order().size(); ++i) {
      if ((set >> i) & 1) mp.insert(a.order().outcome(i).Label());
    }
    s.final_classes.insert(mp);
  }
  s.nodes = a.num_nodes();
  s.edges = a.GraphEdges().size();
  s.minimized = MinimizeMoore(*full).num_states;
  return s;
}

using Labels = std::set<std::set<std::string>>;

TEST(PreferenceAutomaton, Po1) {
  const Sizes s = Measure(*Automaton(ReadExample("po1.pref")));
  // F a, F b, F e each have 2 states and every combination is reachable: 2^3 = 8.
  EXPECT_EQ(s.states, 8);
  // All but the tuple where nothing is visited are final.
  EXPECT_EQ(s.final_states, 7);
  // MP of the 7 satisfied sets: {A}, {B}, {E}, {B} (A,B), {E} (A,E), {B,E}, {B,E}
  // (A,B,E): 4 classes, not the paper's 6 (notes, section 3).
  EXPECT_EQ(s.final_classes, (Labels{{"A"}, {"B"}, {"E"}, {"B", "E"}}));
  EXPECT_EQ(s.nodes, 5);  // and the bottom node
  // {B}, {E} and {B,E} beat {A}; bottom is below all four; {B,E} does not beat {B}
  // or {E} (no outcome of MP{B,E} is preferred to B, or to E): 3 + 4 = 7 edges.
  EXPECT_EQ(s.edges, 7u);
  // (A,B) behaves like (B) and so on: 000, 100, {010,110}, {001,101}, {011,111}.
  EXPECT_EQ(s.minimized, 5);
}

TEST(PreferenceAutomaton, Po2) {
  const Sizes s = Measure(*Automaton(ReadExample("po2.pref")));
  // Each "X is the first region" DFA waits, accepts or rejects at the first letter
  // with a region, and after it every component is decided: the initial tuple plus one
  // tuple per non-empty subset of {A, B~C, D, F} satisfied by that letter: 1 + 15.
  EXPECT_EQ(s.states, 16);
  EXPECT_EQ(s.final_states, 15);
  // MP sets: {A}, {B~C}, {D}, {F}, {D,F} (every set with D or F reduces to its D/F part).
  EXPECT_EQ(s.final_classes, (Labels{{"A"}, {"B~C"}, {"D"}, {"F"}, {"D", "F"}}));
  EXPECT_EQ(s.nodes, 6);
  // B~C, D, F, {D,F} beat A (4); D, F, {D,F} beat B~C (3); D, F, {D,F} pairwise
  // incomparable; bottom below the 5 others (5): 12 edges.
  EXPECT_EQ(s.edges, 12u);
  // Final tuples are absorbing: one state per class, plus the initial one.
  EXPECT_EQ(s.minimized, 6);
}

TEST(PreferenceAutomaton, CompletionControlsTheBottomNode) {
  const std::string po1 = ReadExample("po1.pref");
  const Sizes none = Measure(*Automaton(po1 + "\ncompletion = none\n"));
  EXPECT_EQ(none.nodes, 4);      // no bottom node
  EXPECT_EQ(none.edges, 3u);     // only the three edges into {A}'s betters
  EXPECT_EQ(none.minimized, 5);  // the initial state still differs (no node)
  const Sizes incomparable = Measure(*Automaton(po1 + "\ncompletion = incomparable\n"));
  EXPECT_EQ(incomparable.nodes, 5);
  EXPECT_EQ(incomparable.edges, 3u);
}

TEST(PreferenceAutomaton, ExpandsLazilyOnlyWhatTheLabelsReach) {
  std::string spec;
  for (int i = 0; i < 16; ++i) absl::StrAppend(&spec, "outcome o", i, " = F p", i, "\n");
  for (int i = 0; i + 1 < 16; ++i) absl::StrAppend(&spec, "o", i + 1, " > o", i, "\n");
  auto a = Automaton(spec);
  // A model whose states carry three labels: nothing, p3, p3 & p7.
  const Label none = 0;
  const Label p3 = a->LabelOf({"p3"});
  const Label p37 = a->LabelOf({"p3", "p7"});
  absl::StatusOr<ExplicitPreferenceDfa> used = Expand(*a, {none, p3, p37});
  ASSERT_TRUE(used.ok());
  EXPECT_EQ(used->num_states, 3);        // none seen, p3 seen, p3 and p7 seen
  EXPECT_EQ(a->num_states(), 3u);        // of 65,536 tuples, only these were built
  EXPECT_EQ(AllLetters(*a).ok(), true);  // 2^16 letters can be listed...
  // ...but expanding over all of them is refused within a budget, not attempted.
  absl::StatusOr<ExplicitPreferenceDfa> full = Expand(*a, *AllLetters(*a), 1 << 17);
  EXPECT_EQ(full.status().code(), absl::StatusCode::kResourceExhausted);
}

TEST(PreferenceAutomaton, ThreadsShareOneAutomaton) {
  auto a = Automaton(ReadExample("po2.pref"));
  std::vector<std::thread> threads;
  std::vector<std::vector<StateId>> runs(4);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      std::mt19937_64 rng(42);  // same letters in every thread
      StateId q = a->initial();
      for (int i = 0; i < 5000; ++i) {
        q = a->Step(q, rng() & 31);
        runs[t].push_back(q);
        if (i % 7 == 0) q = a->initial();
      }
    });
  }
  for (std::thread& th : threads) th.join();
  for (int t = 1; t < 4; ++t) EXPECT_EQ(runs[t], runs[0]);
}

// ---- Property test against Def. Semantics, computed independently. ----

struct RandomSpec {
  std::vector<testing::TFormula> formulas;  // declared outcomes
  std::vector<int> cls;                     // indifference class of each outcome
  std::vector<std::vector<bool>> better;    // closed strict order over classes
  std::string text;
  bool minimal = true;
};

RandomSpec MakeRandomSpec(std::mt19937_64& rng) {
  RandomSpec s;
  const int n = std::uniform_int_distribution<int>(2, 6)(rng);
  const int classes = std::uniform_int_distribution<int>(1, n)(rng);
  std::vector<std::string> printed;
  for (int i = 0; i < n; ++i) {
    s.formulas.push_back(testing::RandomScLtl(rng, 3, 6));
    printed.push_back(testing::Print(s.formulas.back(), {"a", "b", "c"}, 1));
    s.cls.push_back(
        i < classes ? i : std::uniform_int_distribution<int>(0, classes - 1)(rng));
  }
  // A random DAG over classes (edges from lower to higher rank), closed transitively.
  std::vector<int> rank(classes);
  for (int c = 0; c < classes; ++c) rank[c] = c;
  std::shuffle(rank.begin(), rank.end(), rng);
  s.better.assign(classes, std::vector<bool>(classes, false));
  std::vector<std::pair<int, int>> stated;
  for (int x = 0; x < classes; ++x) {
    for (int y = 0; y < classes; ++y) {
      if (rank[x] < rank[y] && std::uniform_int_distribution<int>(0, 2)(rng) == 0) {
        s.better[x][y] = true;
        stated.emplace_back(x, y);
      }
    }
  }
  for (int m = 0; m < classes; ++m) {
    for (int x = 0; x < classes; ++x) {
      for (int y = 0; y < classes; ++y) {
        if (s.better[x][m] && s.better[m][y]) s.better[x][y] = true;
      }
    }
  }
  s.minimal = std::uniform_int_distribution<int>(0, 3)(rng) != 0;
  // Two outcomes may get equal formulas by chance; unless indifferent, such a
  // specification is rejected, and the test checks that it is rejected for that reason.
  for (int i = 0; i < n; ++i) {
    absl::StrAppend(&s.text, "outcome o", i, " = ", printed[i], "\n");
  }
  auto member = [&](int c) {
    std::vector<int> m;
    for (int i = 0; i < n; ++i) {
      if (s.cls[i] == c) m.push_back(i);
    }
    return m[std::uniform_int_distribution<size_t>(0, m.size() - 1)(rng)];
  };
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (s.cls[i] == s.cls[j]) {
        absl::StrAppend(
            &s.text, std::uniform_int_distribution<int>(0, 1)(rng) == 0
                         ? absl::StrCat("o", i, " ~ o", j, "\n")
                         : absl::StrCat("o", i, " >= o", j, "\no", j, " >= o", i, "\n"));
      }
    }
  }
  for (const auto& [x, y] : stated) {
    absl::StrAppend(&s.text, "o", member(x),
                    std::uniform_int_distribution<int>(0, 1)(rng) == 0 ? " > o" : " >= o",
                    member(y), "\n");
  }
  // Some explicitly stated incomparabilities (consistent ones).
  for (int x = 0; x < classes; ++x) {
    for (int y = x + 1; y < classes; ++y) {
      if (!s.better[x][y] && !s.better[y][x] &&
          std::uniform_int_distribution<int>(0, 3)(rng) == 0) {
        absl::StrAppend(&s.text, "o", member(x), " <> o", member(y), "\n");
      }
    }
  }
  absl::StrAppend(&s.text, "completion = ", s.minimal ? "minimal" : "incomparable", "\n");
  return s;
}

// Def. Semantics with the MP fix, over classes, from the test's own closure.
std::string OracleVerdict(const RandomSpec& s, const std::set<int>& sat1,
                          const std::set<int>& sat2) {
  auto mp = [&](const std::set<int>& sat) {
    std::set<int> out;
    for (int x : sat) {
      bool beaten = false;
      for (int y : sat) beaten = beaten || s.better[y][x];
      if (!beaten) out.insert(x);
    }
    return out;
  };
  const std::set<int> m1 = mp(sat1);
  const std::set<int> m2 = mp(sat2);
  if (m1 == m2) return "indifferent";
  if (m1.empty() || m2.empty()) {
    if (!s.minimal) return "incomparable";
    return m1.empty() ? "worse" : "better";
  }
  bool one = false, two = false;
  for (int i : m1) {
    for (int j : m2) {
      one = one || s.better[i][j];
      two = two || s.better[j][i];
    }
  }
  if (one && !two) return "better";
  if (two && !one) return "worse";
  return "incomparable";
}

// The node a lasso's run ends in (satisfied sets only grow, so the run stabilizes).
int FinalNode(const PreferenceAutomaton& a, const testing::Lasso& w) {
  auto label = [&](testing::Letter l) {
    std::vector<std::string> props;
    for (int p = 0; p < 3; ++p) {
      if ((l >> p) & 1) props.push_back(std::string(1, static_cast<char>('a' + p)));
    }
    return a.LabelOf(props);
  };
  StateId q = a.initial();
  for (testing::Letter l : w.stem) q = a.Step(q, label(l));
  std::set<StateId> seen;
  while (seen.insert(q).second) {
    for (testing::Letter l : w.loop) q = a.Step(q, label(l));
  }
  // q starts a loop iteration that repeats; the satisfied set is maximal from here on.
  return a.NodeOf(q);
}

std::string AutomatonVerdict(const PreferenceAutomaton& a, int n1, int n2) {
  if (n1 == n2) return "indifferent";
  if (a.Better(n1, n2)) return "better";
  if (a.Better(n2, n1)) return "worse";
  return "incomparable";
}

TEST(PreferenceAutomaton, VerdictsOnWordsMatchDefSemantics) {
  std::mt19937_64 rng(2026);
  int compared = 0;
  std::map<std::string, int> seen;
  for (int spec_index = 0; spec_index < 400; ++spec_index) {
    RandomSpec s = MakeRandomSpec(rng);
    absl::StatusOr<Specification> spec = ParseSpecification(s.text, "random.pref");
    ASSERT_TRUE(spec.ok()) << spec.status() << "\n" << s.text;
    absl::StatusOr<PreferenceOrder> order = BuildPreferenceOrder(*spec);
    if (!order.ok()) {
      // Two non-indifferent outcomes with the same formula: rightly rejected.
      ASSERT_NE(std::string(order.status().message()).find("have the same formula"),
                std::string::npos)
          << order.status() << "\n"
          << s.text;
      continue;
    }
    auto a = PreferenceAutomaton::Build(std::make_shared<const PreferenceOrder>(*order));
    ASSERT_TRUE(a.ok()) << a.status();
    std::vector<testing::Lasso> words;
    std::vector<std::set<int>> satisfied;
    for (int k = 0; k < 8; ++k) {
      words.push_back(testing::RandomLasso(rng, 3, 3, 3));
      std::set<int> sat;
      for (size_t i = 0; i < s.formulas.size(); ++i) {
        if (testing::Satisfies(s.formulas[i], words.back())) sat.insert(s.cls[i]);
      }
      satisfied.push_back(sat);
    }
    for (size_t x = 0; x < words.size(); ++x) {
      for (size_t y = 0; y < words.size(); ++y) {
        const std::string expected = OracleVerdict(s, satisfied[x], satisfied[y]);
        const std::string actual =
            AutomatonVerdict(**a, FinalNode(**a, words[x]), FinalNode(**a, words[y]));
        ASSERT_EQ(actual, expected) << s.text;
        ++seen[expected];
        ++compared;
      }
    }
  }
  EXPECT_GT(compared, 20000);
  // Every verdict must occur often, or the test proves little.
  for (const char* v : {"better", "worse", "indifferent", "incomparable"}) {
    EXPECT_GT(seen[v], compared / 50) << v;
  }
}

}  // namespace
}  // namespace opportune::preferences

namespace opportune::preferences {
namespace {

TEST(PreferenceAutomaton, ExpansionRefusesAsSoonAsTheStatesFoundAreTooMany) {
  // 13 independent outcomes: the first row already finds 2^13 states, which need 2^26
  // transitions; the refusal comes after that one row, not after filling the table.
  std::string spec;
  for (int i = 0; i < 13; ++i) absl::StrAppend(&spec, "outcome O", i, " = F p", i, "\n");
  absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>> a =
      CompileSpecification(spec);
  ASSERT_TRUE(a.ok()) << a.status();
  absl::StatusOr<std::vector<Label>> letters = AllLetters(**a);
  ASSERT_TRUE(letters.ok());
  absl::StatusOr<ExplicitPreferenceDfa> e = Expand(**a, *letters);
  EXPECT_EQ(e.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(e.status().message().find("(8192 states found so far)"), std::string::npos)
      << e.status();
  // Below the bound the expansion completes: 8 outcomes, 2^8 states x 2^8 letters.
  spec.clear();
  for (int i = 0; i < 8; ++i) absl::StrAppend(&spec, "outcome O", i, " = F p", i, "\n");
  a = CompileSpecification(spec);
  ASSERT_TRUE(a.ok());
  letters = AllLetters(**a);
  e = Expand(**a, *letters);
  ASSERT_TRUE(e.ok()) << e.status();
  EXPECT_EQ(e->num_states, 256);
}

}  // namespace
}  // namespace opportune::preferences
