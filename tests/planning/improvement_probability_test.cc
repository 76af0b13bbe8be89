// p*(v) on the running example's improvement MDPs (PO1 and PO2), against the exact
// oracle at every product state: the interval contains the exact value and is at most
// epsilon wide; SASI is exactly p* = 1 and SPI exactly p* > 0; the strategy uses only
// choices of the improvement MDP (never a worsening) and attains p* within epsilon.
#include "core/planning/improvement_probability.h"

#include <memory>
#include <string>
#include <vector>

#include "core/mdp/gridworld.h"
#include "gtest/gtest.h"
#include "tests/support/exact_reachability.h"
#include "tests/support/examples.h"
#include "tests/support/running_example.h"

namespace opportune::planning {
namespace {

std::shared_ptr<const Plan> RunningExample(const std::string& spec) {
  auto model = std::make_shared<const mdp::Mdp>(
      mdp::BuildGridworld(
          mdp::ParseGridworld(testing::ReadExample("cleaning-robot.grid")).value())
          .value());
  return testing::SolveFromEverywhere(
             model, testing::AutomatonOf(testing::ReadExample(spec)).value())
      .value();
}

TEST(ImprovementProbability, RunningExampleMatchesTheExactValuesAndTheRegions) {
  for (const std::string spec : {"po1.pref", "po2.pref"}) {
    SCOPED_TRACE(spec);
    const std::shared_ptr<const Plan> plan = RunningExample(spec);
    const double epsilon = 1e-6;
    absl::StatusOr<MaxReachabilityResult> r = ImprovementProbability(*plan, epsilon);
    ASSERT_TRUE(r.ok()) << r.status();
    const Product& p = plan->product();
    const mdp::GraphView g = p.graph();
    const std::vector<double> probability = ProductProbabilities(p, plan->model());
    const ExitRelation exits = plan->regions().Exits();
    const Bitset& enabled = plan->improvement().enabled;
    // The oracle's MDP: the improvement MDP, its exits the improving transitions.
    testing::ExactMdp m;
    m.choices.resize(p.num_states());
    m.target.assign(p.num_states(), false);
    std::vector<std::vector<ChoiceIndex>> index(p.num_states());
    for (StateIndex s = 0; s < p.num_states(); ++s) {
      for (ChoiceIndex c = g.choice_begin(s); c < g.choice_end(s); ++c) {
        if (!enabled.Test(c)) continue;
        testing::ExactChoice choice;
        for (size_t t = g.transition_begin(c); t < g.transition_end(c); ++t) {
          choice.transitions.push_back(
              {int(g.successor(t)), probability[t], exits.Exits(s, g.successor(t))});
        }
        m.choices[s].push_back(choice);
        index[s].push_back(c);
      }
    }
    const std::vector<mpq_class> exact = testing::ExactMaxReachability(m);
    std::vector<int> local(p.num_states(), -1);
    int some_between = 0;
    for (StateIndex s = 0; s < p.num_states(); ++s) {
      const ChoiceIndex c = r->strategy[s];
      if (c == kNoChoice) continue;
      ASSERT_TRUE(enabled.Test(c)) << "the strategy plays a worsening choice at " << s;
      local[s] = int(std::find(index[s].begin(), index[s].end(), c) - index[s].begin());
    }
    const std::vector<mpq_class> achieved = testing::ExactStrategyValue(m, local);
    for (StateIndex s = 0; s < p.num_states(); ++s) {
      EXPECT_LE(mpq_class(r->lo[s]), exact[s]) << s;
      EXPECT_GE(mpq_class(r->hi[s]), exact[s]) << s;
      EXPECT_LE(r->hi[s] - r->lo[s], epsilon) << s;
      EXPECT_GE(achieved[s], exact[s] - mpq_class(epsilon)) << s;
      EXPECT_EQ(plan->improvement().sasi.region.Test(s), exact[s] == 1) << s;
      EXPECT_EQ(plan->improvement().spi.region.Test(s), exact[s] > 0) << s;
      if (exact[s] > 0 && exact[s] < 1) ++some_between;
    }
    EXPECT_GT(some_between, 0) << "no state where SPI is a gamble";
  }
}

}  // namespace
}  // namespace opportune::planning
