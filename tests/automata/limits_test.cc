// Translation past its limits ends in RESOURCE_EXHAUSTED with a bounded message, and a
// stop request ends it (CANCELLED) even inside one long BDD operation.
#include <atomic>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/automata/translate.h"
#include "core/util/bounded_text.h"
#include "gtest/gtest.h"

namespace opportune::automata {
namespace {

std::string UntilChain(int operands) {
  std::string f = "p0";
  for (int i = 1; i < operands; ++i) absl::StrAppend(&f, " U p", i % 60);
  return f;
}

TEST(TranslationLimits, AnUntilChainOf999OperandsIsResourceExhausted) {
  TranslateOptions options;
  options.max_bdd_nodes = size_t{1} << 20;  // the default's behaviour, 16 times sooner
  absl::StatusOr<Dfa> dfa = TranslateScLtl(UntilChain(999), options);
  ASSERT_EQ(dfa.status().code(), absl::StatusCode::kResourceExhausted) << dfa.status();
  EXPECT_LE(dfa.status().message().size(), kMaxMessageBytes);
  EXPECT_NE(dfa.status().message().find("BDD nodes"), std::string::npos);
}

TEST(TranslationLimits, AStopEndsEvenOneLongBddOperation) {
  // The chain's first state alone needs millions of nodes: the stop is polled by the
  // BDD manager, not only between states.
  std::atomic<int> polls{0};
  TranslateOptions options;
  options.should_stop = [&] { return ++polls > 3; };
  absl::StatusOr<Dfa> dfa = TranslateScLtl(UntilChain(999), options);
  EXPECT_EQ(dfa.status().code(), absl::StatusCode::kCancelled) << dfa.status();
  EXPECT_GT(polls.load(), 3);
  EXPECT_LT(polls.load(), 64);
}

}  // namespace
}  // namespace opportune::automata
