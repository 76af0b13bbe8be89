// A small reduced ordered BDD package, one manager per translation.
//
// Why not BuDDy: BuDDy keeps one global, unlocked manager, so every translation in the
// service would have to queue behind one lock. A manager per translation has no shared
// state, so automata are built in parallel, and it is freed as a whole when the
// translation ends (no garbage collection needed).
//
// Variables are numbered from 0 (the top of the order). No complement edges.
// Node growth is bounded: past `max_nodes` the manager stops creating nodes, marks
// itself exhausted and returns kFalse; callers check exhausted() after each step. The
// same happens once `should_stop` (polled every 65,536 new nodes, so a single huge
// operation stops too) answers true; stopped() then tells the two apart.
#ifndef OPPORTUNE_CORE_AUTOMATA_BDD_H_
#define OPPORTUNE_CORE_AUTOMATA_BDD_H_

#include <cstddef>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include "core/automata/label.h"

namespace opportune::automata {

class BddManager {
 public:
  using Ref = uint32_t;
  static constexpr Ref kFalse = 0;
  static constexpr Ref kTrue = 1;

  BddManager(int num_vars, size_t max_nodes);

  Ref Var(int var);
  Ref Ite(Ref f, Ref g, Ref h);
  Ref And(Ref a, Ref b) { return Ite(a, b, kFalse); }
  Ref Or(Ref a, Ref b) { return Ite(a, kTrue, b); }
  Ref Not(Ref a) { return Ite(a, kFalse, kTrue); }

  // An irredundant sum-of-products cover of f (Minato-Morreale ISOP): cubes whose
  // disjunction is f and none of which can be dropped or shortened by one literal.
  // Variables must be below 64 (they become Label bits).
  std::vector<Cube> IrredundantCover(Ref f);

  // The conjunction of a cube's literals.
  Ref CubeBdd(const Cube& cube);

  // Terminals report num_vars() as their variable, below every real variable.
  int VarOf(Ref r) const { return nodes_[r].var; }
  Ref Low(Ref r) const { return nodes_[r].low; }
  Ref High(Ref r) const { return nodes_[r].high; }
  static bool IsTerminal(Ref r) { return r <= kTrue; }

  int num_vars() const { return num_vars_; }
  size_t node_count() const { return nodes_.size(); }
  bool exhausted() const { return exhausted_; }
  bool stopped() const { return stopped_; }
  void set_should_stop(std::function<bool()> should_stop) {
    should_stop_ = std::move(should_stop);
  }

 private:
  struct Node {
    int32_t var;
    Ref low;
    Ref high;
  };
  struct CacheEntry {
    Ref f = 0, g = 0, h = 0, result = 0;
    bool valid = false;
  };

  Ref MakeNode(int var, Ref low, Ref high);
  Ref Isop(Ref lower, Ref upper, std::vector<Cube>& cubes);
  void GrowUniqueTable();
  static size_t Hash(uint64_t a, uint64_t b, uint64_t c);

  int num_vars_;
  size_t max_nodes_;
  bool exhausted_ = false;
  bool stopped_ = false;
  std::function<bool()> should_stop_;
  std::vector<Node> nodes_;
  std::vector<Ref> unique_;  // open addressing, 0 = empty slot (node 0 is a terminal)
  std::vector<CacheEntry> cache_;  // lossy, direct-mapped ITE cache
};

}  // namespace opportune::automata

#endif  // OPPORTUNE_CORE_AUTOMATA_BDD_H_
