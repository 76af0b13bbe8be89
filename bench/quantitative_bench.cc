// Quantitative opportunism: p*(v) on the improvement MDP, certified to
// epsilon = 1e-6 (ImprovementProbability), as a ratio to one backward pass over the
// same improvement MDP (the positive region of its improving transitions, which is
// what SPI costs), on the battery family (acyclic apart from absorbing states: the
// goal is at most 3 passes), the slippery family (cyclic, but p* in {0, 1}) and the
// gambles family (cyclic, p* strictly between 0 and 1 where iterated). Next to it, plain
// value iteration on the same model, stopped when no value changes by more than 1e-6: its
// sweeps, and its largest error, which only the certified bounds can tell.
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "bench/bench_util.h"
#include "core/planning/improvement_probability.h"
#include "core/planning/plan.h"
#include "core/preferences/preference_automaton.h"
#include "tests/support/gridworld_families.h"

namespace opportune::bench {
namespace {

constexpr char kBatterySpec[] =
    "outcome A = F a\noutcome B = F b\noutcome C = F c\noutcome D = F d\n"
    "outcome E = F e\nB > A\nC > A\nD > B\nE > C\n";
// The gridworld benchmark's specification. In this family p* is 0 or 1 everywhere
// (a slip can always be retried, and the regions can be walked around): the
// qualitative precomputation settles every state and nothing is iterated.
constexpr char kSlipperySpec[] =
    "outcome A = F a\noutcome B = F b\noutcome C = F c\nB > A\nC > A\n";
// The gambles family (cyclic, p* strictly between 0 and 1 on strongly connected parts):
// b before any hazard c is better than a.
constexpr char kGamblesSpec[] = "outcome A = F a\noutcome B = !c U b\nB > A\n";

// Plain value iteration from 0 (Gauss-Seidel), stopped on small changes: sweeps.
int PlainValueIteration(const planning::Plan& plan, absl::Span<const double> probability,
                        std::vector<double>& v) {
  const planning::Product& p = plan.product();
  const mdp::GraphView g = p.graph();
  const planning::ExitRelation exits = plan.regions().Exits();
  const Bitset& enabled = plan.improvement().enabled;
  v.assign(g.num_states(), 0.0);
  for (int sweep = 1; sweep <= 1000000; ++sweep) {
    double change = 0;
    for (planning::StateIndex s = 0; s < g.num_states(); ++s) {
      double best = 0;
      for (planning::ChoiceIndex c = g.choice_begin(s); c < g.choice_end(s); ++c) {
        if (!enabled.Test(c)) continue;
        double value = 0;
        for (size_t t = g.transition_begin(c); t < g.transition_end(c); ++t) {
          const planning::StateIndex u = g.successor(t);
          value += probability[t] * (exits.Exits(s, u) ? 1.0 : v[u]);
        }
        best = std::max(best, value);
      }
      change = std::max(change, best - v[s]);
      v[s] = best;
    }
    if (change <= 1e-6) return sweep;
  }
  return -1;
}

int Run(const std::string& name, const mdp::GridworldSpec& spec, const char* text) {
  absl::StatusOr<mdp::Mdp> m = mdp::BuildGridworld(spec);
  auto automaton = preferences::CompileSpecification(text);
  if (!m.ok() || !automaton.ok()) return 1;
  auto model = std::make_shared<const mdp::Mdp>(*std::move(m));
  planning::SolveOptions options;
  options.threads = 1;
  options.max_rank = 0;
  absl::StatusOr<std::shared_ptr<const planning::Plan>> plan =
      planning::Plan::Solve(model, *automaton, options);
  if (!plan.ok()) {
    std::printf("%s\n", std::string(plan.status().message()).c_str());
    return 1;
  }
  const planning::Plan& p = **plan;
  const mdp::GraphView g = p.product().graph();
  const planning::Predecessors pred(g);
  const Bitset none(g.num_states());
  const planning::ExitRelation exits = p.regions().Exits();
  const planning::ReachabilityQuery spi{&none, nullptr, &p.improvement().enabled, &exits};
  const double pass = Best([&] { planning::PositiveRegion(g, pred, spi); });
  absl::StatusOr<planning::MaxReachabilityResult> r = absl::UnknownError("");
  // With the predecessor lists at hand, as in Plan::Solve; the transition
  // probabilities are part of the solve.
  const double solve = Best([&] {
    r = planning::ImprovementProbability(
        {p.product(), p.model(), p.regions(), p.improvement()}, pred,
        planning::ProductProbabilities(p.product(), p.model()), 1e-6, {});
  });
  if (!r.ok()) return 1;
  double width = 0;
  size_t between = 0;
  for (size_t s = 0; s < g.num_states(); ++s) {
    width = std::max(width, r->hi[s] - r->lo[s]);
    if (r->lo[s] > 0 && r->hi[s] < 1) ++between;
  }
  const planning::TransitionProbabilities probability =
      planning::ProductProbabilities(p.product(), p.model());
  std::vector<double> v;
  int sweeps = 0;
  const double vi = Seconds([&] { sweeps = PlainValueIteration(p, probability, v); });
  double error = 0;  // at least this far from the true value somewhere
  for (size_t s = 0; s < g.num_states(); ++s) {
    error = std::max({error, r->lo[s] - v[s], v[s] - r->hi[s]});
  }
  std::printf(
      "%-16s %9zu %10zu %8zu %6zu %6zu %6zu %9.4f %9.4f %7.1f %8.1e | %7d %8.3f %8.1e\n",
      name.c_str(), g.num_states(), g.num_transitions(), between, r->end_components,
      r->iterated_components, r->sweeps, pass, solve, solve / pass, width, sweeps, vi,
      error);
  return 0;
}

}  // namespace
}  // namespace opportune::bench

int main() {
  using opportune::bench::InChild;
  using opportune::bench::Run;
  std::printf("%-16s %9s %10s %8s %6s %6s %6s %9s %9s %7s %8s | %7s %8s %8s\n", "model",
              "prod_st", "prod_tr", "0<p*<1", "ECs", "iter", "sweeps", "pass_s", "p*_s",
              "p*/pa", "width", "VI_sw", "VI_s", "VI_err>=");
  for (int32_t n : {32, 64, 100}) {
    if (InChild([&] {
          return Run(absl::StrCat("battery-", n),
                     opportune::testing::WithBattery(n, n, 5),
                     opportune::bench::kBatterySpec);
        }) != 0) {
      return 1;
    }
  }
  for (int32_t n : {250, 500}) {
    if (InChild([&] {
          return Run(absl::StrCat("slippery-", n), opportune::testing::Slippery(n),
                     opportune::bench::kSlipperySpec);
        }) != 0) {
      return 1;
    }
  }
  for (int32_t n : {100, 250, 500}) {
    if (InChild([&] {
          return Run(absl::StrCat("gambles-", n), opportune::testing::Gambles(n),
                     opportune::bench::kGamblesSpec);
        }) != 0) {
      return 1;
    }
  }
  return 0;
}
