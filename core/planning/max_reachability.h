// Maximal reachability probabilities, sound: for every state a certified interval
// [lo, hi] that contains Pmax of reaching the target (a target state, or a transition
// that exits: the improvement MDP's improving transitions), with hi - lo <= epsilon,
// and a memoryless strategy that attains at least lo. The quantitative side of
// opportunism (the paper's future work).
//
// The method, each step with its reason:
// 1. The qualitative precomputation fixes the exact 0s (outside the positive region)
//    and 1s (the almost-sure region), with PositiveRegion and AlmostSureRegion.
// 2. The maximal end components of the remaining ("maybe") states are collapsed, each
//    into one state whose choices are its members' choices that leave it: staying in
//    an end component forever never reaches the target, and without end components
//    the Bellman operator has one fixed point, so iteration from above converges too
//    (interval iteration: Haddad and Monmege, "Interval iteration algorithm for MDPs
//    and IMDPs", TCS 2018; Baier et al., CAV 2017).
// 3. The strongly connected components of the quotient are solved in topological
//    order (successors first). A component of one state is solved in one step
//    (v = max over choices of r / m, r the choice's probability of reaching the target
//    through its successors' values and m the probability that it leaves the class:
//    what leaves is summed, as 1 - stay would cancel); a larger one by interval
//    iteration (Gauss-Seidel sweeps of a lower bound from 0 and an upper bound from 1)
//    until its gaps are within its share of epsilon. Acyclic parts (battery models,
//    most gridworlds) thus take one pass.
// 4. The strategy plays, in each quotient state, the choice whose value set its lower
//    bound (rounded down, so the choice attains it); where the lower bound is 0, the
//    query's positive strategy (SPI's for the improvement MDP), so that no state with
//    a positive maximum is given a choice of probability 0. The lower bounds are a
//    post-fixed point of the Bellman operator, so in the end-component-free quotient
//    this strategy attains at least them. Inside a collapsed end component the members
//    move toward the member that owns the chosen leaving choice (a breadth-first order
//    over the component's own choices), so the strategy makes progress instead of
//    circling: value-optimal choices alone could stay in the component forever.
// Rounding and depth (docs/algorithms.md, "Certified bounds"): every bound is computed
// to within one unit in the last place with error-free transformations and moved one
// unit outward, or kept where nothing rounded (deterministic steps stay exact), so
// floating point never pushes the true value outside. Widths add up along chains of
// components; an iterated component stops within its share of what epsilon leaves
// above its successors' widths, the share from the most iterated components on a
// chain through it, so the widths stay within epsilon at any depth. Where double
// precision cannot resolve a share (10^4 slow cycles in a chain at epsilon 1e-10) the
// solve fails with OUT_OF_RANGE instead of iterating forever.
#ifndef OPPORTUNE_CORE_PLANNING_MAX_REACHABILITY_H_
#define OPPORTUNE_CORE_PLANNING_MAX_REACHABILITY_H_

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "absl/status/statusor.h"
#include "core/mdp/graph_view.h"
#include "core/planning/qualitative.h"
#include "core/util/bitset.h"
#include "core/util/huge_page_allocator.h"

namespace opportune::planning {

struct MaxReachabilityQuery {
  const Bitset* target = nullptr;       // required, one bit per state
  const Bitset* enabled = nullptr;      // optional, one bit per choice
  const ExitRelation* exits = nullptr;  // optional
  // Required: per transition of the graph, its probability.
  const double* probability = nullptr;
  double epsilon = 1e-6;  // in (0, 1)
  // Polled once per sweep of an iterated component; true cancels with CANCELLED.
  std::function<bool()> should_stop;
  // Optional: this query's positive and almost-sure regions (with its almost-sure
  // strategy) when the caller has them, as the improvement MDP's SPI and SASI are;
  // they are then not computed again. The caller vouches that they are this query's.
  const ReachabilityResult* positive = nullptr;
  const ReachabilityResult* almost_sure = nullptr;
};

struct MaxReachabilityResult {
  // Per state (arrays from the huge-page block cache, as the product's).
  HugeVector<double> lo;
  HugeVector<double> hi;
  // Per state: the strategy's choice; kNoChoice at target states and where no
  // strategy reaches the target (lo = hi = 0).
  HugeVector<ChoiceIndex> strategy;
  Bitset positive;            // Pmax > 0
  Bitset almost_sure;         // Pmax = 1
  size_t end_components = 0;  // maximal end components collapsed
  size_t components = 0;      // strongly connected components of the quotient
  size_t iterated_components = 0;
  size_t sweeps = 0;  // Gauss-Seidel sweeps over iterated components, summed
};

absl::StatusOr<MaxReachabilityResult> MaxReachability(mdp::GraphView m,
                                                      const Predecessors& pred,
                                                      const MaxReachabilityQuery& q);

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_MAX_REACHABILITY_H_
