#include "core/planning/simulation.h"

#include <random>

#include "core/mdp/sampling.h"

namespace opportune::planning {
namespace {

// Every action of the model state loops back to it.
bool Terminal(const mdp::Mdp& m, mdp::StateIndex s) {
  for (mdp::ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
    for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
      if (m.successor(t) != s) return false;
    }
  }
  return true;
}

size_t Slot(const NodeRegions& r, StateIndex v) {
  const int node = r.node_of_state[v];
  return node == kNoLocalNode ? size_t(r.num_nodes()) : size_t(node);
}

}  // namespace

absl::StatusOr<SimulationResult> Simulate(const std::shared_ptr<const Plan>& plan,
                                          mdp::StateIndex start,
                                          const SimulationOptions& options) {
  absl::StatusOr<StateIndex> v0 = plan->StartState(start);
  if (!v0.ok()) return v0.status();
  const NodeRegions& regions = plan->regions();
  const mdp::Mdp& m = plan->model();
  const Product& product = plan->product();
  const mdp::GraphView pm = product.graph();
  SimulationResult result;
  result.opportunistic.assign(size_t(regions.num_nodes()) + 1, 0);
  result.baseline.assign(size_t(regions.num_nodes()) + 1, 0);
  const std::vector<int> mp0 =
      regions.Members(regions.class_mp[regions.class_of_state[*v0]]);
  result.baseline_node = mp0.empty() ? kNoLocalNode : mp0.front();
  std::mt19937_64 rng(options.seed);
  for (int episode = 0; episode < options.episodes; ++episode) {
    // Opportunistic.
    Executor executor(plan, options.mode);
    absl::StatusOr<Decision> d = executor.Start(start);
    if (!d.ok()) return d.status();
    bool improved = false;
    for (int step = 0; step < options.max_steps && !Terminal(m, d->model_state); ++step) {
      const mdp::ChoiceIndex c =
          d->choices[size_t(std::find(d->actions.begin(), d->actions.end(), d->action) -
                            d->actions.begin())];
      const mdp::StateIndex next = m.successor(mdp::SampleTransition(m, c, rng));
      const StateIndex before = d->product_state;
      d = executor.Observe(next, m.action(c));
      if (!d.ok()) return d.status();
      // A worsening: the state left is an improvement over the state entered.
      result.opportunistic_worsening +=
          regions.Improves(d->product_state, before) ? 1 : 0;
      result.opportunistic_improvements += d->improved ? 1 : 0;
      improved = improved || d->improved;
      ++result.steps;
    }
    result.opportunistic_improved_episodes += improved ? 1 : 0;
    ++result.opportunistic[Slot(regions, d->product_state)];

    // Baseline: the almost-sure strategy of the start's first most-preferred node,
    // then (target reached) any non-worsening action; never re-planned.
    StateIndex v = *v0;
    for (int step = 0;
         step < options.max_steps && !Terminal(m, plan->product().model_state[v]);
         ++step) {
      ChoiceIndex c = kNoChoice;
      if (result.baseline_node != kNoLocalNode) {
        c = regions.almost_sure[size_t(result.baseline_node)].strategy[v];
      }
      if (c == kNoChoice) {
        for (ChoiceIndex e = pm.choice_begin(v); e < pm.choice_end(v) && c == kNoChoice;
             ++e) {
          if (plan->improvement().enabled.Test(e)) c = e;
        }
      }
      if (c == kNoChoice) c = pm.choice_begin(v);
      // The model's probabilities, at the product transition that mirrors the sample.
      const mdp::ChoiceIndex mc = product.ModelChoice(m, c);
      const size_t t = mdp::SampleTransition(m, mc, rng);
      v = pm.successor(pm.transition_begin(c) + (t - m.transition_begin(mc)));
    }
    ++result.baseline[Slot(regions, v)];
  }
  return result;
}

}  // namespace opportune::planning
