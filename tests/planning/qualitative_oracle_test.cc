// Qualitative reachability against an independent numeric oracle: thousands of random
// small MDPs where the positive and almost-sure regions equal Pmax > 0 and Pmax = 1 as
// computed by value iteration to convergence, and the returned strategies are checked
// on the Markov chain they induce by graph analysis alone. Half the instances have exit
// transitions (the improvement MDP's jumps to its top copy), which the oracle models
// as transitions to a virtual target state.
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/mdp/mdp.h"
#include "core/planning/qualitative.h"
#include "gtest/gtest.h"

namespace opportune::planning {
namespace {

using mdp::Mdp;

struct Instance {
  Mdp m;
  Bitset target, avoid, enabled;
  bool use_avoid, use_enabled;
  // Exit transitions (the improvement MDP's jumps to its top copy).
  HugeVector<uint32_t> class_of;
  std::vector<uint8_t> table;
  Bitset into;
  ExitRelation exits;
  bool use_exits = false;
  bool Exit(StateIndex u, StateIndex v) const { return use_exits && exits.Exits(u, v); }
};

Instance RandomInstance(std::mt19937_64& rng) {
  auto pick = [&](int lo, int hi) {
    return std::uniform_int_distribution<int>(lo, hi)(rng);
  };
  const int n = pick(2, 40);
  mdp::MdpBuilder b({});
  for (int s = 0; s < n; ++s) {
    b.AddState(0);
    const int choices = pick(1, 3);
    for (int c = 0; c < choices; ++c) {
      b.AddChoice(absl::StrCat("a", c));
      const int succ = pick(1, 3);
      std::vector<int> targets;
      std::vector<double> weights;
      for (int k = 0; k < succ; ++k) {
        // Mostly local successors, so that chains and traps occur.
        const int t =
            pick(0, 3) == 0 ? pick(0, n - 1) : std::clamp(s + pick(-3, 3), 0, n - 1);
        if (std::find(targets.begin(), targets.end(), t) != targets.end()) continue;
        targets.push_back(t);
        weights.push_back(pick(1, 4));
      }
      double total = 0;
      for (double w : weights) total += w;
      for (size_t k = 0; k < targets.size(); ++k)
        b.AddTransition(targets[k], weights[k] / total);
    }
  }
  b.AddInitialState(0);
  Instance inst{*std::move(b).Build(),
                Bitset(n),
                Bitset(n),
                Bitset(0),
                false,
                false,
                {},
                {},
                Bitset(n),
                {},
                false};
  inst.use_exits = pick(0, 1) == 0;
  for (int s = 0; s < n; ++s) inst.class_of.push_back(pick(0, 2));
  for (int k = 0; k < 9; ++k) inst.table.push_back(pick(0, 5) == 0 ? 1 : 0);
  for (int s = 0; s < n; ++s) {
    if (pick(0, 3) != 0) inst.into.Set(s);
  }
  for (int s = 0; s < n; ++s) {
    if (pick(0, 9) == 0) inst.target.Set(s);
    if (pick(0, 9) == 0) inst.avoid.Set(s);
  }
  inst.use_avoid = pick(0, 1) == 0;
  inst.use_enabled = pick(0, 2) == 0;
  inst.exits = ExitRelation{&inst.class_of, &inst.table, 3,
                            pick(0, 1) == 0 ? &inst.into : nullptr};
  inst.enabled = Bitset(inst.m.num_choices(), true);
  if (inst.use_enabled) {
    for (ChoiceIndex c = 0; c < inst.m.num_choices(); ++c) {
      if (pick(0, 4) == 0) inst.enabled.Reset(c);
    }
  }
  return inst;
}

// Pmax(!avoid U target) by Gauss-Seidel value iteration from below, to convergence.
std::vector<double> ValueIteration(const Instance& in) {
  const Mdp& m = in.m;
  std::vector<double> x(m.num_states(), 0);
  for (StateIndex s = 0; s < m.num_states(); ++s) x[s] = in.target.Test(s) ? 1 : 0;
  for (int sweep = 0; sweep < 1000000; ++sweep) {
    double change = 0;
    for (StateIndex s = 0; s < m.num_states(); ++s) {
      if (in.target.Test(s) || (in.use_avoid && in.avoid.Test(s))) continue;
      double best = 0;
      for (ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
        if (in.use_enabled && !in.enabled.Test(c)) continue;
        double v = 0;
        for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
          v += m.probability(t) * (in.Exit(s, m.successor(t)) ? 1.0 : x[m.successor(t)]);
        }
        best = std::max(best, v);
      }
      change = std::max(change, best - x[s]);
      x[s] = best;
    }
    if (change < 1e-15 && sweep > static_cast<int>(m.num_states())) break;
  }
  return x;
}

ReachabilityQuery Query(const Instance& in) {
  return {&in.target, in.use_avoid ? &in.avoid : nullptr,
          in.use_enabled ? &in.enabled : nullptr, in.use_exits ? &in.exits : nullptr};
}

// In the chain induced by `strategy` on the region (targets absorbing): every region
// state reaches a target, and (almost-sure) no region state can leave the region.
void CheckStrategy(const Instance& in, const ReachabilityResult& r, bool almost_sure) {
  const Mdp& m = in.m;
  const size_t n = m.num_states();
  // Edges of the induced chain; exit transitions lead to a virtual target state n.
  std::vector<std::vector<StateIndex>> succ(n + 1);
  for (StateIndex s = 0; s < n; ++s) {
    if (!r.region.Test(s) || in.target.Test(s)) continue;
    const ChoiceIndex c = r.strategy[s];
    ASSERT_NE(c, kNoChoice) << "region state " << s << " without a strategy choice";
    ASSERT_EQ(m.state_of_choice(c), s);
    ASSERT_TRUE(!in.use_enabled || in.enabled.Test(c)) << "disabled choice played";
    ASSERT_TRUE(r.permissive.Test(c)) << "strategy choice not in the permissive set";
    for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
      if (in.Exit(s, m.successor(t))) {
        succ[s].push_back(StateIndex(n));
        continue;
      }
      succ[s].push_back(m.successor(t));
      if (almost_sure) {
        ASSERT_TRUE(r.region.Test(m.successor(t)))
            << "almost-sure strategy leaves the region";
      }
    }
  }
  // Permissive sets: region choices only; almost-sure ones never leave the region.
  for (ChoiceIndex c = 0; c < m.num_choices(); ++c) {
    if (!r.permissive.Test(c)) continue;
    const StateIndex s = m.state_of_choice(c);
    ASSERT_TRUE(r.region.Test(s) && !in.target.Test(s));
    ASSERT_TRUE(!in.use_enabled || in.enabled.Test(c));
    bool progress = false;
    for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
      const bool exit = in.Exit(s, m.successor(t));
      progress = progress || exit || r.region.Test(m.successor(t));
      if (almost_sure && !exit) {
        ASSERT_TRUE(r.region.Test(m.successor(t)));
      }
    }
    ASSERT_TRUE(progress);
  }
  // Backward reachability of the target in the chain, through non-avoided states.
  std::vector<bool> reaches(n + 1, false);
  reaches[n] = true;
  for (bool changed = true; changed;) {
    changed = false;
    for (StateIndex s = 0; s < n; ++s) {
      if (reaches[s]) continue;
      bool now = in.target.Test(s);
      for (StateIndex t : succ[s]) now = now || reaches[t];
      if (now && (in.target.Test(s) || !(in.use_avoid && in.avoid.Test(s)))) {
        reaches[s] = true;
        changed = true;
      }
    }
  }
  for (StateIndex s = 0; s < n; ++s) {
    if (r.region.Test(s)) {
      ASSERT_TRUE(reaches[s]) << "state " << s << " cannot reach the target";
    }
  }
  if (almost_sure) {
    // Every state reachable (in the chain) from a region state stays in the region and
    // reaches the target: that is winning with probability 1 in a finite chain.
    for (StateIndex s = 0; s < n; ++s) {
      if (!r.region.Test(s)) continue;
      std::vector<StateIndex> stack{s};
      std::vector<bool> seen(n + 1, false);
      while (!stack.empty()) {
        const StateIndex x = stack.back();
        stack.pop_back();
        if (seen[x]) continue;
        seen[x] = true;
        if (x == n) continue;  // took an exit
        ASSERT_TRUE(r.region.Test(x) && reaches[x]);
        for (StateIndex t : succ[x]) stack.push_back(t);
      }
    }
  }
}

