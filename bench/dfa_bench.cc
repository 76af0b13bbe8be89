// scLTL -> DFA translation on the formula families (and-F, or-F, nested until,
// sequences) and on random formulas.
// Counters: states/edges of the minimal DFA, residual states before minimization,
// refinement rounds, and the time of the two phases (exploration, minimization).
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "benchmark/benchmark.h"
#include "core/automata/translate.h"
#include "tests/support/lasso.h"
#include "tests/support/random_formula.h"

namespace opportune::automata {
namespace {

std::string P(int i) { return absl::StrCat("p", i); }

std::string Conjunction(int n) {
  std::string s;
  for (int i = 1; i <= n; ++i) absl::StrAppend(&s, i > 1 ? " & " : "", "F ", P(i));
  return s;
}
std::string Sequenced(int n, bool with_next) {
  std::string s = absl::StrCat("F ", P(n));
  for (int i = n - 1; i >= 1; --i)
    s = absl::StrCat("F(", P(i), " & ", with_next ? "X " : "", s, ")");
  return s;
}
std::string RightUntil(int n) {
  std::string s = P(n);
  for (int i = n - 1; i >= 1; --i) s = absl::StrCat(P(i), " U (", s, ")");
  return s;
}
std::string LeftUntil(int n) {
  std::string s = P(1);
  for (int i = 2; i <= n; ++i) s = absl::StrCat("(", s, ") U ", P(i));
  return s;
}

void Translate(benchmark::State& state, const std::string& formula) {
  TranslationStats stats;
  TranslateOptions options;
  options.stats = &stats;
  size_t states = 0;
  size_t edges = 0;
  for (auto _ : state) {
    absl::StatusOr<Dfa> dfa = TranslateScLtl(formula, options);
    if (!dfa.ok()) {
      state.SkipWithError(std::string(dfa.status().message()).c_str());
      return;
    }
    states = dfa->num_states();
    edges = dfa->num_edges();
    benchmark::DoNotOptimize(dfa);
  }
  state.counters["states"] = static_cast<double>(states);
  state.counters["edges"] = static_cast<double>(edges);
  state.counters["residuals"] = static_cast<double>(stats.residual_states);
  state.counters["rounds"] = static_cast<double>(stats.refinement_rounds);
  state.counters["explore_ms"] = stats.explore_seconds * 1e3;
  state.counters["minimize_ms"] = stats.minimize_seconds * 1e3;
}

void BM_Conjunction(benchmark::State& s) { Translate(s, Conjunction(s.range(0))); }
void BM_Sequenced(benchmark::State& s) { Translate(s, Sequenced(s.range(0), false)); }
void BM_SequencedNext(benchmark::State& s) { Translate(s, Sequenced(s.range(0), true)); }
void BM_RightUntil(benchmark::State& s) { Translate(s, RightUntil(s.range(0))); }
void BM_LeftUntil(benchmark::State& s) { Translate(s, LeftUntil(s.range(0))); }

BENCHMARK(BM_Conjunction)
    ->DenseRange(2, 12, 2)
    ->Arg(13)
    ->Arg(14)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Sequenced)->Arg(4)->Arg(8)->Arg(16)->Arg(24)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SequencedNext)
    ->Arg(4)
    ->Arg(8)
    ->Arg(16)
    ->Arg(24)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RightUntil)->Arg(4)->Arg(8)->Arg(16)->Arg(24)->Unit(benchmark::kMillisecond);
// n = 14 (8,193 states, 7.3M edges) takes about 33 s, nearly all in guard covering;
// see docs/benchmarks.md.
BENCHMARK(BM_LeftUntil)->DenseRange(4, 12, 2)->Unit(benchmark::kMillisecond);

// 1,000 random scLTL formulas (up to 12 operators, 3 propositions) per iteration.
void BM_RandomFormulas(benchmark::State& state) {
  std::mt19937_64 rng(1);
  std::vector<std::string> formulas;
  for (int i = 0; i < 1000; ++i) {
    formulas.push_back(
        testing::Print(testing::RandomScLtl(rng, 3, static_cast<int>(state.range(0))),
                       {"a", "b", "c"}, 1));
  }
  size_t states = 0;
  for (auto _ : state) {
    states = 0;
    for (const std::string& f : formulas) states += TranslateScLtl(f)->num_states();
  }
  state.counters["formulas"] = 1000;
  state.counters["mean_states"] = static_cast<double>(states) / 1000;
  state.counters["us_per_formula"] = benchmark::Counter(
      1000, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_RandomFormulas)->Arg(12)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace opportune::automata

BENCHMARK_MAIN();
