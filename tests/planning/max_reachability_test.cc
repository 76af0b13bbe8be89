// MaxReachability against exact rational values (tests/support/exact_reachability:
// policy iteration with exact linear solves) on thousands of seeded random MDPs with
// targets, improving transitions (exits), disabled choices, self-loops and end
// components: every interval contains the exact value and is at most epsilon wide,
// the 0s and 1s are the qualitative regions, and the strategy attains the optimum
// within epsilon (its Markov chain solved exactly). Two mutants must fail the same
// checks: a strategy greedy for the values that ignores end components, and value
// iteration stopped when an update changes little.
#include "core/planning/max_reachability.h"

#include <algorithm>
#include <iostream>
#include <random>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/types/span.h"
#include "gtest/gtest.h"
#include "tests/support/exact_reachability.h"

namespace opportune::planning {
namespace {

using testing::ExactMdp;

// A random MDP as the solver reads it (CSR arrays) and as the oracle does.
struct Instance {
  std::vector<mdp::ChoiceIndex> choice_begin{0};
  std::vector<uint32_t> transition_begin{0};
  std::vector<mdp::StateIndex> successor;
  std::vector<mdp::StateIndex> state_of_choice;
  std::vector<double> probability;
  Bitset target, enabled;
  HugeVector<uint32_t> class_of;
  std::vector<uint8_t> table;
  ExitRelation exits;
  size_t n = 0;

