// p*(v) on the running example's improvement MDPs (PO1 and PO2), against the exact
// oracle at every product state: the interval contains the exact value and is at most
// epsilon wide; SASI is exactly p* = 1 and SPI exactly p* > 0; the strategy uses only
// choices of the improvement MDP (never a worsening) and attains p* within epsilon.
#include "core/planning/improvement_probability.h"

#include <cmath>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "core/mdp/gridworld.h"
#include "core/planning/executor.h"
#include "core/planning/simulation.h"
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
    absl::StatusOr<MaxReachabilityResult> r = ImprovementProbability(
        {plan->product(), plan->model(), plan->regions(), plan->improvement()}, epsilon);
    ASSERT_TRUE(r.ok()) << r.status();
    const Product& p = plan->product();
    const mdp::GraphView g = p.graph();
    const TransitionProbabilities probability = ProductProbabilities(p, plan->model());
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

// p*_W for every node W of PO1 and PO2, exactly: the best probability of reaching
// where W is secured almost surely, over the improvement MDP's choices only.
TEST(ImprovementProbability, NodeProbabilitiesMatchTheExactValues) {
  for (const std::string spec : {"po1.pref", "po2.pref"}) {
    SCOPED_TRACE(spec);
    const std::shared_ptr<const Plan> plan = RunningExample(spec);
    absl::StatusOr<std::vector<MaxReachabilityResult>> r = NodeProbabilities(
        {plan->product(), plan->model(), plan->regions(), plan->improvement()});
    ASSERT_TRUE(r.ok()) << r.status();
    ASSERT_EQ(r->size(), size_t(plan->regions().num_nodes()));
    const Product& p = plan->product();
    const mdp::GraphView g = p.graph();
    const TransitionProbabilities probability = ProductProbabilities(p, plan->model());
    int gambles = 0;
    for (int w = 0; w < plan->regions().num_nodes(); ++w) {
      testing::ExactMdp m;
      m.choices.resize(p.num_states());
      m.target.assign(p.num_states(), false);
      for (StateIndex s = 0; s < p.num_states(); ++s) {
        m.target[s] = plan->regions().almost_sure[size_t(w)].region.Test(s);
        for (ChoiceIndex c = g.choice_begin(s); c < g.choice_end(s); ++c) {
          if (!plan->improvement().enabled.Test(c)) continue;
          testing::ExactChoice choice;
          for (size_t t = g.transition_begin(c); t < g.transition_end(c); ++t) {
            choice.transitions.push_back({int(g.successor(t)), probability[t], false});
          }
          m.choices[s].push_back(choice);
        }
      }
      const std::vector<mpq_class> exact = testing::ExactMaxReachability(m);
      const MaxReachabilityResult& got = (*r)[size_t(w)];
      for (StateIndex s = 0; s < p.num_states(); ++s) {
        EXPECT_LE(mpq_class(got.lo[s]), exact[s]) << "node " << w << " state " << s;
        EXPECT_GE(mpq_class(got.hi[s]), exact[s]) << "node " << w << " state " << s;
        EXPECT_LE(got.hi[s] - got.lo[s], 1e-6);
        if (exact[s] > 0 && exact[s] < 1) ++gambles;
      }
    }
    EXPECT_GT(gambles, 0);
  }
}

// 100,000 seeded episodes of the max-probability executor, spread over start states
// where an improvement is a gamble (0 < p* < 1) and the initial state: the observed
// frequency of at least one improvement lies within a 99.9% binomial confidence
// interval of p* (z = 3.29), and is at least the qualitative executor's (within the
// same interval), which plays some SPI action rather than the best one.
TEST(ImprovementProbability, TheMaxProbabilityExecutorImprovesAsOftenAsPStarSays) {
  for (const std::string spec : {"po1.pref", "po2.pref"}) {
    SCOPED_TRACE(spec);
    auto model = std::make_shared<const mdp::Mdp>(
        mdp::BuildGridworld(
            mdp::ParseGridworld(testing::ReadExample("cleaning-robot.grid")).value())
            .value());
    SolveOptions options;
    options.improvement_probabilities = true;
    for (mdp::StateIndex s = 0; s < model->num_states(); ++s) options.starts.push_back(s);
    const std::shared_ptr<const Plan> plan =
        Plan::Solve(model, testing::AutomatonOf(testing::ReadExample(spec)).value(),
                    options)
            .value();
    const MaxReachabilityResult& p = *plan->improvement_probability();
    std::vector<mdp::StateIndex> starts = {model->initial_states().front()};
    for (mdp::StateIndex s = 0; s < model->num_states() && starts.size() < 4; ++s) {
      const StateIndex v = plan->StartState(s).value();
      if (p.lo[v] > 0.05 && p.hi[v] < 0.95) starts.push_back(s);
    }
    ASSERT_GE(starts.size(), 2u) << "no start where an improvement is a gamble";
    const int episodes = 100000 / int(starts.size()) / 2;  // two specifications
    for (const mdp::StateIndex s : starts) {
      SCOPED_TRACE(model->StateName(s));
      const double p_star = p.lo[plan->StartState(s).value()];
      SimulationOptions sim;
      sim.episodes = episodes;
      sim.seed = 7 + s;
      sim.mode = Mode::kMaxProbability;
      const SimulationResult best = Simulate(plan, s, sim).value();
      sim.mode = Mode::kAllowPositive;
      const SimulationResult qualitative = Simulate(plan, s, sim).value();
      const double f = double(best.opportunistic_improved_episodes) / episodes;
      const double q = double(qualitative.opportunistic_improved_episodes) / episodes;
      const double half_width = 3.29 * std::sqrt(p_star * (1 - p_star) / episodes) + 1e-6;
      std::cout << spec << " from " << model->StateName(s) << ": p* = " << p_star
                << ", max-probability " << f << ", qualitative " << q << " (" << episodes
                << " episodes each)\n";
      EXPECT_NEAR(f, p_star, half_width) << "max-probability executor";
      EXPECT_GE(f, q - 2 * half_width) << "qualitative executor did better";
      EXPECT_EQ(best.opportunistic_worsening, 0u);
    }
  }
}

// The mode needs the probabilities, and says so.
TEST(ImprovementProbability, TheMaxProbabilityModeRefusesAPlanWithoutThem) {
  auto model = std::make_shared<const mdp::Mdp>(
      mdp::BuildGridworld(
          mdp::ParseGridworld(testing::ReadExample("cleaning-robot.grid")).value())
          .value());
  const std::shared_ptr<const Plan> plan =
      Plan::Solve(model, testing::AutomatonOf(testing::ReadExample("po1.pref")).value())
          .value();
  Executor executor(plan, Mode::kMaxProbability);
  EXPECT_EQ(executor.Start(model->initial_states().front()).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace opportune::planning
