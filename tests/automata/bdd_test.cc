// The BDD manager against truth tables: random functions of 6 variables built with
// Ite/And/Or/Not evaluate correctly, and equal functions are the same node.
#include "core/automata/bdd.h"

#include <cstdint>
#include <map>
#include <random>
#include <vector>

#include "gtest/gtest.h"

namespace opportune::automata {
namespace {

constexpr int kVars = 6;
using Table = uint64_t;  // bit m = value on assignment m (2^6 = 64 assignments)

bool Eval(const BddManager& bdd, BddManager::Ref r, int assignment) {
  while (!bdd.IsTerminal(r)) {
    r = ((assignment >> bdd.VarOf(r)) & 1) != 0 ? bdd.High(r) : bdd.Low(r);
  }
  return r == BddManager::kTrue;
}

TEST(Bdd, RandomFunctionsMatchTruthTablesAndAreCanonical) {
  BddManager bdd(kVars, 1 << 20);
  std::mt19937_64 rng(5);
  std::vector<std::pair<BddManager::Ref, Table>> pool;
  pool.emplace_back(BddManager::kFalse, 0);
  pool.emplace_back(BddManager::kTrue, ~Table{0});
  for (int v = 0; v < kVars; ++v) {
    Table t = 0;
    for (int m = 0; m < 64; ++m) t |= Table{(m >> v) & 1u} << m;
    pool.emplace_back(bdd.Var(v), t);
  }
  std::map<Table, BddManager::Ref> canonical;
  for (int i = 0; i < 20000; ++i) {
    auto pick = [&] {
      return pool[std::uniform_int_distribution<size_t>(0, pool.size() - 1)(rng)];
    };
    const auto [f, tf] = pick();
    const auto [g, tg] = pick();
    const auto [h, th] = pick();
    BddManager::Ref r;
    Table t;
    switch (i % 4) {
      case 0:
        r = bdd.Ite(f, g, h);
        t = (tf & tg) | (~tf & th);
        break;
      case 1:
        r = bdd.And(f, g);
        t = tf & tg;
        break;
      case 2:
        r = bdd.Or(f, g);
        t = tf | tg;
        break;
      default:
        r = bdd.Not(f);
        t = ~tf;
        break;
    }
    for (int m = 0; m < 64; ++m) ASSERT_EQ(Eval(bdd, r, m), ((t >> m) & 1) != 0);
    auto [it, inserted] = canonical.emplace(t, r);
    ASSERT_EQ(it->second, r) << "two nodes for one function";
    if (pool.size() < 400) pool.emplace_back(r, t);
  }
  EXPECT_FALSE(bdd.exhausted());
}

// ISOP: the cubes' disjunction is the function, and no cube can be dropped.
TEST(Bdd, IrredundantCoverIsExactAndIrredundant) {
  BddManager bdd(kVars, 1 << 20);
  std::mt19937_64 rng(8);
  for (int i = 0; i < 3000; ++i) {
    const Table t = rng() & rng();  // sparser functions have more interesting covers
    BddManager::Ref f = BddManager::kFalse;
    for (int m = 0; m < 64; ++m) {
      if (((t >> m) & 1) == 0) continue;
      f = bdd.Or(f, bdd.CubeBdd(Cube{(Label{1} << kVars) - 1, static_cast<Label>(m)}));
    }
    const std::vector<Cube> cover = bdd.IrredundantCover(f);
    auto covered = [&](int m, size_t skip) {
      for (size_t k = 0; k < cover.size(); ++k) {
        if (k != skip && cover[k].Matches(static_cast<Label>(m))) return true;
      }
      return false;
    };
    for (int m = 0; m < 64; ++m) {
      ASSERT_EQ(covered(m, cover.size()), ((t >> m) & 1) != 0) << "function " << t;
    }
    for (size_t k = 0; k < cover.size(); ++k) {
      bool needed = false;
      for (int m = 0; m < 64 && !needed; ++m)
        needed = ((t >> m) & 1) != 0 && !covered(m, k);
      ASSERT_TRUE(needed) << "cube " << k << " of the cover of " << t << " is redundant";
    }
  }
}

TEST(Bdd, NodeLimitIsReportedNotExceeded) {
  BddManager bdd(20, 64);
  BddManager::Ref r = BddManager::kFalse;
  for (int v = 0; v < 20; ++v) r = bdd.Or(r, bdd.And(bdd.Var(v), bdd.Var((v + 7) % 20)));
  EXPECT_TRUE(bdd.exhausted());
  EXPECT_LE(bdd.node_count(), 64u);
}

}  // namespace
}  // namespace opportune::automata