  mdp::GraphView graph() const {
    return {n,
            state_of_choice.size(),
            choice_begin.data(),
            transition_begin.data(),
            successor.data(),
            state_of_choice.data()};
  }
};

Instance RandomInstance(std::mt19937_64& rng) {
  Instance in;
  in.n = 2 + rng() % 8;
  const auto n = static_cast<uint32_t>(in.n);
  for (uint32_t s = 0; s < n; ++s) {
    const int choices = 1 + static_cast<int>(rng() % 3);
    for (int c = 0; c < choices; ++c) {
      in.state_of_choice.push_back(s);
      const uint64_t kind = rng() % 8;
      if (kind == 0) {  // stay put for sure: an end component
        in.successor.push_back(s);
        in.probability.push_back(1.0);
      } else {
        // Dyadic probabilities (weights summing to 8), so that doubles are exact; a
        // self-loop of weight up to 7 slows value iteration down.
        const int k = 1 + static_cast<int>(rng() % 3);
        std::vector<int> weight(size_t(k), 1);
        for (int extra = 8 - k; extra > 0; --extra) ++weight[rng() % size_t(k)];
        for (int t = 0; t < k; ++t) {
          in.successor.push_back(kind == 1 && t == 0 ? s : mdp::StateIndex(rng() % n));
          in.probability.push_back(weight[size_t(t)] / 8.0);
        }
      }
      in.transition_begin.push_back(static_cast<uint32_t>(in.successor.size()));
    }
    in.choice_begin.push_back(static_cast<mdp::ChoiceIndex>(in.state_of_choice.size()));
  }
  in.target = Bitset(in.n);
  for (uint32_t s = 0; s < n; ++s) {
    if (rng() % 7 == 0) in.target.Set(s);
  }
  in.enabled = Bitset(in.state_of_choice.size());
  for (size_t c = 0; c < in.state_of_choice.size(); ++c) {
    if (rng() % 8 != 0) in.enabled.Set(c);
  }
  // Exits as the improvement MDP has them: by the classes of both ends.
  const uint32_t classes = 3;
  in.class_of.resize(in.n);
  for (uint32_t s = 0; s < n; ++s)
    in.class_of[s] = static_cast<uint32_t>(rng() % classes);
  in.table.assign(classes * classes, 0);
  for (uint8_t& e : in.table) e = rng() % 6 == 0 ? 1 : 0;
  in.exits.class_of = &in.class_of;
  in.exits.table = &in.table;
  in.exits.num_classes = classes;
  return in;
}

// The oracle's view: enabled choices only; `index[s][i]` maps its choice i back.
ExactMdp ToExact(const Instance& in, std::vector<std::vector<mdp::ChoiceIndex>>& index) {
  ExactMdp m;
  m.choices.resize(in.n);
  m.target.resize(in.n);
  index.assign(in.n, {});
  const mdp::GraphView g = in.graph();
  for (mdp::StateIndex s = 0; s < in.n; ++s) {
    m.target[s] = in.target.Test(s);
    for (mdp::ChoiceIndex c = g.choice_begin(s); c < g.choice_end(s); ++c) {
      if (!in.enabled.Test(c)) continue;
      testing::ExactChoice choice;
      for (size_t t = g.transition_begin(c); t < g.transition_end(c); ++t) {
        choice.transitions.push_back(
            {int(g.successor(t)), in.probability[t], in.exits.Exits(s, g.successor(t))});
      }
      m.choices[s].push_back(choice);
      index[s].push_back(c);
    }
  }
  return m;
}

// How far the values and the strategy are from the exact ones: problems found.
struct Verdict {
  int bad_intervals = 0;
  int bad_strategies = 0;
};

Verdict Check(const Instance& in, absl::Span<const double> lo,
              absl::Span<const double> hi, absl::Span<const ChoiceIndex> strategy,
              double epsilon, const std::string& where) {
  std::vector<std::vector<mdp::ChoiceIndex>> index;
  const ExactMdp m = ToExact(in, index);
  const std::vector<mpq_class> exact = testing::ExactMaxReachability(m);
  std::vector<int> local(in.n, -1);
  for (size_t s = 0; s < in.n; ++s) {
    const auto it = std::find(index[s].begin(), index[s].end(), strategy[s]);
    if (it != index[s].end()) local[s] = int(it - index[s].begin());
  }
  const std::vector<mpq_class> achieved = testing::ExactStrategyValue(m, local);
  Verdict v;
  for (size_t s = 0; s < in.n; ++s) {
    if (!(mpq_class(lo[s]) <= exact[s] && exact[s] <= mpq_class(hi[s])) ||
        hi[s] - lo[s] > epsilon) {
      ++v.bad_intervals;
    }
    if (achieved[s] < exact[s] - mpq_class(epsilon)) ++v.bad_strategies;
  }
  (void)where;
  return v;
}

constexpr int kInstances = 5000;

TEST(MaxReachability, IntervalsContainTheExactValuesAndTheStrategyAttainsThem) {
  std::mt19937_64 rng(2026);
  size_t end_components = 0, iterated = 0;
  for (int i = 0; i < kInstances; ++i) {
    const Instance in = RandomInstance(rng);
    const Predecessors pred(in.graph());
    MaxReachabilityQuery q;
    q.target = &in.target;
    q.enabled = &in.enabled;
    q.exits = &in.exits;
    q.probability = in.probability.data();
    q.epsilon = i % 2 == 0 ? 1e-6 : 1e-3;
    absl::StatusOr<MaxReachabilityResult> r = MaxReachability(in.graph(), pred, q);
    ASSERT_TRUE(r.ok()) << r.status();
    end_components += r->end_components;
    iterated += r->iterated_components;
    const std::string where = absl::StrCat("instance ", i);
    const Verdict v = Check(in, r->lo, r->hi, r->strategy, q.epsilon, where);
    ASSERT_EQ(v.bad_intervals, 0) << where;
    ASSERT_EQ(v.bad_strategies, 0) << where;
    // The exact 0s and 1s are the qualitative regions.
    for (size_t s = 0; s < in.n; ++s) {
      EXPECT_EQ(r->positive.Test(s) || in.target.Test(s), r->hi[s] > 0) << where;
      if (r->almost_sure.Test(s) || in.target.Test(s)) {
        EXPECT_EQ(r->lo[s], 1.0) << where;
      } else {
        EXPECT_LT(r->lo[s], 1.0) << where;
      }
    }
  }
  // The instances exercised what they are for.
  std::cout << end_components << " end components collapsed, " << iterated
            << " components iterated\n";
  EXPECT_GT(end_components, size_t{kInstances / 20});
  EXPECT_GT(iterated, size_t{kInstances / 40});
}

// Mutant 1: greedy for the (correct) lower bounds in the original MDP, ignoring end
// components: inside one, a choice that stays looks as good as the one that leaves.
TEST(MaxReachability, AStrategyThatIgnoresEndComponentsFailsTheOracle) {
  std::mt19937_64 rng(2026);
  int failed = 0;
  for (int i = 0; i < kInstances; ++i) {
    const Instance in = RandomInstance(rng);
    const Predecessors pred(in.graph());
    MaxReachabilityQuery q;
    q.target = &in.target;
    q.enabled = &in.enabled;
    q.exits = &in.exits;
    q.probability = in.probability.data();
    const MaxReachabilityResult r = MaxReachability(in.graph(), pred, q).value();
    const mdp::GraphView g = in.graph();
    std::vector<ChoiceIndex> greedy(in.n, kNoChoice);
    for (mdp::StateIndex s = 0; s < in.n; ++s) {
      double best = -1;
      for (mdp::ChoiceIndex c = g.choice_begin(s); c < g.choice_end(s); ++c) {
        if (!in.enabled.Test(c)) continue;
        double value = 0;
        for (size_t t = g.transition_begin(c); t < g.transition_end(c); ++t) {
          value += in.probability[t] *
                   (in.exits.Exits(s, g.successor(t)) ? 1.0 : r.lo[g.successor(t)]);
        }
        if (value > best + 1e-9) {
          best = value;
          greedy[s] = c;
        }
      }
    }
    if (Check(in, r.lo, r.hi, greedy, q.epsilon, "").bad_strategies > 0) ++failed;
  }
  EXPECT_GT(failed, 0);
}

// Mutant 2: value iteration from 0, stopped when no value changes by more than
// epsilon, reported as [v, v + epsilon]: a slow chain is still far from its value.
TEST(MaxReachability, ValueIterationStoppedOnSmallChangesFailsTheOracle) {
  std::mt19937_64 rng(2026);
  int failed = 0;
  const double epsilon = 1e-6;
  for (int i = 0; i < kInstances; ++i) {
    const Instance in = RandomInstance(rng);
    const mdp::GraphView g = in.graph();
    std::vector<double> v(in.n, 0.0);
    for (size_t s = 0; s < in.n; ++s) {
      if (in.target.Test(s)) v[s] = 1;
    }
    for (int sweep = 0; sweep < 100000; ++sweep) {
      double change = 0;
      for (mdp::StateIndex s = 0; s < in.n; ++s) {
        if (in.target.Test(s)) continue;
        double best = 0;
        for (mdp::ChoiceIndex c = g.choice_begin(s); c < g.choice_end(s); ++c) {
          if (!in.enabled.Test(c)) continue;
          double value = 0;
          for (size_t t = g.transition_begin(c); t < g.transition_end(c); ++t) {
            value += in.probability[t] *
                     (in.exits.Exits(s, g.successor(t)) ? 1.0 : v[g.successor(t)]);
          }
          best = std::max(best, value);
        }
        change = std::max(change, best - v[s]);
        v[s] = best;
      }
      if (change < epsilon) break;
    }
    std::vector<double> hi(v);
    for (double& x : hi) x = std::min(1.0, x + epsilon);
    const std::vector<ChoiceIndex> none(in.n, kNoChoice);
    if (Check(in, v, hi, none, epsilon, "").bad_intervals > 0) ++failed;
  }
  EXPECT_GT(failed, 0);
}

TEST(MaxReachability, RefusesAnEpsilonItCannotCertify) {
  Instance in;
  in.n = 1;
  in.state_of_choice = {0};
  in.successor = {0};
  in.probability = {1.0};
  in.choice_begin = {0, 1};
  in.transition_begin = {0, 1};
  in.target = Bitset(1);
  const Predecessors pred(in.graph());
  MaxReachabilityQuery q;
  q.target = &in.target;
  q.probability = in.probability.data();
  for (double e : {0.0, -1.0, 1.0, 1e-12}) {
    q.epsilon = e;
    EXPECT_EQ(MaxReachability(in.graph(), pred, q).status().code(),
              absl::StatusCode::kInvalidArgument)
        << e;
  }
}

}  // namespace
}  // namespace opportune::planning
