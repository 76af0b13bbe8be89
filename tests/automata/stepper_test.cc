// O(1) stepping and thread safety: columns equal guard scans, many threads step and
// translate at once with the same results as one thread.
#include <memory>
#include <thread>
#include <vector>

#include "core/automata/dfa_export.h"
#include "core/automata/dfa_stepper.h"
#include "core/automata/translate.h"
#include "gtest/gtest.h"

namespace opportune::automata {
namespace {

TEST(DfaStepper, ColumnsAgreeWithGuardScans) {
  absl::StatusOr<Dfa> dfa = TranslateScLtl("F a & (b U c) & F(d & X e)");
  ASSERT_TRUE(dfa.ok());
  auto shared = std::make_shared<const Dfa>(*std::move(dfa));
  DfaStepper stepper(shared);
  for (Label l = 0; l < 32; ++l) {
    for (StateId q = 0; q < static_cast<StateId>(shared->num_states()); ++q) {
      ASSERT_EQ(stepper.Step(q, l), shared->Successor(q, l));
      // Bits beyond the automaton's propositions do not matter and share the column.
      ASSERT_EQ(stepper.Step(q, l | (Label{1} << 40)), shared->Successor(q, l));
    }
  }
  EXPECT_EQ(stepper.cached_labels(), 32u);
}

TEST(DfaStepper, ManyThreadsStepOneAutomaton) {
  absl::StatusOr<Dfa> dfa = TranslateScLtl("F p1 & F p2 & F p3 & F p4 & F p5 & F p6");
  ASSERT_TRUE(dfa.ok());
  auto shared = std::make_shared<const Dfa>(*std::move(dfa));
  DfaStepper stepper(shared);
  std::vector<std::thread> threads;
  std::vector<int> mismatches(4, 0);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      uint64_t x = 99 + t;
      StateId q = shared->initial();
      for (int i = 0; i < 20000; ++i) {
        x = x * 6364136223846793005ULL + 1;
        const Label l = (x >> 40) & 63;
        const StateId next = stepper.Step(q, l);
        if (next != shared->Successor(q, l)) ++mismatches[t];
        q = (i % 50 == 0) ? shared->initial() : next;
      }
    });
  }
  for (std::thread& th : threads) th.join();
  for (int m : mismatches) EXPECT_EQ(m, 0);
}

TEST(Translate, ConcurrentTranslationsMatchSequentialOnes) {
  const std::vector<std::string> formulas = {
      "F a & F b & F c & F d", "!(b | c) U a", "F(a & X F(b & X F c))",
      "((a U b) U c) U d",     "F p | F !p",   "(a & X b) | (a & X !b)"};
  std::vector<std::string> expected;
  for (const std::string& f : formulas) expected.push_back(ToHoa(*TranslateScLtl(f)));
  std::vector<std::thread> threads;
  std::vector<int> mismatches(4, 0);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int round = 0; round < 50; ++round) {
        const size_t i = (round + t) % formulas.size();
        absl::StatusOr<Dfa> dfa = TranslateScLtl(formulas[i]);
        if (!dfa.ok() || ToHoa(*dfa) != expected[i]) ++mismatches[t];
      }
    });
  }
  for (std::thread& th : threads) th.join();
  for (int m : mismatches) EXPECT_EQ(m, 0);
}

TEST(Translate, LimitsAndCancellationFailCleanly) {
  TranslateOptions small;
  small.max_states = 100;
  absl::StatusOr<Dfa> big =
      TranslateScLtl("F p1 & F p2 & F p3 & F p4 & F p5 & F p6 & F p7 & F p8", small);
  ASSERT_FALSE(big.ok());
  EXPECT_EQ(big.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(big.status().message().find("more than 100 states"), absl::string_view::npos);

  TranslateOptions tiny_bdd;
  tiny_bdd.max_bdd_nodes = 50;
  absl::StatusOr<Dfa> nodes =
      TranslateScLtl("F p1 & F p2 & F p3 & F p4 & F p5", tiny_bdd);
  ASSERT_FALSE(nodes.ok());
  EXPECT_EQ(nodes.status().code(), absl::StatusCode::kResourceExhausted);

  TranslateOptions cancelled;
  cancelled.should_stop = [] { return true; };
  absl::StatusOr<Dfa> stopped = TranslateScLtl("F a & F b", cancelled);
  ASSERT_FALSE(stopped.ok());
  EXPECT_EQ(stopped.status().code(), absl::StatusCode::kCancelled);
}

}  // namespace
}  // namespace opportune::automata
