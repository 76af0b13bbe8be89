// Preference automata for n outcomes `F p_i`, ordered as a chain or by a random partial
// order: reachable product size, size after Moore minimization, and build time, over
// the full alphabet where |states| x 2^n fits the expansion budget (n = 8, 12), and
// lazily over the labels of a model (64 labels of at most two propositions each, as a
// gridworld's regions give) otherwise (n = 16: the full automaton would have 65,536
// states and 3^16 = 43 million (state, successor) edges).
#include <random>
#include <string>

#include "absl/strings/str_cat.h"
#include "benchmark/benchmark.h"
#include "core/preferences/preference_automaton.h"

namespace opportune::preferences {
namespace {

std::string Spec(int n, bool chain) {
  std::string s;
  for (int i = 0; i < n; ++i) absl::StrAppend(&s, "outcome o", i, " = F p", i, "\n");
  std::mt19937_64 rng(n);
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      // chain: o(i+1) > o(i); random: each forward pair with probability 1/4 (a DAG).
      const bool edge =
          chain ? j == i + 1 : std::uniform_int_distribution<int>(0, 3)(rng) == 0;
      if (edge) absl::StrAppend(&s, "o", j, " > o", i, "\n");
    }
  }
  return s;
}

void Run(benchmark::State& state, bool chain) {
  const int n = static_cast<int>(state.range(0));
  const std::string text = Spec(n, chain);
  size_t reachable = 0, minimized = 0, nodes = 0, letters = 0;
  for (auto _ : state) {
    auto order = BuildPreferenceOrder(*ParseSpecification(text));
    auto automaton = PreferenceAutomaton::Build(
        std::make_shared<const PreferenceOrder>(*std::move(order)));
    if (!automaton.ok()) {
      state.SkipWithError(std::string(automaton.status().message()).c_str());
      return;
    }
    std::vector<Label> used;
    absl::StatusOr<ExplicitPreferenceDfa> full = absl::UnknownError("");
    if (n <= 12) {
      full = Expand(**automaton, *AllLetters(**automaton));
    } else {
      std::mt19937_64 rng(7);
      used.push_back(0);
      for (int k = 1; k < 64; ++k) {
        used.push_back((Label{1} << (rng() % n)) |
                       (k % 2 == 0 ? Label{1} << (rng() % n) : 0));
      }
      full = Expand(**automaton, used);
    }
    if (!full.ok()) {
      state.SkipWithError(std::string(full.status().message()).c_str());
      return;
    }
    const ExplicitPreferenceDfa min = MinimizeMoore(*full);
    reachable = full->num_states;
    minimized = min.num_states;
    nodes = (*automaton)->num_nodes();
    letters = full->letters.size();
  }
  state.counters["letters"] = static_cast<double>(letters);
  state.counters["reachable"] = static_cast<double>(reachable);
  state.counters["minimized"] = static_cast<double>(minimized);
  state.counters["nodes"] = static_cast<double>(nodes);
}

void BM_Chain(benchmark::State& s) { Run(s, true); }
void BM_RandomOrder(benchmark::State& s) { Run(s, false); }
BENCHMARK(BM_Chain)
    ->Arg(8)
    ->Arg(12)
    ->Arg(16)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);
BENCHMARK(BM_RandomOrder)
    ->Arg(8)
    ->Arg(12)
    ->Arg(16)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

// The cost of one memoized step (the product's hot path): 16 outcomes, a walk over
// the 64 model labels after they have all been seen once.
void BM_MemoizedStep(benchmark::State& state) {
  auto order = BuildPreferenceOrder(*ParseSpecification(Spec(16, false)));
  auto a = *PreferenceAutomaton::Build(std::make_shared<const PreferenceOrder>(*order));
  std::vector<Label> labels;
  std::mt19937_64 rng(7);
  for (int k = 0; k < 64; ++k) labels.push_back(Label{1} << (rng() % 16));
  StateId q = a->initial();
  for (Label l : labels) q = a->Step(q, l);  // warm the memo along the walk
  size_t i = 0;
  q = a->initial();
  for (auto _ : state) {
    q = a->Step(q, labels[i++ & 63]);
    if ((i & 63) == 0) q = a->initial();
    benchmark::DoNotOptimize(q);
  }
}
BENCHMARK(BM_MemoizedStep);

}  // namespace
}  // namespace opportune::preferences
