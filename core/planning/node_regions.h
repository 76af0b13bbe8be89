// Winning regions per preference node on a product with a preference automaton, and
// what follows from them (paper, Sect. "Planning"; notes, sections 3-6):
// - ASWin(W) and the positive region of every node W, with almost-sure strategies;
// - Z_v = { W | v in ASWin(W) } for every product state v, and MP(Z_v) (the nodes of
//   Z_v that no node of Z_v beats: notes, section 1, applied to nodes);
// - the improvement relation: v2 improves on v1 iff some W1 in MP(Z_v1) and W2 in
//   MP(Z_v2) have W2 strictly better than W1 (Def. "Improvement").
//
// Nodes are local to the product: the preference nodes of its automaton states,
// numbered in increasing order of the automaton's node ids, read after the product is
// explored (the automaton numbers nodes as it discovers them). States with the same
// Z_v share a class; the improvement relation is a table over classes, so each
// product transition costs two array reads to classify. One predecessor structure
// serves every node's computation.
#ifndef OPPORTUNE_CORE_PLANNING_NODE_REGIONS_H_
#define OPPORTUNE_CORE_PLANNING_NODE_REGIONS_H_

#include <cstdint>
#include <functional>
#include <vector>

#include "absl/status/statusor.h"
#include "core/planning/product.h"
#include "core/planning/qualitative.h"
#include "core/preferences/preference_automaton.h"
#include "core/util/bitset.h"

namespace opportune::planning {

inline constexpr int kNoLocalNode = -1;

// A set of local nodes, as bits.
using NodeSet = std::vector<uint64_t>;

struct NodeRegions {
  std::vector<int> nodes;         // local node -> automaton node id
  HugeVector<int> node_of_state;  // per product state: local node or kNoLocalNode
  // better[i * k + j] != 0: local node i is strictly better than local node j.
  std::vector<uint8_t> better;
  std::vector<ReachabilityResult> almost_sure;  // per local node: ASWin, strategy
  std::vector<Bitset> positive;                 // per local node

  // Classes of states with equal Z_v; class_z[c] is Z, class_mp[c] is MP(Z).
  HugeVector<uint32_t> class_of_state;
  std::vector<NodeSet> class_z;
  std::vector<NodeSet> class_mp;
  // improves[c1 * classes + c2] != 0: a state of class c2 is an improvement over a
  // state of class c1.
  std::vector<uint8_t> improves;

  int num_nodes() const { return static_cast<int>(nodes.size()); }
  uint32_t num_classes() const { return static_cast<uint32_t>(class_z.size()); }
  bool Better(int i, int j) const { return better[size_t(i) * nodes.size() + j] != 0; }
  // v2 is an improvement over v1.
  bool Improves(StateIndex v1, StateIndex v2) const {
    return improves[size_t{class_of_state[v1]} * num_classes() + class_of_state[v2]] != 0;
  }
  static bool Contains(const NodeSet& set, int node) {
    return ((set[size_t(node) / 64] >> (node % 64)) & 1) != 0;
  }
  std::vector<int> Members(const NodeSet& set) const;
  // The improvement relation as exit transitions for the reachability algorithms.
  ExitRelation Exits() const {
    return ExitRelation{&class_of_state, &improves, num_classes(), nullptr};
  }
};

struct NodeRegionOptions {
  // Polled before each node, by one thread at a time; true cancels with CANCELLED.
  std::function<bool()> should_stop;
  // Nodes are solved this many at a time (0: one per core). The answer does not
  // depend on it.
  int threads = 1;
};

// The product's local nodes (NodeRegions::nodes): the preference nodes of its
// automaton states, as automaton node ids in increasing order.
std::vector<int> LocalNodes(const Product& product,
                            const preferences::PreferenceAutomaton& automaton);

absl::StatusOr<NodeRegions> ComputeNodeRegions(
    const Product& product, const preferences::PreferenceAutomaton& automaton,
    const Predecessors& pred, const NodeRegionOptions& options = {});

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_NODE_REGIONS_H_
