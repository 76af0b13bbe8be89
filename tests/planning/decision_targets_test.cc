// What a decision says it aims at, against definitions computed here by plain graph
// search on the product: the improvement targets are exactly the nodes better than a
// node of MP(Z_v) whose almost-sure region a path of positive probability reaches
// through non-worsening choices only (the improvement MDP: a node that only a
// worsening leads to is no opportunity), at every product state of the running
// example, both specifications, both modes; and under completion `incomparable` the
// almost-sure fallback does not aim at "nothing satisfied" while a node that
// satisfies an outcome is as good.
#include <memory>
#include <string>
#include <vector>

#include "core/mdp/gridworld.h"
#include "core/planning/executor.h"
#include "core/util/text_file.h"
#include "gtest/gtest.h"
#include "tests/support/running_example.h"

namespace opportune::planning {
namespace {

std::string Example(const std::string& name) {
  std::string text;
  EXPECT_TRUE(
      ReadTextFile(std::string(OPPORTUNE_SOURCE_DIR) + "/examples/" + name, text).ok());
  return text;
}

std::shared_ptr<const mdp::Mdp> Grid() {
  return std::make_shared<const mdp::Mdp>(
      mdp::BuildGridworld(mdp::ParseGridworld(Example("cleaning-robot.grid")).value())
          .value());
}

std::shared_ptr<const Plan> Solve(const std::string& spec) {
  return testing::SolveFromEverywhere(Grid(), testing::AutomatonOf(spec).value()).value();
}

// Product states reachable from v by non-worsening choices (positive probability).
std::vector<bool> Reachable(const Plan& plan, StateIndex v) {
  const mdp::GraphView g = plan.product().graph();
  std::vector<bool> seen(g.num_states(), false);
  std::vector<StateIndex> stack = {v};
  seen[v] = true;
  while (!stack.empty()) {
    const StateIndex u = stack.back();
    stack.pop_back();
    for (ChoiceIndex c = g.choice_begin(u); c < g.choice_end(u); ++c) {
      if (!plan.improvement().enabled.Test(c)) continue;
      for (size_t t = g.transition_begin(c); t < g.transition_end(c); ++t) {
        const StateIndex w = g.successor(t);
        if (!seen[w]) {
          seen[w] = true;
          stack.push_back(w);
        }
      }
    }
  }
  return seen;
}

TEST(DecisionTargets, AreTheBetterNodesSecurableWithoutAWorsening) {
  int checked = 0;
  int with_targets = 0;
  int without_targets = 0;
  for (const char* spec : {"po1.pref", "po2.pref"}) {
    const std::shared_ptr<const Plan> plan = Solve(Example(spec));
    const NodeRegions& regions = plan->regions();
    for (Mode mode : {Mode::kAlmostSureOnly, Mode::kAllowPositive}) {
      for (StateIndex v = 0; v < plan->product().num_states(); ++v) {
        Executor executor(plan, mode);
        absl::StatusOr<Decision> d = executor.Resync(plan->product().model_state[v],
                                                     plan->product().automaton_state[v]);
        ASSERT_TRUE(d.ok()) << d.status();
        const std::vector<bool> reach = Reachable(*plan, v);
        std::vector<int> expected;
        for (int w = 0; w < regions.num_nodes(); ++w) {
          bool better = false;
          for (int m : d->mp) better = better || regions.Better(w, m);
          bool reached = false;
          for (StateIndex u = 0; u < reach.size() && !reached; ++u) {
            reached = reach[u] && regions.almost_sure[size_t(w)].region.Test(u);
          }
          if (better && reached) expected.push_back(w);
        }
        EXPECT_EQ(d->improvement_targets, expected) << spec << " at product state " << v;
        with_targets += !expected.empty();
        without_targets += expected.empty();
        ++checked;
      }
    }
  }
  // Both kinds occur, so the comparison is not vacuous.
  EXPECT_GT(with_targets, 0);
  EXPECT_GT(without_targets, 0);
  EXPECT_GT(checked, 100);
}

TEST(DecisionTargets, TheFallbackUnderIncomparableAimsAtSomethingSatisfied) {
  // "nothing satisfied" is incomparable to A, so reaching A is no improvement and
  // both are in MP(Z_v) at the start: the fallback must aim at A.
  const std::shared_ptr<const Plan> plan =
      Solve("outcome A = F a\noutcome E = F e\nA > E\ncompletion = incomparable\n");
  int aimed = 0;
  for (StateIndex v = 0; v < plan->product().num_states(); ++v) {
    Executor executor(plan, Mode::kAlmostSureOnly);
    absl::StatusOr<Decision> d = executor.Resync(plan->product().model_state[v],
                                                 plan->product().automaton_state[v]);
    ASSERT_TRUE(d.ok());
    if (d->rule != Rule::kAlmostSure) continue;
    bool something = false;
    for (int n : d->mp) {
      something =
          something || !plan->automaton().node(plan->regions().nodes[n]).IsBottom();
    }
    if (!something) continue;
    ++aimed;
    EXPECT_FALSE(plan->automaton().node(plan->regions().nodes[d->aim]).IsBottom())
        << "aims at nothing satisfied at product state " << v << " though "
        << plan->NodeSetName(plan->regions().class_mp[plan->regions().class_of_state[v]])
        << " is secured";
  }
  EXPECT_GT(aimed, 0);
}

}  // namespace
}  // namespace opportune::planning
