// p*(v), the quantitative side of opportunism: on the improvement MDP
// (worsening choices disabled, so no strategy can ever worsen), the maximal
// probability of taking an improving transition from product state v, as a certified
// interval, with a strategy that attains it (MaxReachability). SASI states have
// p* = 1, SPI states 0 < p* <= 1, all others 0.
//
// The functions take the solution's parts, not a Plan: Plan::Solve calls them while
// the plan is being built (plan.h depends on this unit, not the other way round).
#ifndef OPPORTUNE_CORE_PLANNING_IMPROVEMENT_PROBABILITY_H_
#define OPPORTUNE_CORE_PLANNING_IMPROVEMENT_PROBABILITY_H_

#include <functional>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "core/mdp/mdp.h"
#include "core/planning/improvement.h"
#include "core/planning/max_reachability.h"
#include "core/planning/node_regions.h"
#include "core/planning/product.h"
#include "core/util/huge_page_allocator.h"

namespace opportune::planning {

// Per product transition, its probability in the model, each choice's normalized to
// sum to 1 (an array per transition, from the huge-page block cache, not zeroed first).
using TransitionProbabilities =
    std::vector<double, UninitializedHugePageAllocator<double>>;
TransitionProbabilities ProductProbabilities(const Product& product,
                                             const mdp::Mdp& model);

// What p* and p*_W are computed on: a solution's product (with its model), node
// regions and improvement MDP.
struct SolutionParts {
  const Product& product;
  const mdp::Mdp& model;
  const NodeRegions& regions;
  const ImprovementSolution& improvement;
};

absl::StatusOr<MaxReachabilityResult> ImprovementProbability(
    const SolutionParts& solution, double epsilon = 1e-6,
    const std::function<bool()>& should_stop = {});
// The same with the product's predecessor lists and its ProductProbabilities at hand
// (Plan::Solve has them).
absl::StatusOr<MaxReachabilityResult> ImprovementProbability(
    const SolutionParts& solution, const Predecessors& pred,
    absl::Span<const double> probability, double epsilon,
    const std::function<bool()>& should_stop);

// p*_W(v) for every local node W (index W): the maximal probability of reaching a
// state from which W can be secured almost surely, never worsening on the way (the
// improvement MDP's choices). The probabilities and predecessor lists are built once.
absl::StatusOr<std::vector<MaxReachabilityResult>> NodeProbabilities(
    const SolutionParts& solution, double epsilon = 1e-6,
    const std::function<bool()>& should_stop = {});
absl::StatusOr<std::vector<MaxReachabilityResult>> NodeProbabilities(
    const SolutionParts& solution, const Predecessors& pred,
    absl::Span<const double> probability, double epsilon,
    const std::function<bool()>& should_stop);

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_IMPROVEMENT_PROBABILITY_H_
