#include "core/automata/minimize.h"

#include <algorithm>
#include <functional>
#include <memory>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/util/bounded_text.h"

namespace opportune::automata {
namespace {

using Ref = BddManager::Ref;

// Canonical multi-terminal BDDs over the propositions, leaves = class ids. Ids below
// num_leaves are leaves; node ids start at num_leaves. Rebuilt every round.
class ClassFunctionTable {
 public:
  struct Node {
    int var;
    uint32_t low;
    uint32_t high;
  };

  void Reset(uint32_t num_leaves) {
    num_leaves_ = num_leaves;
    nodes_.clear();
    unique_.clear();
  }
  uint32_t Make(int var, uint32_t low, uint32_t high) {
    if (low == high) return low;
    auto [it, inserted] = unique_.try_emplace(
        Key{var, low, high}, num_leaves_ + static_cast<uint32_t>(nodes_.size()));
    if (inserted) nodes_.push_back({var, low, high});
    return it->second;
  }
  bool IsLeaf(uint32_t id) const { return id < num_leaves_; }
  size_t num_nodes() const { return nodes_.size(); }
  const Node& node(uint32_t id) const { return nodes_[id - num_leaves_]; }

 private:
  struct Key {
    int var;
    uint32_t low;
    uint32_t high;
    bool operator==(const Key&) const = default;
    template <typename H>
    friend H AbslHashValue(H h, const Key& k) {
      return H::combine(std::move(h), k.var, k.low, k.high);
    }
  };
  uint32_t num_leaves_ = 0;
  std::vector<Node> nodes_;
  absl::flat_hash_map<Key, uint32_t> unique_;
};

class Refiner {
 public:
  explicit Refiner(const ResidualAutomaton& r) : r_(r) {}

  // Returns the class of every state; table() then holds each state's successor
  // function (canon()[q]) over those classes.
  // False when `should_stop` answered true (polled once per round and every 4096
  // states within one).
  bool Run(const std::function<bool()>& should_stop) {
    const size_t n = r_.step.size();
    class_.resize(n);
    canon_.resize(n);
    bool has_accepting = false;
    bool has_rejecting = false;
    for (size_t q = 0; q < n; ++q) {
      (r_.accepting[q] ? has_accepting : has_rejecting) = true;
    }
    uint32_t num_classes = has_accepting && has_rejecting ? 2 : 1;
    for (size_t q = 0; q < n; ++q)
      class_[q] = num_classes == 2 && r_.accepting[q] ? 1 : 0;
    memo_value_.assign(r_.bdd->node_count(), 0);
    memo_round_.assign(r_.bdd->node_count(), 0);
    absl::flat_hash_map<std::pair<uint32_t, uint32_t>, uint32_t> signatures;
    std::vector<uint32_t> next(n);
    for (uint32_t round = 1;; ++round) {
      round_ = round;
      table_.Reset(num_classes);
      signatures.clear();
      for (size_t q = 0; q < n; ++q) {
        if ((q & 0xFFF) == 0 && should_stop && should_stop()) return false;
        canon_[q] = Canon(r_.step[q]);
        next[q] = signatures
                      .try_emplace(std::make_pair(class_[q], canon_[q]),
                                   static_cast<uint32_t>(signatures.size()))
                      .first->second;
      }
      // Refinement only splits classes; an equal count means the partition is stable,
      // and canon_ is expressed over the current class ids.
      if (signatures.size() == num_classes) break;
      num_classes = static_cast<uint32_t>(signatures.size());
      class_.swap(next);
    }
    num_classes_ = num_classes;
    return true;
  }

  const std::vector<uint32_t>& classes() const { return class_; }
  const std::vector<uint32_t>& canon() const { return canon_; }
  const ClassFunctionTable& table() const { return table_; }
  uint32_t num_classes() const { return num_classes_; }
  size_t rounds() const { return round_; }

 private:
  // The step BDD with frontier nodes replaced by their classes, reduced.
  uint32_t Canon(Ref node) {
    if (r_.IsFrontier(node)) return class_[r_.StateOf(node)];
    if (memo_round_[node] == round_) return memo_value_[node];
    const uint32_t low = Canon(r_.bdd->Low(node));
    const uint32_t high = Canon(r_.bdd->High(node));
    const uint32_t id = table_.Make(r_.bdd->VarOf(node), low, high);
    memo_round_[node] = round_;
    memo_value_[node] = id;
    return id;
  }