TEST(QualitativeOracle, RegionsMatchValueIterationAndStrategiesWin) {
  std::mt19937_64 rng(404);
  constexpr int kInstances = 4000;
  size_t positive_states = 0, sure_states = 0, all_states = 0, by_product = 0;
  for (int i = 0; i < kInstances; ++i) {
    const Instance in = RandomInstance(rng);
    const Predecessors pred(in.m);
    const ReachabilityResult pos = PositiveRegion(in.m, pred, Query(in));
    const ReachabilityResult as = AlmostSureRegion(in.m, pred, Query(in));
    const std::vector<double> x = ValueIteration(in);
    for (StateIndex s = 0; s < in.m.num_states(); ++s) {
      ASSERT_EQ(pos.region.Test(s), x[s] > 0)
          << "instance " << i << " state " << s << " Pmax " << x[s];
      ASSERT_EQ(as.region.Test(s), x[s] > 1 - 1e-9)
          << "instance " << i << " state " << s << " Pmax " << x[s];
    }
    if (as.positive.size() != 0) {
      ASSERT_EQ(as.positive, pos.region) << "instance " << i;
      ++by_product;
    }
    CheckStrategy(in, pos, false);
    CheckStrategy(in, as, true);
    if (HasFatalFailure()) return;
    positive_states += pos.region.Count();
    sure_states += as.region.Count();
    all_states += in.m.num_states();
  }
  // Non-trivial: all three kinds of states (sure, positive only, zero) occur often.
  EXPECT_GT(sure_states, all_states / 10);
  EXPECT_GT(positive_states - sure_states, all_states / 10);
  EXPECT_GT(all_states - positive_states, all_states / 10);
  EXPECT_GT(by_product, size_t{kInstances} / 4);
}

}  // namespace
}  // namespace opportune::planning
