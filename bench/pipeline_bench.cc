// The whole planning pipeline on the battery gridworld family with a
// 5-outcome specification: product, predecessors, the regions of every preference
// node, the improvement MDP (SPI, SASI, improvement ranks). Per model: sizes, time per
// phase and in total, and the total as a ratio to one backward breadth-first pass over
// the product measured in the same run (the goal: about k + 4 passes for k nodes).
// Each model is solved first in a fresh process ("cold": every array is memory the
// process has never touched, which costs about 3 ms per MB on the virtual machines
// we run on), then three times more in the same process ("warm", the median of the
// three: what a server that has solved before sees), with one thread per core; then
// three times with one thread ("warm1": the work itself, against the one-thread pass).
// OPPORTUNE_MAX_RANK=N limits the improvement ranks (0: none; default 8).
#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "bench/bench_util.h"
#include "core/planning/plan.h"
#include "core/preferences/preference_automaton.h"
#include "tests/support/gridworld_families.h"

namespace opportune::bench {
namespace {

constexpr absl::string_view kSpec =

    "outcome A = F a\noutcome B = F b\noutcome C = F c\noutcome D = F d\n"
    "outcome E = F e\nB > A\nC > A\nD > B\nE > C\n";

int Run(int32_t n, const std::shared_ptr<const preferences::PreferenceAutomaton>& a) {
  absl::StatusOr<mdp::Mdp> m = mdp::BuildGridworld(testing::WithBattery(n, n, 5));
  if (!m.ok()) return 1;
  auto model = std::make_shared<const mdp::Mdp>(*std::move(m));
  planning::SolveOptions options;
  if (const char* r = std::getenv("OPPORTUNE_MAX_RANK")) options.max_rank = std::atoi(r);
  // The first plan is kept for the pass; later ones are dropped at once, so that a
  // warm solve reuses the memory of the one before.
  struct Solved {
    std::vector<planning::PhaseTime> phases;
    double total;
  };
  std::vector<Solved> runs;
  std::shared_ptr<const planning::Plan> first;
  for (int i = 0; i < 7; ++i) {
    options.threads = i < 4 ? 0 : 1;  // runs 4-6: one thread
    absl::StatusOr<std::shared_ptr<const planning::Plan>> plan = absl::UnknownError("");
    const double total =
        Seconds([&] { plan = planning::Plan::Solve(model, a, options); });
    if (!plan.ok()) {
      std::printf("%s\n", std::string(plan.status().message()).c_str());
      return 1;
    }
    runs.push_back(Solved{(*plan)->phases(), total});
    if (i == 0) first = *std::move(plan);
  }
  auto by_total = [](const Solved& x, const Solved& y) { return x.total < y.total; };
  std::sort(runs.begin() + 1, runs.begin() + 4, by_total);
  std::sort(runs.begin() + 4, runs.end(), by_total);
  const planning::Plan& p = *first;
  const mdp::GraphView pm = p.product().graph();
  const planning::Predecessors pred(pm);
  Bitset final_states(pm.num_states());
  for (planning::StateIndex v = 0; v < pm.num_states(); ++v) {
    if (a->IsFinal(p.product().automaton_state[v])) final_states.Set(v);
  }
  const double pass = Best([&] { BackwardPass(pm, pred, final_states); });
  const int k = p.regions().num_nodes();
  const std::array<std::pair<const char*, const Solved*>, 3> rows = {
      {{"cold", runs.data()}, {"warm", &runs[2]}, {"warm1", &runs[5]}}};
  for (const auto& [kind, run] : rows) {
    std::printf("%-12s %-5s %9zu %10zu %3d", absl::StrCat("battery-", n).c_str(), kind,
                pm.num_states(), pm.num_transitions(), k);
    for (const planning::PhaseTime& t : run->phases) {
      std::printf(" %9.3f", t.seconds);
    }
    std::printf(" %8.3f %8.4f %7.1f %5d\n", run->total, pass, run->total / pass, k + 4);
  }
  return 0;
}

}  // namespace
}  // namespace opportune::bench

int main() {
  auto automaton = opportune::preferences::CompileSpecification(opportune::bench::kSpec);
  if (!automaton.ok()) return 1;
  std::printf("%-12s %-5s %9s %10s %3s %9s %9s %9s %9s %8s %8s %7s %5s\n", "model", "",
              "prod_st", "prod_tr", "k", "product", "preds", "nodes", "improve",
              "total_s", "pass_s", "tot/pa", "k+4");
  for (int32_t n : {32, 64, 100}) {
    if (opportune::bench::InChild([&] { return opportune::bench::Run(n, *automaton); }) !=
        0) {
      return 1;
    }
  }
  return 0;
}
