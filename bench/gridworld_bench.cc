// Gridworld families: slippery N x N worlds (every cell pushes along one
// arrow, about 8 transitions per state) and worlds with a battery. Per model: size,
// load time (parsing the .grid text and building the MDP), one backward BFS pass (the
// yardstick), the almost-sure region of a region label as a ratio to that pass, the
// product with a 3-outcome preference automaton and its almost-sure region, and
// memory per transition measured from the process's resident size.
// OPPORTUNE_BENCH_ONLY=NAME runs one model (e.g. slippery-1000).
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <random>
#include <string>

#include "absl/strings/str_cat.h"
#include "bench/bench_util.h"
#include "core/mdp/gridworld.h"
#include "core/planning/build_product.h"
#include "core/planning/product.h"
#include "core/planning/qualitative.h"
#include "core/preferences/preference_automaton.h"
#include "core/preferences/specification.h"
#include "tests/support/gridworld_families.h"

namespace opportune::bench {
namespace {

using mdp::GridworldSpec;

Bitset LabelSet(const mdp::Mdp& m, const std::string& name) {
  const int p = m.proposition_index(name);
  Bitset set(m.num_states());
  for (mdp::StateIndex s = 0; s < m.num_states(); ++s) {
    if (((m.label(s) >> p) & 1) != 0) set.Set(s);
  }
  return set;
}

constexpr char kSpec[] =
    "outcome A = F a\noutcome B = F b\noutcome C = F c\nB > A\nC > A\n";

int Run(const std::string& name, const GridworldSpec& generated,
        const preferences::PreferenceAutomaton& automaton) {
  const size_t rss0 = CurrentRss();
  if (const char* only = std::getenv("OPPORTUNE_BENCH_ONLY");
      only != nullptr && name != only) {
    return 0;
  }
  std::string text = mdp::GridworldToText(generated);
  const size_t text_bytes = text.size();
  absl::StatusOr<mdp::Mdp> m = absl::UnknownError("");
  const double load = Seconds([&] {
    absl::StatusOr<GridworldSpec> spec = mdp::ParseGridworld(text, name);
    m = spec.ok() ? mdp::BuildGridworld(*spec) : spec.status();
  });
  if (!m.ok()) {
    std::printf("%s: %s\n", name.c_str(), std::string(m.status().message()).c_str());
    return 1;
  }
  std::string().swap(text);
  malloc_trim(0);  // hand the parser's freed small blocks back before measuring
  // What the model keeps, then the peak of the analysis on top of the model.
  const size_t model_bytes = CurrentRss() - rss0;
  ResetPeakRss();
  const Bitset target = LabelSet(*m, "a");
  planning::Predecessors pred(*m);
  const planning::ReachabilityQuery q{&target, nullptr, nullptr};
  size_t rounds = 0;
  const double pass = Best([&] { BackwardPass(*m, pred, target); });
  const double as =
      Best([&] { rounds = planning::AlmostSureRegion(*m, pred, q).rounds; });
  const size_t peak_bytes = PeakRss() - rss0;  // model + predecessors + analysis
  const double tr = double(m->num_transitions());

  absl::StatusOr<planning::Product> p = absl::UnknownError("");
  const double product_time = Seconds([&] { p = planning::BuildProduct(*m, automaton); });
  if (!p.ok()) {
    std::printf("%s: %s\n", name.c_str(), std::string(p.status().message()).c_str());
    return 1;
  }
  // Target on the product: outcome B satisfied (the automaton tracks it).
  const Bitset p_target = planning::ProductStatesWhere(
      *p, [&](uint32_t q) { return (automaton.Satisfied(q) & 0b10) != 0; });
  const planning::Predecessors p_pred(p->graph());
  const planning::ReachabilityQuery pq{&p_target, nullptr, nullptr};
  const double p_pass = Best([&] { BackwardPass(p->graph(), p_pred, p_target); });
  const double p_as = Best([&] { planning::AlmostSureRegion(p->graph(), p_pred, pq); });

  std::printf(
      "%-14s %9zu %10zu %5.2f %6.1fM %7.3f %7.4f %7.4f %6.2f %3zu %6.1f %6.1f | %9zu "
      "%10zu %7.3f %7.4f %6.2f\n",
      name.c_str(), m->num_states(), m->num_transitions(), tr / m->num_states(),
      text_bytes / 1e6, load, pass, as, as / pass, rounds, model_bytes / tr,
      peak_bytes / tr, p->num_states(), p->num_transitions(), product_time, p_as,
      p_as / p_pass);
  return 0;
}

}  // namespace
}  // namespace opportune::bench

int main() {
  using namespace opportune;
  auto order =
      preferences::BuildPreferenceOrder(*preferences::ParseSpecification(bench::kSpec));
  auto automaton = preferences::PreferenceAutomaton::Build(
      std::make_shared<const preferences::PreferenceOrder>(*order));
  if (!automaton.ok()) return 1;
  std::printf(
      "%-14s %9s %10s %5s %7s %7s %7s %7s %6s %3s %6s %6s | %9s %10s %7s %7s %6s\n",
      "model", "states", "trans", "tr/s", "text", "load_s", "pass_s", "as_s", "as/pa",
      "rnd", "mB/tr", "pkB/tr", "prod_st", "prod_tr", "prod_s", "p_as_s", "as/pa");
  for (int32_t n : {250, 500, 1000}) {
    if (bench::InChild([&] {
          return bench::Run(absl::StrCat("slippery-", n), testing::Slippery(n),
                            **automaton);
        }) != 0)
      return 1;
  }
  for (int32_t n : {32, 64, 100}) {
    if (bench::InChild([&] {
          return bench::Run(absl::StrCat("battery-", n, "x", n),
                            testing::WithBattery(n, n), **automaton);
        }) != 0)
      return 1;
  }
  return 0;
}
