// Long model builds can be stopped: every format polls its `should_stop` while it
// reads or builds, answers CANCELLED once it says so, and builds the same model as
// without a hook when it never does.
#include <atomic>

#include "absl/strings/str_cat.h"
#include "core/mdp/gridworld.h"
#include "core/mdp/json_format.h"
#include "core/mdp/prism_explicit.h"
#include "gtest/gtest.h"

namespace opportune::mdp {
namespace {

// A chain of n states, 0 -> 1 -> ... -> n-1 (absorbing), as PRISM and JSON text.
PrismFiles Chain(int n) {
  MdpBuilder b({"goal"});
  for (int s = 0; s < n; ++s) {
    b.AddState(s == n - 1 ? Label{1} : Label{0});
    b.AddChoice("go");
    b.AddTransition(StateIndex(s + 1 < n ? s + 1 : s), 1);
  }
  b.AddInitialState(0);
  return MdpToPrismExplicit(std::move(b).Build().value());
}

// Answers true from its `after`-th poll on, counting polls.
struct StopAfter {
  int after;
  std::atomic<int>* polls;
  bool operator()() const { return ++*polls >= after; }
};

TEST(BuildStopTest, GridworldBuildsStopWhenAsked) {
  const GridworldSpec spec =
      ParseGridworld("size 100 100\nbattery 20\nregion a 1,1\n").value();
  std::atomic<int> polls{0};
  absl::StatusOr<Mdp> stopped = BuildGridworld(spec, StopAfter{3, &polls});
  EXPECT_EQ(stopped.status().code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(polls.load(), 3);  // no polls after the stop: the rest was skipped
  std::atomic<int> never{0};
  absl::StatusOr<Mdp> full = BuildGridworld(spec, StopAfter{1 << 30, &never});
  ASSERT_TRUE(full.ok()) << full.status();
  EXPECT_GT(never.load(), 40);  // 210,000 states: polled every 4,096
  EXPECT_EQ(full->num_states(), BuildGridworld(spec)->num_states());
  EXPECT_EQ(full->num_transitions(), BuildGridworld(spec)->num_transitions());
}

TEST(BuildStopTest, PrismReadsStopWhenAsked) {
  const PrismFiles files = Chain(300000);
  std::atomic<int> polls{0};
  absl::StatusOr<Mdp> stopped =
      ParsePrismExplicit(files.tra, files.lab, files.sta, StopAfter{2, &polls});
  EXPECT_EQ(stopped.status().code(), absl::StatusCode::kCancelled);
  EXPECT_NE(stopped.status().message().find("model.tra"), absl::string_view::npos);
  std::atomic<int> never{0};
  absl::StatusOr<Mdp> full =
      ParsePrismExplicit(files.tra, files.lab, files.sta, StopAfter{1 << 30, &never});
  ASSERT_TRUE(full.ok()) << full.status();
  EXPECT_GE(never.load(), 4);  // 300,000 transition lines: polled every 65,536
  EXPECT_EQ(full->num_states(), 300000u);
}

TEST(BuildStopTest, JsonBuildsStopWhenAsked) {
  const Mdp chain = ParsePrismExplicit(Chain(20000).tra, Chain(20000).lab).value();
  const std::string text = MdpToJson(chain);
  std::atomic<int> polls{0};
  EXPECT_EQ(ParseMdpJson(text, "chain.json", StopAfter{2, &polls}).status().code(),
            absl::StatusCode::kCancelled);
  std::atomic<int> never{0};
  absl::StatusOr<Mdp> full = ParseMdpJson(text, "chain.json", StopAfter{1 << 30, &never});
  ASSERT_TRUE(full.ok()) << full.status();
  EXPECT_GE(never.load(), 4);
  EXPECT_EQ(full->num_states(), 20000u);
}

}  // namespace
}  // namespace opportune::mdp
