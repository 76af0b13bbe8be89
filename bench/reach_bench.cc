// Qualitative reachability on the QVBS models (../shared/benchmarks/qvbs): load time,
// one backward breadth-first pass (the yardstick), and the positive and almost-sure
// regions, with the almost-sure time as a ratio to the pass measured in the same run.
// Each timing is the best of 3 runs.
#include <algorithm>
#include <cstdio>
#include <string>

#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/mdp/prism_explicit.h"
#include "core/planning/qualitative.h"

namespace opportune {
namespace {

template <typename F>
double Best(F f) {
  double best = 1e30;
  for (int i = 0; i < 3; ++i) {
    const absl::Time t = absl::Now();
    f();
    best = std::min(best, absl::ToDoubleSeconds(absl::Now() - t));
  }
  return best;
}

// One plain backward BFS from the target over all choices: the cost floor of any
// graph-based qualitative algorithm.
size_t BackwardPass(const mdp::Mdp& m, const planning::Predecessors& pred,
                    const Bitset& target) {
  Bitset seen(m.num_states());
  std::vector<mdp::StateIndex> queue;
  for (mdp::StateIndex s = 0; s < m.num_states(); ++s) {
    if (target.Test(s)) {
      seen.Set(s);
      queue.push_back(s);
    }
  }
  for (size_t h = 0; h < queue.size(); ++h) {
    for (const mdp::ChoiceIndex* c = pred.begin(queue[h]); c != pred.end(queue[h]); ++c) {
      const mdp::StateIndex s = m.state_of_choice(*c);
      if (!seen.Test(s)) {
        seen.Set(s);
        queue.push_back(s);
      }
    }
  }
  return queue.size();
}

}  // namespace
}  // namespace opportune

int main(int argc, char** argv) {
  using namespace opportune;
  const std::string dir = argc > 1 ? argv[1] : "../shared/benchmarks/qvbs";
  std::printf("%-5s %10s %11s %8s %8s %9s %9s %9s %7s %7s\n", "model", "states",
              "transitions", "load_s", "pass_s", "pos_s", "as_s", "as/pass", "rounds",
              "B/tr");
  for (const char* name : {"zc", "pz", "csma", "cons"}) {
    const std::string base = dir + "/" + name;
    absl::StatusOr<mdp::Mdp> m = absl::UnknownError("");
    const double load = absl::ToDoubleSeconds([&] {
      const absl::Time t = absl::Now();
      m = mdp::ReadPrismExplicit(base + ".tra.xz", base + ".lab");
      return absl::Now() - t;
    }());
    if (!m.ok()) {
      std::printf("%s: %s\n", name, std::string(m.status().message()).c_str());
      return 1;
    }
    const int target_p = m->proposition_index("target");
    const int avoid_p = m->proposition_index("avoid");
    Bitset target(m->num_states()), avoid(m->num_states());
    for (mdp::StateIndex s = 0; s < m->num_states(); ++s) {
      if ((m->label(s) >> target_p) & 1) target.Set(s);
      if (avoid_p >= 0 && ((m->label(s) >> avoid_p) & 1)) avoid.Set(s);
    }
    const planning::Predecessors pred(*m);
    const planning::ReachabilityQuery q{&target, avoid_p >= 0 ? &avoid : nullptr,
                                        nullptr};
    size_t rounds = 0;
    const double pass = Best([&] { BackwardPass(*m, pred, target); });
    const double pos = Best([&] { planning::PositiveRegion(*m, pred, q); });
    const double as =
        Best([&] { rounds = planning::AlmostSureRegion(*m, pred, q).rounds; });
    // Model bytes: CSR arrays (successor 4 + probability 8 per transition, 4 + 4 + 4 per
    // choice, 4 + 8 per state) plus predecessor lists (4 per transition, 4 per state).
    const double bytes =
        16.0 * m->num_transitions() + 12.0 * m->num_choices() + 16.0 * m->num_states();
    std::printf("%-5s %10zu %11zu %8.2f %8.4f %9.4f %9.4f %9.2f %7zu %7.1f\n", name,
                m->num_states(), m->num_transitions(), load, pass, pos, as, as / pass,
                rounds, bytes / m->num_transitions());
  }
  return 0;
}