  const ResidualAutomaton& r_;
  std::vector<uint32_t> class_;
  std::vector<uint32_t> canon_;
  std::vector<uint32_t> memo_value_;
  std::vector<uint32_t> memo_round_;
  uint32_t round_ = 0;
  uint32_t num_classes_ = 0;
  ClassFunctionTable table_;
};

}  // namespace

absl::StatusOr<Dfa> MinimizeResiduals(const ResidualAutomaton& residuals,
                                      std::string formula,
                                      std::vector<std::string> propositions,
                                      const TranslateOptions& options, size_t* rounds) {
  Refiner refiner(residuals);
  if (!refiner.Run(options.should_stop)) {
    return absl::CancelledError("minimization cancelled");
  }
  if (rounds != nullptr) *rounds = refiner.rounds();
  const std::vector<uint32_t>& cls = refiner.classes();
  const ClassFunctionTable& table = refiner.table();
  const uint32_t num_classes = refiner.num_classes();

  std::vector<StateId> representative(num_classes, kNoState);
  for (StateId q = 0; q < cls.size(); ++q) {
    if (representative[cls[q]] == kNoState) representative[cls[q]] = q;
  }

  // Cubes per target class of one class's successor function, as (target, cube)
  // pairs. When the canonical BDD has few paths (the usual case) its paths are the
  // cubes (disjoint, covering the alphabet). A reduced BDD can have exponentially more
  // paths than nodes, though (((p1 U p2) U p3) ... U p14 has thousands per state), so
  // then each target's guard is built top-down over the nodes and covered by ISOP.
  std::vector<double> path_count(table.num_nodes(), -1);
  auto count_paths = [&](auto& self, uint32_t id) -> double {
    if (table.IsLeaf(id)) return 1;
    double& slot = path_count[id - num_classes];
    if (slot < 0) {
      const ClassFunctionTable::Node& node = table.node(id);
      slot = self(self, node.low) + self(self, node.high);
    }
    return slot;
  };
  std::unique_ptr<BddManager> covers;
  auto fresh_covers = [&] {
    covers = std::make_unique<BddManager>(residuals.num_props, options.max_bdd_nodes);
    covers->set_should_stop(options.should_stop);
  };
  fresh_covers();
  std::vector<std::pair<uint32_t, Cube>> paths;
  auto enumerate = [&](uint32_t root) -> absl::Status {
    paths.clear();
    struct Frame {
      uint32_t id;
      Cube cube;
    };
    std::vector<Frame> stack{{root, Cube{}}};
    while (!stack.empty()) {
      const Frame f = stack.back();
      stack.pop_back();
      if (table.IsLeaf(f.id)) {
        paths.emplace_back(f.id, f.cube);
        continue;
      }
      const ClassFunctionTable::Node& node = table.node(f.id);
      const Label bit = Label{1} << node.var;
      stack.push_back({node.high, Cube{f.cube.care | bit, f.cube.value | bit}});
      stack.push_back({node.low, Cube{f.cube.care | bit, f.cube.value}});
    }
    return absl::OkStatus();
  };
  std::vector<uint32_t> nodes;
  auto cover_guards = [&](uint32_t root) -> absl::Status {
    paths.clear();
    if (covers->node_count() > (size_t{1} << 22)) fresh_covers();  // bound its memory
    nodes.clear();
    absl::flat_hash_map<uint32_t, BddManager::Ref> guard;
    std::vector<uint32_t> stack{root};
    guard[root] = BddManager::kTrue;
    while (!stack.empty()) {  // the internal nodes below root
      const uint32_t id = stack.back();
      stack.pop_back();
      if (table.IsLeaf(id)) continue;
      nodes.push_back(id);
      for (uint32_t child : {table.node(id).low, table.node(id).high}) {
        if (guard.try_emplace(child, BddManager::kFalse).second) stack.push_back(child);
      }
    }
    // Variables increase along every path, so this order visits parents first.
    std::sort(nodes.begin(), nodes.end(), [&](uint32_t a, uint32_t b) {
      return table.node(a).var < table.node(b).var;
    });
    BddManager& bdd = *covers;
    for (uint32_t id : nodes) {
      const ClassFunctionTable::Node& node = table.node(id);
      const BddManager::Ref g = guard[id];
      const BddManager::Ref x = bdd.Var(node.var);
      guard[node.low] = bdd.Or(guard[node.low], bdd.And(g, bdd.Not(x)));
      guard[node.high] = bdd.Or(guard[node.high], bdd.And(g, x));
    }
    for (const auto& [id, g] : guard) {
      if (!table.IsLeaf(id)) continue;
      for (const Cube& c : bdd.IrredundantCover(g)) paths.emplace_back(id, c);
    }
    if (bdd.stopped()) return absl::CancelledError("minimization cancelled");
    if (bdd.exhausted()) {
      return absl::ResourceExhaustedError(
          absl::StrCat("the guards of `", QuoteExcerpt(formula, 200), "` need more than ",
                       options.max_bdd_nodes, " BDD nodes"));
    }
    return absl::OkStatus();
  };
  // Paths are the cheaper cubes while they are about as many as the nodes (a tree-like
  // BDD, as for F p1 & ... & F pn); far more paths than nodes means covering guards.
  std::vector<uint32_t> seen_round(table.num_nodes(), 0);
  uint32_t seen_stamp = 0;
  auto prefers_paths = [&](uint32_t root) {
    if (table.IsLeaf(root)) return true;
    const double paths = count_paths(count_paths, root);
    if (paths <= 64) return true;
    ++seen_stamp;
    double internal = 0;
    std::vector<uint32_t> stack{root};
    while (!stack.empty() && paths > 4 * internal) {
      const uint32_t id = stack.back();
      stack.pop_back();
      if (table.IsLeaf(id) || seen_round[id - num_classes] == seen_stamp) continue;
      seen_round[id - num_classes] = seen_stamp;
      ++internal;
      stack.push_back(table.node(id).low);
      stack.push_back(table.node(id).high);
    }
    return paths <= 4 * internal;
  };
  auto cubes_of = [&](uint32_t root, bool use_paths) -> absl::Status {
    if (count_paths(count_paths, root) > options.max_cubes) {
      return absl::ResourceExhaustedError(
          absl::StrCat("the automaton of `", formula, "` needs more than ",
                       options.max_cubes, " guard cubes in one state"));
    }
    return use_paths ? enumerate(root) : cover_guards(root);
  };

  // Number classes breadth-first from the initial state's class.
  std::vector<StateId> id_of_class(num_classes, kNoState);
  std::vector<uint32_t> order{cls[residuals.initial]};
  id_of_class[order[0]] = 0;
  Dfa::Parts parts;
  parts.formula = std::move(formula);
  parts.propositions = std::move(propositions);
  parts.initial = 0;
  for (size_t i = 0; i < order.size(); ++i) {
    if ((i & 0xFF) == 0 && options.should_stop && options.should_stop()) {
      return absl::CancelledError("minimization cancelled");
    }
    const uint32_t c = order[i];
    const StateId rep = representative[c];
    parts.accepting.push_back(residuals.accepting[rep]);
    const uint32_t root = refiner.canon()[rep];
    // Path cubes still need covering per edge; covered guards are final.
    const bool enumerated = prefers_paths(root);
    if (absl::Status s = cubes_of(root, enumerated); !s.ok()) return s;
    std::vector<std::pair<StateId, Cube>> edges;
    edges.reserve(paths.size());
    for (const auto& [target_class, cube] : paths) {
      if (id_of_class[target_class] == kNoState) {
        id_of_class[target_class] = static_cast<StateId>(order.size());
        order.push_back(target_class);
      }
      edges.emplace_back(id_of_class[target_class], cube);
    }
    std::stable_sort(edges.begin(), edges.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    parts.edge_begin.push_back(static_cast<uint32_t>(parts.edges.size()));
    for (size_t k = 0; k < edges.size();) {
      DfaEdge e{edges[k].first, static_cast<uint32_t>(parts.cubes.size()), 0};
      size_t end = k;
      while (end < edges.size() && edges[end].first == e.target) ++end;
      if (end - k == 1 || !enumerated) {
        for (size_t i = k; i < end; ++i) parts.cubes.push_back(edges[i].second);
      } else {
        // Paths of a BDD split a guard needlessly (`a` becomes five cubes when other
        // propositions are tested first); people read these guards, so give them an
        // irredundant cover.
        BddManager::Ref guard = BddManager::kFalse;
        for (size_t i = k; i < end; ++i) {
          guard = covers->Or(guard, covers->CubeBdd(edges[i].second));
        }
        for (const Cube& c : covers->IrredundantCover(guard)) parts.cubes.push_back(c);
      }
      k = end;
      e.cube_end = static_cast<uint32_t>(parts.cubes.size());
      parts.edges.push_back(e);
    }
  }
  parts.edge_begin.push_back(static_cast<uint32_t>(parts.edges.size()));
  if (covers->stopped()) return absl::CancelledError("minimization cancelled");
  if (covers->exhausted()) {
    return absl::ResourceExhaustedError(
        absl::StrCat("the guards of `", QuoteExcerpt(parts.formula, 200),
                     "` need more than ", options.max_bdd_nodes, " BDD nodes"));
  }
  return Dfa(std::move(parts));
}

}  // namespace opportune::automata
