// The one sampler of simulations, the CLI's fleet and the benchmarks: transitions are
// drawn with their probabilities, reproducibly for a seed, and choices found by name.
#include "core/mdp/sampling.h"

#include <cmath>
#include <random>
#include <vector>

#include "core/mdp/mdp.h"
#include "gtest/gtest.h"

namespace opportune::mdp {
namespace {

// State 0: "split" goes to 1, 2, 3 with 0.2, 0.3, 0.5; "stay" loops. 1..3 absorb.
Mdp Split() {
  MdpBuilder b({});
  b.AddState(0);
  b.AddChoice("stay");
  b.AddTransition(0, 1);
  b.AddChoice("split");
  b.AddTransition(1, 0.2);
  b.AddTransition(2, 0.3);
  b.AddTransition(3, 0.5);
  for (int s = 1; s <= 3; ++s) {
    b.AddState(0);
    b.AddChoice("stay");
    b.AddTransition(StateIndex(s), 1);
  }
  b.AddInitialState(0);
  return std::move(b).Build().value();
}

TEST(Sampling, DrawsEachTransitionWithItsProbability) {
  const Mdp m = Split();
  const ChoiceIndex split = ChoiceNamed(m, 0, "split");
  ASSERT_EQ(m.action(split), "split");
  std::mt19937_64 rng(3);
  constexpr int kDraws = 200000;
  std::vector<int> landed(4, 0);
  for (int i = 0; i < kDraws; ++i) ++landed[m.successor(SampleTransition(m, split, rng))];
  EXPECT_EQ(landed[0], 0);
  const double p[] = {0, 0.2, 0.3, 0.5};
  for (int s = 1; s <= 3; ++s) {
    // Within 5 standard deviations of the binomial mean (fails by chance < 1e-6).
    const double sd = std::sqrt(kDraws * p[s] * (1 - p[s]));
    EXPECT_NEAR(landed[s], kDraws * p[s], 5 * sd) << "state " << s;
  }
}

TEST(Sampling, IsReproducibleForASeedAndTakesTheOnlyTransition) {
  const Mdp m = Split();
  const ChoiceIndex split = ChoiceNamed(m, 0, "split");
  std::mt19937_64 a(9), b(9);
  for (int i = 0; i < 1000; ++i)
    EXPECT_EQ(SampleTransition(m, split, a), SampleTransition(m, split, b));
  std::mt19937_64 rng(1);
  const ChoiceIndex stay = ChoiceNamed(m, 0, "stay");
  EXPECT_EQ(m.successor(SampleTransition(m, stay, rng)), 0u);
}

TEST(Sampling, ChoiceNamedFallsBackToTheFirstChoice) {
  const Mdp m = Split();
  EXPECT_EQ(ChoiceNamed(m, 0, "no-such-action"), m.choice_begin(0));
  EXPECT_EQ(m.action(ChoiceNamed(m, 0, "split")), "split");
}

}  // namespace
}  // namespace opportune::mdp
