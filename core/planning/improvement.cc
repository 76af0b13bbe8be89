#include "core/planning/improvement.h"

#include <algorithm>
#include <utility>
#include <vector>

#include "absl/synchronization/mutex.h"
#include "core/util/parallel_for.h"

namespace opportune::planning {

absl::StatusOr<ImprovementSolution> SolveImprovement(const Product& product,
                                                     const NodeRegions& regions,
                                                     const Predecessors& pred,
                                                     const ImprovementOptions& options) {
  const mdp::GraphView m = product.graph();
  const size_t n = m.num_states();
  ImprovementSolution s;
  const Bitset none(n);  // no state of the bottom copy is a target by itself
  ExitRelation exits = regions.Exits();
  // The non-worsening choices and, among them, the improving transitions: one pass,
  // in slices of whole bit words so that threads never share a word.
  const int threads = ResolveThreads(options.threads);
  const size_t num_choices = m.num_choices();
  const size_t slice = (num_choices / size_t(threads) / 64 + 1) * 64;
  s.enabled = Bitset(num_choices);
  // Raw pointers: the compiler cannot tell that `out` grows without touching the
  // vectors, and would reload them per transition.
  const uint32_t* const class_of = regions.class_of_state.data();
  const uint8_t* const improves = regions.improves.data();
  const size_t classes = regions.num_classes();
  std::vector<std::vector<std::pair<ChoiceIndex, StateIndex>>> improving_in(
      static_cast<size_t>(threads));
  ParallelFor(size_t(threads), threads, [&](size_t i) {
    const size_t end = std::min(num_choices, (i + 1) * slice);
    std::vector<std::pair<ChoiceIndex, StateIndex>>& out = improving_in[i];
    for (auto c = static_cast<ChoiceIndex>(std::min(num_choices, i * slice)); c < end;
         ++c) {
      // Whether c is non-worsening (no successor is a worsening: the state is not an
      // improvement over any successor), and its improving transitions, in one look
      // at each successor's class. A step within a class neither improves nor
      // worsens: MP(Z) is an antichain, so no node of it beats another.
      const size_t from = class_of[m.state_of_choice(c)];
      const size_t kept = out.size();
      bool worsening = false;
      for (size_t t = m.transition_begin(c); t < m.transition_end(c) && !worsening; ++t) {
        const size_t to = class_of[m.successor(t)];
        if (to == from) continue;
        worsening = improves[to * classes + from] != 0;
        if (improves[from * classes + to] != 0) out.emplace_back(c, m.successor(t));
      }
      if (worsening) {
        out.resize(kept);
      } else {
        s.enabled.Set(c);
      }
    }
  });
  std::vector<std::pair<ChoiceIndex, StateIndex>> improving;
  for (const auto& part : improving_in) {
    improving.insert(improving.end(), part.begin(), part.end());
  }
  exits.transitions = &improving;
  const ReachabilityQuery q{&none, nullptr, &s.enabled, &exits};
  absl::Mutex stop_mutex;  // should_stop need not be thread-safe
  bool cancelled = false;
  auto stopped = [&] {
    absl::MutexLock lock(&stop_mutex);
    cancelled = cancelled || (options.should_stop && options.should_stop());
    return cancelled;
  };
  if (stopped()) return absl::CancelledError("cancelled before the improvement MDP");
  s.max_rank = options.max_rank;
  s.guaranteed.assign(n, 0);
  s.possible.assign(n, 0);
  // SASI with the guaranteed ranks, SPI with the possible ones: two independent
  // chains of searches.
  ParallelFor(2, threads, [&](size_t chain) {
    const bool almost_sure = chain == 0;
    ReachabilityResult& first = almost_sure ? s.sasi : s.spi;
    first = almost_sure ? AlmostSureRegion(m, pred, q) : PositiveRegion(m, pred, q);
    HugeVector<uint8_t>& rank = almost_sure ? s.guaranteed : s.possible;
    Bitset level = first.region;  // level 1
    for (int k = 1; k <= options.max_rank; ++k) {
      if (level.Count() == 0) break;
      level.ForEach([&](size_t v) { rank[v] = static_cast<uint8_t>(k); });
      if (k == options.max_rank || stopped()) break;
      ExitRelation into = exits;
      into.into = &level;
      const ReachabilityQuery next{&none, nullptr, &s.enabled, &into};
      Bitset deeper = almost_sure ? AlmostSureRegion(m, pred, next).region
                                  : PositiveRegion(m, pred, next).region;
      if (deeper == level) {  // a fixpoint: as many improvements as one likes
        level.ForEach(
            [&](size_t v) { rank[v] = static_cast<uint8_t>(options.max_rank); });
        break;
      }
      level = std::move(deeper);
    }
  });
  if (cancelled) return absl::CancelledError("cancelled while ranking improvements");
  // One positive search per node, on the non-worsening choices only.
  s.securable.resize(regions.almost_sure.size());
  ParallelFor(regions.almost_sure.size(), threads, [&](size_t w) {
    if (stopped()) return;
    const ReachabilityQuery secure{&regions.almost_sure[w].region, nullptr, &s.enabled,
                                   nullptr};
    s.securable[w] = PositiveRegion(m, pred, secure).region;
  });
  if (cancelled) {
    return absl::CancelledError("cancelled while finding improvement targets");
  }
  return s;
}

}  // namespace opportune::planning
