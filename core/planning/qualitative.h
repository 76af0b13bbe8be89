// Qualitative reachability on an Mdp (a model or a product, which is an Mdp too):
// the states from which some strategy reaches `target` while avoiding `avoid`
// (!avoid U target) with positive probability (Pmax > 0) or with probability 1
// (Pmax = 1), each with a memoryless strategy that achieves it, and the permissive set
// of choices. Optionally only `enabled` choices may be used, and some transitions may
// count as reaching the target (`exits`): together they are the improvement MDP.
//
// Time: the positive region is one backward breadth-first pass over predecessor
// lists, O(states + transitions). The almost-sure region alternates (a) removing
// losing states and, through predecessor lists, every choice that can enter them,
// with per-state counts of remaining choices (amortized O(transitions) over the whole
// run), and (b) one backward pass that keeps only states that can still reach the
// target; it stops when (b) removes nothing. Each round removes the whole losing
// attractor at once, so rounds stay few.
#ifndef OPPORTUNE_CORE_PLANNING_QUALITATIVE_H_
#define OPPORTUNE_CORE_PLANNING_QUALITATIVE_H_

#include <utility>
#include <vector>

#include "core/mdp/graph_view.h"
#include "core/planning/region_strategy.h"
#include "core/util/bitset.h"
#include "core/util/huge_page_allocator.h"
#include "core/util/prefetch.h"

namespace opportune::planning {

// Reverse edges: for each state, the choices with a transition into it (a choice that
// reaches a state twice is listed twice). Build once, reuse for every query.
class Predecessors {
 public:
  // On `threads` threads (at least one); the lists do not depend on it.
  explicit Predecessors(mdp::GraphView m, int threads = 1);
  const ChoiceIndex* begin(StateIndex s) const { return choices_.data() + begin_[s]; }
  const ChoiceIndex* end(StateIndex s) const { return choices_.data() + begin_[s + 1]; }
  // Hints that s's list will be read soon: a search that knows its queue asks for the
  // list's offset well ahead (PrefetchOffset), then for the list itself.
  void PrefetchOffset(StateIndex s) const { PrefetchForRead(&begin_[s]); }
  void PrefetchList(StateIndex s) const { PrefetchForRead(begin(s)); }

 private:
  HugeVector<uint32_t> begin_;
  HugeVector<ChoiceIndex> choices_;
};

// Transitions that reach the target by themselves, whatever their successor: the
// improvement MDP's jumps into its top copy (paper, Def. "Improvement MDP"), so that
// the bottom copy is the model itself and no second copy is built. A transition
// u -> v exits iff table[class_of[u] * num_classes + class_of[v]] and, when `into` is
// given, v is in `into`.
struct ExitRelation {
  const HugeVector<uint32_t>* class_of = nullptr;  // per state
  const std::vector<uint8_t>* table = nullptr;     // num_classes x num_classes
  uint32_t num_classes = 0;
  const Bitset* into = nullptr;  // optional, one bit per state
  // Optional: every (choice, successor) of a transition that exits without `into`,
  // in choice order, so that a query finds its exit choices without reading every
  // transition (the improvement ranks ask many queries of one relation).
  const std::vector<std::pair<ChoiceIndex, StateIndex>>* transitions = nullptr;
  bool Exits(StateIndex u, StateIndex v) const {
    return (*table)[size_t{(*class_of)[u]} * num_classes + (*class_of)[v]] != 0 &&
           (into == nullptr || into->Test(v));
  }
};

struct ReachabilityQuery {
  const Bitset* target = nullptr;       // required, one bit per state
  const Bitset* avoid = nullptr;        // optional, one bit per state
  const Bitset* enabled = nullptr;      // optional, one bit per choice
  const ExitRelation* exits = nullptr;  // optional
  // Optional, one bit per state: target states all of whose predecessors are target
  // states too (the caller vouches for it), so a search need not read their
  // predecessor lists. For a target made of whole product blocks, the product's
  // own_block_predecessors qualifies.
  const Bitset* closed_targets = nullptr;
};

struct ReachabilityResult {
  Bitset region;  // per state
  // Per state in the region and not in the target: a choice of a memoryless strategy
  // that wins (positive: reaches the target with positive probability; almost-sure:
  // stays in the region and gets closer to the target with positive probability at
  // every step, hence reaches it with probability 1). kNoChoice elsewhere.
  RegionStrategy strategy;
  // Per choice: for the positive region, the choices of region states with a
  // successor in the region; for the almost-sure region, the choices of region states
  // all of whose successors are in the region (any strategy that plays each of them
  // with positive probability wins almost surely).
  Bitset permissive;
  size_t rounds = 0;  // almost-sure: outer rounds
  // Almost-sure only: the positive region of the same query, a by-product of the first
  // round when no state is losing from the start (no avoided state, every state with
  // an enabled choice); empty (size 0) otherwise.
  Bitset positive;
};

ReachabilityResult PositiveRegion(mdp::GraphView m, const Predecessors& pred,
                                  const ReachabilityQuery& q);
ReachabilityResult AlmostSureRegion(mdp::GraphView m, const Predecessors& pred,
                                    const ReachabilityQuery& q);

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_QUALITATIVE_H_
