#include "core/planning/node_regions.h"

#include <algorithm>
#include <bit>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/hash/hash.h"
#include "absl/synchronization/mutex.h"
#include "absl/types/span.h"
#include "core/util/parallel_for.h"

namespace opportune::planning {

std::vector<int> NodeRegions::Members(const NodeSet& set) const {
  std::vector<int> out;
  for (int n = 0; n < num_nodes(); ++n) {
    if (Contains(set, n)) out.push_back(n);
  }
  return out;
}

std::vector<int> LocalNodes(const Product& product,
                            const preferences::PreferenceAutomaton& automaton) {
  // One automaton state per block (blocks are never empty): its node is looked up once.
  std::vector<int> nodes;
  for (const Product::AutomatonBlock& block : product.blocks) {
    const int node = automaton.NodeOf(block.automaton_state);
    if (node != preferences::kNoNode) nodes.push_back(node);
  }
  std::sort(nodes.begin(), nodes.end());
  nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
  return nodes;
}

absl::StatusOr<NodeRegions> ComputeNodeRegions(
    const Product& product, const preferences::PreferenceAutomaton& automaton,
    const Predecessors& pred, const NodeRegionOptions& options) {
  const mdp::GraphView m = product.graph();
  const size_t n = m.num_states();
  NodeRegions r;
  r.nodes = LocalNodes(product, automaton);
  const int k = r.num_nodes();
  r.node_of_state.resize(n);
  for (size_t b = 0; b < product.blocks.size(); ++b) {
    const int node = automaton.NodeOf(product.blocks[b].automaton_state);
    const int local =
        node == preferences::kNoNode
            ? kNoLocalNode
            : static_cast<int>(std::lower_bound(r.nodes.begin(), r.nodes.end(), node) -
                               r.nodes.begin());
    const StateIndex last = b + 1 < product.blocks.size() ? product.blocks[b + 1].first
                                                          : static_cast<StateIndex>(n);
    for (StateIndex v = product.blocks[b].first; v < last; ++v) {
      r.node_of_state[v] = local;
    }
  }
  r.better.assign(size_t(k) * k, 0);
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j < k; ++j) {
      r.better[size_t(i) * k + j] = automaton.Better(r.nodes[i], r.nodes[j]) ? 1 : 0;
    }
  }

  // ASWin and the positive region of every node; Z_v as bits per state.
  const size_t words = std::max<size_t>(1, (size_t(k) + 63) / 64);
  HugeVector<uint64_t> z(n * words, 0);
  std::vector<Bitset> targets(static_cast<size_t>(k), Bitset{n});
  for (StateIndex v = 0; v < n; ++v) {
    if (r.node_of_state[v] != kNoLocalNode) targets[r.node_of_state[v]].Set(v);
  }
  // The nodes are independent: each reads the product and writes its own result.
  r.almost_sure.resize(size_t(k));
  r.positive.resize(size_t(k));
  absl::Mutex stop_mutex;  // should_stop need not be thread-safe
  bool cancelled = false;
  ParallelFor(size_t(k), ResolveThreads(options.threads), [&](size_t w) {
    {
      absl::MutexLock lock(&stop_mutex);
      if (cancelled || (options.should_stop && options.should_stop())) {
        cancelled = true;
        return;
      }
    }
    // A node's target is whole blocks (a node is a set of automaton states).
    const ReachabilityQuery q{&targets[w], nullptr, nullptr, nullptr,
                              &product.own_block_predecessors};
    r.almost_sure[w] = AlmostSureRegion(m, pred, q);
    Bitset& positive = r.almost_sure[w].positive;  // usually computed on the way
    r.positive[w] =
        positive.size() == n ? std::move(positive) : PositiveRegion(m, pred, q).region;
  });
  if (cancelled) {
    return absl::CancelledError("cancelled while computing the winning regions");
  }
  for (int w = 0; w < k; ++w) {
    r.almost_sure[size_t(w)].region.ForEach(
        [&](size_t v) { z[v * words + size_t(w) / 64] |= uint64_t{1} << (w % 64); });
  }

  // Classes of equal Z_v, their MP sets and the improvement table.
  // Up to 64 nodes (the usual case) a state's Z is one word, a cheaper key.
  r.class_of_state.resize(n);
  // Neighbouring states mostly share their Z (a gridworld cell's battery levels),
  // which saves most of the lookups.
  if (words == 1) {
    absl::flat_hash_map<uint64_t, uint32_t> class_index;
    for (StateIndex v = 0; v < n; ++v) {
      if (v > 0 && z[v] == z[v - 1]) {
        r.class_of_state[v] = r.class_of_state[v - 1];
        continue;
      }
      auto [it, inserted] = class_index.try_emplace(z[v], r.num_classes());
      if (inserted) r.class_z.push_back(NodeSet{z[v]});
      r.class_of_state[v] = it->second;
    }
  } else {
    absl::flat_hash_map<absl::Span<const uint64_t>, uint32_t> class_index;
    for (StateIndex v = 0; v < n; ++v) {
      if (v > 0 && std::equal(&z[v * words], &z[(v + 1) * words], &z[(v - 1) * words])) {
        r.class_of_state[v] = r.class_of_state[v - 1];
        continue;
      }
      const absl::Span<const uint64_t> key(&z[v * words], words);
      auto [it, inserted] = class_index.try_emplace(key, r.num_classes());
      if (inserted) r.class_z.emplace_back(key.begin(), key.end());
      r.class_of_state[v] = it->second;
    }
  }
  for (const NodeSet& zs : r.class_z) {
    NodeSet mp(words, 0);
    for (int w = 0; w < k; ++w) {
      if (!NodeRegions::Contains(zs, w)) continue;
      bool beaten = false;
      for (int other = 0; other < k && !beaten; ++other) {
        beaten = NodeRegions::Contains(zs, other) && r.Better(other, w);
      }
      if (!beaten) mp[size_t(w) / 64] |= uint64_t{1} << (w % 64);
    }
    r.class_mp.push_back(std::move(mp));
  }
  const uint32_t c = r.num_classes();
  r.improves.assign(size_t(c) * c, 0);
  for (uint32_t c1 = 0; c1 < c; ++c1) {
    const std::vector<int> mp1 = r.Members(r.class_mp[c1]);
    for (uint32_t c2 = 0; c2 < c; ++c2) {
      bool improves = false;
      for (int w2 : r.Members(r.class_mp[c2])) {
        for (int w1 : mp1) improves = improves || r.Better(w2, w1);
      }
      r.improves[size_t(c1) * c + c2] = improves ? 1 : 0;
    }
  }
  return r;
}

}  // namespace opportune::planning
