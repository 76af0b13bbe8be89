// Qualitative reachability on the QVBS models (tests/data/qvbs): load time,
// one backward breadth-first pass (the yardstick), and the positive and almost-sure
// regions, with the almost-sure time as a ratio to the pass measured in the same run.
// Each timing is the best of 3 runs; each model runs in its own process, whose
// resident memory gives the model's bytes per transition and the analysis' peak.
#include <cstdio>
#include <string>

#include "bench/bench_util.h"
#include "core/mdp/prism_explicit.h"
#include "core/planning/qualitative.h"

namespace opportune::bench {
namespace {

int Run(const std::string& dir, const char* name) {
  const std::string base = dir + "/" + name;
  const size_t rss0 = CurrentRss();
  absl::StatusOr<mdp::Mdp> m = absl::UnknownError("");
  const double load =
      Seconds([&] { m = mdp::ReadPrismExplicit(base + ".tra.xz", base + ".lab"); });
  if (!m.ok()) {
    std::printf("%s: %s\n", name, std::string(m.status().message()).c_str());
    return 1;
  }
  malloc_trim(0);
  const size_t model_bytes = CurrentRss() - rss0;
  ResetPeakRss();
  const int target_p = m->proposition_index("target");
  const int avoid_p = m->proposition_index("avoid");
  Bitset target(m->num_states());
  Bitset avoid(m->num_states());
  for (mdp::StateIndex s = 0; s < m->num_states(); ++s) {
    if (((m->label(s) >> target_p) & 1) != 0) target.Set(s);
    if (avoid_p >= 0 && ((m->label(s) >> avoid_p) & 1) != 0) avoid.Set(s);
  }
  const planning::Predecessors pred(*m);
  const planning::ReachabilityQuery q{&target, avoid_p >= 0 ? &avoid : nullptr, nullptr};
  size_t rounds = 0;
  const double pass = Best([&] { BackwardPass(*m, pred, target); });
  const double pos = Best([&] { planning::PositiveRegion(*m, pred, q); });
  const double as =
      Best([&] { rounds = planning::AlmostSureRegion(*m, pred, q).rounds; });
  const double tr = static_cast<double>(m->num_transitions());
  std::printf("%-5s %10zu %11zu %7.2f %8.4f %8.4f %8.4f %7.2f %6zu %6.1f %6.1f\n", name,
              m->num_states(), m->num_transitions(), load, pass, pos, as, as / pass,
              rounds, model_bytes / tr, (PeakRss() - rss0) / tr);
  return 0;
}

}  // namespace
}  // namespace opportune::bench

int main(int argc, char** argv) {
  const std::string dir = argc > 1 ? argv[1] : "tests/data/qvbs";
  std::printf("%-5s %10s %11s %7s %8s %8s %8s %7s %6s %6s %6s\n", "model", "states",
              "transitions", "load_s", "pass_s", "pos_s", "as_s", "as/pass", "rounds",
              "mB/tr", "pkB/tr");
  for (const char* name : {"zc", "pz", "csma", "cons"}) {
    if (opportune::bench::InChild([&] { return opportune::bench::Run(dir, name); }) != 0)
      return 1;
  }
  return 0;
}
