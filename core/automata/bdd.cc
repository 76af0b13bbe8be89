#include "core/automata/bdd.h"

#include <algorithm>

namespace opportune::automata {

BddManager::BddManager(int num_vars, size_t max_nodes)
    : num_vars_(num_vars), max_nodes_(max_nodes) {
  nodes_.push_back({num_vars, kFalse, kFalse});
  nodes_.push_back({num_vars, kTrue, kTrue});
  unique_.assign(1 << 12, 0);
  cache_.resize(1 << 12);  // grows with the unique table; small translations stay small
}

size_t BddManager::Hash(uint64_t a, uint64_t b, uint64_t c) {
  uint64_t h = a * 0x9E3779B97F4A7C15ULL;
  h ^= (b + 0x632BE59BD9B4E019ULL + (h << 6) + (h >> 2)) * 0xC2B2AE3D27D4EB4FULL;
  h ^= (c + 0x165667B19E3779F9ULL + (h << 6) + (h >> 2)) * 0x85EBCA77C2B2AE63ULL;
  return static_cast<size_t>(h ^ (h >> 29));
}

void BddManager::GrowUniqueTable() {
  std::vector<Ref> bigger(unique_.size() * 2, 0);
  const size_t mask = bigger.size() - 1;
  for (Ref r = 2; r < nodes_.size(); ++r) {
    const Node& n = nodes_[r];
    size_t i = Hash(n.var, n.low, n.high) & mask;
    while (bigger[i] != 0) i = (i + 1) & mask;
    bigger[i] = r;
  }
  unique_.swap(bigger);
  // Keep the operation cache proportional to the graph.
  if (cache_.size() < unique_.size()) cache_.assign(unique_.size(), CacheEntry{});
}

BddManager::Ref BddManager::MakeNode(int var, Ref low, Ref high) {
  if (low == high) return low;
  const size_t mask = unique_.size() - 1;
  size_t i = Hash(var, low, high) & mask;
  while (unique_[i] != 0) {
    const Node& n = nodes_[unique_[i]];
    if (n.var == var && n.low == low && n.high == high) return unique_[i];
    i = (i + 1) & mask;
  }
  if (exhausted_) return kFalse;  // stopped or full: no more nodes, no more polls
  if (nodes_.size() >= max_nodes_ ||
      ((nodes_.size() & 0xFFFF) == 0 && should_stop_ && should_stop_())) {
    stopped_ = nodes_.size() < max_nodes_;
    exhausted_ = true;
    return kFalse;
  }
  const Ref r = static_cast<Ref>(nodes_.size());
  nodes_.push_back({var, low, high});
  unique_[i] = r;
  if (2 * nodes_.size() > unique_.size()) GrowUniqueTable();
  return r;
}

BddManager::Ref BddManager::Var(int var) { return MakeNode(var, kFalse, kTrue); }

BddManager::Ref BddManager::Ite(Ref f, Ref g, Ref h) {
  if (f == kTrue) return g;
  if (f == kFalse) return h;
  if (g == h) return g;
  if (g == kTrue && h == kFalse) return f;
  if (exhausted_) return kFalse;
  CacheEntry& slot = cache_[Hash(f, g, h) & (cache_.size() - 1)];
  if (slot.valid && slot.f == f && slot.g == g && slot.h == h) return slot.result;
  const int v = std::min({VarOf(f), VarOf(g), VarOf(h)});
  auto low = [&](Ref r) { return VarOf(r) == v ? Low(r) : r; };
  auto high = [&](Ref r) { return VarOf(r) == v ? High(r) : r; };
  const Ref lo = Ite(low(f), low(g), low(h));
  const Ref hi = Ite(high(f), high(g), high(h));
  const Ref result = MakeNode(v, lo, hi);
  // The recursion may have resized the cache; index it afresh.
  CacheEntry& entry = cache_[Hash(f, g, h) & (cache_.size() - 1)];
  entry = {f, g, h, result, true};
  return result;
}

BddManager::Ref BddManager::CubeBdd(const Cube& cube) {
  Ref r = kTrue;
  for (int v = std::min(num_vars_, 64); v-- > 0;) {
    const Label bit = Label{1} << v;
    if ((cube.care & bit) == 0) continue;
    r = (cube.value & bit) != 0 ? MakeNode(v, kFalse, r) : MakeNode(v, r, kFalse);
  }
  return r;
}

std::vector<Cube> BddManager::IrredundantCover(Ref f) {
  std::vector<Cube> cubes;
  Isop(f, f, cubes);
  return cubes;
}

// Minato-Morreale: a cover c with lower <= c <= upper, appended as cubes. Recursion
// depth is bounded by the number of variables.
BddManager::Ref BddManager::Isop(Ref lower, Ref upper, std::vector<Cube>& cubes) {
  // Once the manager is exhausted its operations answer kFalse, which can break the
  // invariant lower <= upper that bounds the recursion (a fuzzer found it recursing
  // forever); the caller reports the exhaustion.
  if (lower == kFalse || exhausted_) return kFalse;
  if (upper == kTrue) {
    cubes.push_back(Cube{});
    return kTrue;
  }
  const int v = std::min(VarOf(lower), VarOf(upper));
  auto low = [&](Ref r) { return VarOf(r) == v ? Low(r) : r; };
  auto high = [&](Ref r) { return VarOf(r) == v ? High(r) : r; };
  const Ref l0 = low(lower);
  const Ref l1 = high(lower);
  const Ref u0 = low(upper);
  const Ref u1 = high(upper);
  const Label bit = Label{1} << v;
  // Cubes that need !v, then those that need v, then those free of v.
  const size_t first0 = cubes.size();
  const Ref c0 = Isop(And(l0, Not(u1)), u0, cubes);
  for (size_t i = first0; i < cubes.size(); ++i) cubes[i].care |= bit;
  const size_t first1 = cubes.size();
  const Ref c1 = Isop(And(l1, Not(u0)), u1, cubes);
  for (size_t i = first1; i < cubes.size(); ++i) {
    cubes[i].care |= bit;
    cubes[i].value |= bit;
  }
  const Ref rest = Or(And(l0, Not(c0)), And(l1, Not(c1)));
  const Ref cd = Isop(rest, And(u0, u1), cubes);
  return Or(Or(And(Not(Var(v)), c0), And(Var(v), c1)), cd);
}

}  // namespace opportune::automata
