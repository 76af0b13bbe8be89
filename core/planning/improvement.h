// The improvement MDP and its strategies (paper, Def. "Improvement MDP", Def. SPI /
// SASI and the Theorem; notes, section 6), without building it: its bottom copy is the
// product itself with the worsening choices disabled (one bit per choice), and its top
// copy is reached by the improving transitions, which the reachability algorithms take
// as exits (two array reads per transition). SPI is the positive region of the top
// copy, SASI the almost-sure region, each with permissive and canonical choices.
//
// Ranks: guaranteed[v] is the largest k such that from v some strategy makes k
// improvements in sequence almost surely (re-planning after each, as the executor
// does); possible[v] the same with positive probability. Level k is the region of
// level k - 1 reached through an improving transition, so each level costs one
// reachability computation; levels stop at `max_rank` (then the rank means "at least").
#ifndef OPPORTUNE_CORE_PLANNING_IMPROVEMENT_H_
#define OPPORTUNE_CORE_PLANNING_IMPROVEMENT_H_

#include <cstdint>
#include <functional>
#include <vector>

#include "absl/status/statusor.h"
#include "core/planning/node_regions.h"
#include "core/planning/product.h"
#include "core/planning/qualitative.h"

namespace opportune::planning {

struct ImprovementOptions {
  int max_rank = 8;  // 0 skips the ranks
  // Polled between searches, by one thread at a time; true cancels with CANCELLED.
  std::function<bool()> should_stop;
  // Threads for the non-worsening pass and the SASI and SPI chains (two of them);
  // 0: one per core. The solution does not depend on it.
  int threads = 1;
};

struct ImprovementSolution {
  // Per product choice: no successor is a worsening (the state is not an improvement
  // over any successor). The improvement MDP keeps exactly these.
  Bitset enabled;
  ReachabilityResult spi;
  ReachabilityResult sasi;
  HugeVector<uint8_t> guaranteed;  // per product state, see above
  HugeVector<uint8_t> possible;
  // Per local node W: the states from which a strategy that never worsens reaches
  // ASWin(W) with positive probability (the states where p*_W > 0). The nodes an
  // improvement can aim at are the better ones among these: a node reached only
  // through a worsening is no opportunity, since the improvement MDP disables it.
  std::vector<Bitset> securable;
  int max_rank = 0;
};

absl::StatusOr<ImprovementSolution> SolveImprovement(const Product& product,
                                                     const NodeRegions& regions,
                                                     const Predecessors& pred,
                                                     const ImprovementOptions& options);

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_IMPROVEMENT_H_
