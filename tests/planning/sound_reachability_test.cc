// MaxReachability's certificate where floating point makes it hard: long chains of
// components (where per-component slack adds up and an iterated component inherits a
// gap), a state that almost surely stays put (where 1 - stay cancels), lower bounds
// that stop at 0 (where a greedy choice among zeros may be a sure move to a sink), and
// random models with decimal probabilities (0.1, 0.3, 1/3 as parsed into doubles) up
// to 10^5 components deep, against the exact rationals of the doubles as given
// (tests/support/exact_reachability, GMP). Every interval must contain the exact
// value and be at most epsilon wide, the iteration must end, and the strategy's
// Markov chain (solved exactly) must reach the target with probability at least lo,
// and with a positive probability wherever the maximum is positive.
#include <gmpxx.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <iostream>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/planning/max_reachability.h"
#include "gtest/gtest.h"
#include "tests/support/exact_reachability.h"

// Its own namespace: the test executable is built as one unit with the other
// quantitative tests, whose helpers have the same names.
namespace opportune::planning::sound_reachability_test {
namespace {

// An explicit MDP built state by state, then laid out as the solver reads it (CSR).
class Model {
 public:
  using Distribution = std::vector<std::pair<StateIndex, double>>;

  StateIndex AddState() {
    choices_.emplace_back();
    target_.push_back(false);
    return static_cast<StateIndex>(choices_.size() - 1);
  }
  StateIndex AddTarget() {
    const StateIndex s = AddState();
    target_[s] = true;
    AddChoice(s, {{s, 1.0}});
    return s;
  }
  StateIndex AddSink() {
    const StateIndex s = AddState();
    AddChoice(s, {{s, 1.0}});
    return s;
  }
  void AddChoice(StateIndex s, Distribution d) { choices_[s].push_back(std::move(d)); }
  size_t num_states() const { return choices_.size(); }

  // Lays the arrays out; the model must not change afterwards.
  void Finish() {
    const size_t n = choices_.size();
    choice_begin_.assign(1, 0);
    transition_begin_.assign(1, 0);
    successor_.clear();
    state_of_choice_.clear();
    probability_.clear();
    target_bits_ = Bitset(n);
    for (StateIndex s = 0; s < n; ++s) {
      if (target_[s]) target_bits_.Set(s);
      for (const Distribution& d : choices_[s]) {
        state_of_choice_.push_back(s);
        for (const auto& [v, p] : d) {
          successor_.push_back(v);
          probability_.push_back(p);
        }
        transition_begin_.push_back(static_cast<uint32_t>(successor_.size()));
      }
      choice_begin_.push_back(static_cast<mdp::ChoiceIndex>(state_of_choice_.size()));
    }
  }
  mdp::GraphView graph() const {
    return {choices_.size(),          state_of_choice_.size(), choice_begin_.data(),
            transition_begin_.data(), successor_.data(),       state_of_choice_.data()};
  }
  const Bitset& target() const { return target_bits_; }
  const double* probability() const { return probability_.data(); }
  ChoiceIndex first_choice(StateIndex s) const { return choice_begin_[s]; }

  testing::ExactMdp Exact() const {
    testing::ExactMdp m;
    m.target = target_;
    m.choices.resize(choices_.size());
    for (size_t s = 0; s < choices_.size(); ++s) {
      for (const Distribution& d : choices_[s]) {
        testing::ExactChoice c;
        for (const auto& [v, p] : d) c.transitions.push_back({int(v), p, false});
        m.choices[s].push_back(std::move(c));
      }
    }
    return m;
  }

 private:
  std::vector<std::vector<Distribution>> choices_;
  std::vector<bool> target_;
  std::vector<mdp::ChoiceIndex> choice_begin_;
  std::vector<uint32_t> transition_begin_;
  std::vector<mdp::StateIndex> successor_;
  std::vector<mdp::StateIndex> state_of_choice_;
  std::vector<double> probability_;
  Bitset target_bits_;
};

// Solves with a stop that gives up after `max_polls` sweeps, so that a solver that
// would iterate forever fails here instead of hanging.
absl::StatusOr<MaxReachabilityResult> Solve(const Model& m, double epsilon,
                                            size_t max_polls = 100'000'000) {
  const Predecessors pred(m.graph());
  MaxReachabilityQuery q;
  q.target = &m.target();
  q.probability = m.probability();
  q.epsilon = epsilon;
  size_t polls = 0;
  q.should_stop = [&polls, max_polls] { return ++polls > max_polls; };
  return MaxReachability(m.graph(), pred, q);
}

// What the exact oracle says about a result: intervals that miss the exact value or
// are wider than epsilon; states whose strategy reaches the target with less than lo,
// or with probability 0 where the maximum is positive.
struct Verdict {
  size_t bad_intervals = 0;
  size_t bad_strategies = 0;
  size_t broken_promises = 0;
  std::string first;  // the first problem, for the failure message
};

Verdict Check(const Model& model, const MaxReachabilityResult& r, double epsilon) {
  const testing::ExactMdp m = model.Exact();
  const std::vector<mpq_class> exact = testing::ExactMaxReachability(m);
  std::vector<int> local(model.num_states(), -1);
  for (StateIndex s = 0; s < model.num_states(); ++s) {
    if (r.strategy[s] != kNoChoice) local[s] = int(r.strategy[s] - model.first_choice(s));
  }
  const std::vector<mpq_class> achieved = testing::ExactStrategyValue(m, local);
  Verdict v;
  for (StateIndex s = 0; s < model.num_states(); ++s) {
    const bool contains =
        mpq_class(r.lo[s]) <= exact[s] && exact[s] <= mpq_class(r.hi[s]);
    if (!contains || !(r.hi[s] - r.lo[s] <= epsilon)) {
      if (v.first.empty()) {
        v.first = absl::StrCat("state ", s, ": [", r.lo[s], ", ", r.hi[s], "] for ",
                               exact[s].get_d(), " (width ", r.hi[s] - r.lo[s], ")");
      }
      ++v.bad_intervals;
    }
    if (achieved[s] < mpq_class(r.lo[s])) ++v.bad_strategies;
    if (exact[s] > 0 && achieved[s] == 0) {
      if (v.first.empty()) v.first = absl::StrCat("state ", s, ": a strategy of value 0");
      ++v.broken_promises;
    }
  }
  return v;
}

// A chain of `length` deterministic states into a lottery (1/2 to the target, 1/2 to a
// sink); with `cycle`, two states above it that pass each other the chain's head with
// probability 1/2. Every state's value is exactly 1/2. Returns the chain's head.
StateIndex DeepChain(Model& m, int length, bool cycle) {
  const StateIndex target = m.AddTarget();
  const StateIndex sink = m.AddSink();
  StateIndex next = m.AddState();
  m.AddChoice(next, {{target, 0.5}, {sink, 0.5}});
  for (int i = 0; i < length; ++i) {
    const StateIndex s = m.AddState();
    m.AddChoice(s, {{next, 1.0}});
    next = s;
  }
  if (cycle) {
    const StateIndex a = m.AddState();
    const StateIndex b = m.AddState();
    m.AddChoice(a, {{b, 0.5}, {next, 0.5}});
    m.AddChoice(b, {{a, 0.5}, {next, 0.5}});
  }
  return next;
}

void ExpectDeepChainCertified(bool cycle) {
  Model m;
  DeepChain(m, 10'000, cycle);
  m.Finish();
  const double epsilon = 1e-10;
  absl::StatusOr<MaxReachabilityResult> r = Solve(m, epsilon, /*max_polls=*/1'000'000);
  ASSERT_TRUE(r.ok()) << r.status();
  size_t wide = 0, missing = 0;
  double widest = 0;
  for (StateIndex s = 2; s < m.num_states(); ++s) {  // past the target and the sink
    widest = std::max(widest, r->hi[s] - r->lo[s]);
    if (!(r->hi[s] - r->lo[s] <= epsilon)) ++wide;
    if (!(r->lo[s] <= 0.5 && 0.5 <= r->hi[s])) ++missing;
  }
  EXPECT_EQ(wide, 0u) << "widest " << widest;
  EXPECT_EQ(missing, 0u);
  EXPECT_EQ(r->iterated_components, cycle ? 1u : 0u);
  // The cycle halves its gap per sweep: about log2(1 / epsilon) sweeps, not millions.
  EXPECT_LE(r->sweeps, 100u);
}

TEST(SoundReachability, ADeepChainIntoALotteryIsCertifiedToEpsilon) {
  ExpectDeepChainCertified(/*cycle=*/false);
}

TEST(SoundReachability, ACycleAboveADeepChainStopsWithinEpsilon) {
  ExpectDeepChainCertified(/*cycle=*/true);
}

// One state that stays with probability 1 - d, as 0.5 + (0.5 - d), and leaves with d/2
// to the target and d/2 to a sink: the exact value of the model as given is exactly
// 1/2 whatever the doubles are, since both ways out have the same double.
TEST(SoundReachability, AStateThatAlmostStaysPutContainsItsExactValue) {
  const int kCases = 1999;
  int excluded = 0;
  std::string first;
  for (int i = 0; i < kCases; ++i) {
    const double d = std::pow(10.0, -1.0 - 13.0 * i / (kCases - 1));  // 1e-1 .. 1e-14
    Model m;
    const StateIndex target = m.AddTarget();
    const StateIndex sink = m.AddSink();
    const StateIndex s = m.AddState();
    m.AddChoice(s, {{s, 0.5}, {s, 0.5 - d}, {target, d / 2}, {sink, d / 2}});
    m.Finish();
    absl::StatusOr<MaxReachabilityResult> r = Solve(m, 1e-6);
    ASSERT_TRUE(r.ok()) << r.status();
    if (!(r->lo[s] <= 0.5 && 0.5 <= r->hi[s])) {
      if (first.empty())
        first = absl::StrCat("d = ", d, ": [", r->lo[s], ", ", r->hi[s], "]");
      ++excluded;
    }
  }
  EXPECT_EQ(excluded, 0) << "of " << kCases << ", first: " << first;
}

// Three states in a cycle that each pass on with probability 0.05 (else to a sink),
// the last also reaching the target with 0.01; every state's first action is a sure
// move to the sink. At epsilon 0.1 one sweep certifies them, with lower bounds 0 at the
// first two: the strategy must still be one of positive probability (SPI's promise),
// not the first action.
TEST(SoundReachability, ALowerBoundOfZeroStillPlaysAPositiveChance) {
  Model m;
  const StateIndex target = m.AddTarget();
  const StateIndex sink = m.AddSink();
  const StateIndex s0 = m.AddState();
  const StateIndex s1 = m.AddState();
  const StateIndex s2 = m.AddState();
  for (const StateIndex s : {s0, s1, s2}) m.AddChoice(s, {{sink, 1.0}});
  m.AddChoice(s0, {{s1, 0.05}, {sink, 0.95}});
  m.AddChoice(s1, {{s2, 0.05}, {sink, 0.95}});
  m.AddChoice(s2, {{s0, 0.05}, {target, 0.01}, {sink, 0.94}});
  m.Finish();
  const double epsilon = 0.1;
  absl::StatusOr<MaxReachabilityResult> r = Solve(m, epsilon);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->lo[s0], 0.0);  // the case this test is about
  for (const StateIndex s : {s0, s1, s2}) {
    EXPECT_EQ(r->strategy[s], m.first_choice(s) + 1) << "state " << s;
  }
  const Verdict v = Check(m, *r, epsilon);
  EXPECT_EQ(v.bad_intervals, 0u) << v.first;
  EXPECT_EQ(v.bad_strategies, 0u);
  EXPECT_EQ(v.broken_promises, 0u) << v.first;
}

// Two-state cycles in a chain, each keeping 99.8% of its mass per sweep, at epsilon
// 1e-10. With 10^4 of them each cycle's share of the budget (1e-14) is below what its
// sweeps resolve in double precision (a unit in the last place per update, amplified
// 500 times): the solve must end and say so, rather than sweep forever or certify
// too wide. With 100 of them (1e-12 each) it is certified.
Model ChainOfSlowCycles(int cycles) {
  Model m;
  const StateIndex target = m.AddTarget();
  const StateIndex sink = m.AddSink();
  StateIndex next = m.AddState();
  m.AddChoice(next, {{target, 0.5}, {sink, 0.5}});
  for (int i = 0; i < cycles; ++i) {
    const StateIndex a = m.AddState(), b = m.AddState();
    m.AddChoice(a, {{b, 0.999}, {next, 0.001}});
    m.AddChoice(b, {{a, 0.999}, {next, 0.001}});
    next = a;
  }
  m.Finish();
  return m;
}

TEST(SoundReachability, DoublePrecisionThatCannotResolveTheBudgetIsAnErrorNotALoop) {
  absl::StatusOr<MaxReachabilityResult> r =
      Solve(ChainOfSlowCycles(10'000), 1e-10, /*max_polls=*/10'000'000);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kOutOfRange) << r.status();
  EXPECT_NE(r.status().message().find("double precision"), std::string::npos);
  const Model m = ChainOfSlowCycles(100);
  r = Solve(m, 1e-10, /*max_polls=*/10'000'000);
  ASSERT_TRUE(r.ok()) << r.status();
  for (StateIndex s = 2; s < m.num_states(); ++s) {
    ASSERT_LE(r->hi[s] - r->lo[s], 1e-10) << s;
    ASSERT_TRUE(r->lo[s] <= 0.5 && 0.5 <= r->hi[s]) << s;
  }
}

// A distribution over k successors with decimal probabilities as a parser gives them:
// weights w / 10, w / 100 or w / 3 (0.1, 0.07, 1/3 are not exact in binary), so that
// a choice's doubles need not sum to exactly 1.
// With `coarse`, tenths and thirds only: no weight above 9/10.
std::vector<double> DecimalDistribution(std::mt19937_64& rng, int k,
                                        bool coarse = false) {
  static constexpr int kDenominators[] = {10, 3, 100, 7};
  const int den = kDenominators[rng() % (coarse ? 2 : 4)];
  std::vector<int> w(size_t(k), 1);
  for (int extra = den - k; extra > 0; --extra) ++w[rng() % size_t(k)];
  std::vector<double> p;
  for (const int x : w) p.push_back(double(x) / den);
  return p;
}

// A random model: a cyclic core of 2-10 states (targets, end components, sure moves to
// the sink), and above it a chain of `depth` gadgets, each of which enters the one
// below: a deterministic step, a diamond, a two-state cycle, an end component with two
// ways out, a state that almost surely stays put, a first action into the sink, and
// (at most 8 per model, so that the exact values stay small) a lottery between the
// target, the gadget below and the sink or a cycle of three states that pass on with
// small chances. Decimal probabilities throughout.
Model RandomModel(std::mt19937_64& rng, int depth) {
  Model m;
  const StateIndex target = m.AddTarget();
  const StateIndex sink = m.AddSink();
  const int n = 2 + int(rng() % 9);
  std::vector<StateIndex> core;
  for (int i = 0; i < n; ++i) core.push_back(m.AddState());
  auto random_core_or_fixed = [&]() -> StateIndex {
    const uint64_t r = rng() % 10;
    if (r == 0) return target;
    if (r == 1) return sink;
    return core[rng() % core.size()];
  };
  for (const StateIndex s : core) {
    const int choices = 1 + int(rng() % 3);
    for (int c = 0; c < choices; ++c) {
      const uint64_t kind = rng() % 8;
      if (kind == 0) {
        m.AddChoice(s, {{s, 1.0}});  // an end component
      } else if (kind == 1) {
        m.AddChoice(s, {{sink, 1.0}});
      } else {
        const int k = 1 + int(rng() % 3);
        Model::Distribution d;
        const std::vector<double> p = DecimalDistribution(rng, k);
        for (int t = 0; t < k; ++t) {
          d.emplace_back(kind == 2 && t == 0 ? s : random_core_or_fixed(), p[size_t(t)]);
        }
        m.AddChoice(s, std::move(d));
      }
    }
  }
  StateIndex next = core[0];
  int lotteries = 0;
  for (int g = 0; g < depth; ++g) {
    const uint64_t kind = rng() % 7;
    if (kind == 0) {  // step
      const StateIndex s = m.AddState();
      m.AddChoice(s, {{next, 1.0}});
      next = s;
    } else if (kind == 1) {  // diamond: both branches enter `next`
      const StateIndex s = m.AddState(), a = m.AddState(), b = m.AddState();
      const std::vector<double> p = DecimalDistribution(rng, 2);
      m.AddChoice(a, {{next, 1.0}});
      m.AddChoice(b, {{next, 1.0}});
      m.AddChoice(s, {{a, p[0]}, {b, p[1]}});
      next = s;
    } else if (kind == 2) {  // two-state cycle, both leaving to `next`: iterated
      // Coarse: at 10^4 such cycles on one chain and epsilon 1e-10 each has about
      // 1e-14 of the budget, which a cycle that keeps 98% of its mass per sweep
      // cannot resolve in double precision (MaxReachability then says so, as
      // DoublePrecisionThatCannotResolveTheBudgetIsAnErrorNotALoop checks).
      const StateIndex a = m.AddState(), b = m.AddState();
      const std::vector<double> p = DecimalDistribution(rng, 2, /*coarse=*/true);
      const std::vector<double> q = DecimalDistribution(rng, 2, /*coarse=*/true);
      m.AddChoice(a, {{b, p[0]}, {next, p[1]}});
      m.AddChoice(b, {{a, q[0]}, {next, q[1]}});
      next = a;
    } else if (kind == 3) {  // end component: the way out from b is the better one
      const StateIndex a = m.AddState(), b = m.AddState();
      const std::vector<double> p = DecimalDistribution(rng, 2);
      m.AddChoice(a, {{b, 1.0}});
      m.AddChoice(a, {{next, p[0]}, {sink, p[1]}});
      m.AddChoice(b, {{a, 1.0}});
      m.AddChoice(b, {{next, 1.0}});
      next = a;
    } else if (kind == 4) {  // stays with 1 - d, as 0.5 + (0.5 - d)
      const StateIndex s = m.AddState();
      const double d = std::pow(10.0, -1.0 - double(rng() % 1000) / 100.0);
      m.AddChoice(s, {{s, 0.5}, {s, 0.5 - d}, {next, d}});
      next = s;
    } else if (kind == 5) {  // the first action is a sure move into the sink
      const StateIndex s = m.AddState();
      m.AddChoice(s, {{sink, 1.0}});
      const std::vector<double> p = DecimalDistribution(rng, 2);
      m.AddChoice(s, {{next, p[0]}, {sink, p[1]}});
      m.AddChoice(s, {{next, 1.0}});
      next = s;
    } else if (lotteries < 8 && rng() % 2 == 0) {
      // Three states that pass on with small chances, first actions into the sink:
      // with a large epsilon one sweep certifies them, lower bounds at 0.
      ++lotteries;
      const StateIndex a = m.AddState(), b = m.AddState(), c = m.AddState();
      for (const StateIndex s : {a, b, c}) m.AddChoice(s, {{sink, 1.0}});
      m.AddChoice(a, {{b, 0.05}, {sink, 0.95}});
      m.AddChoice(b, {{c, 0.05}, {sink, 0.95}});
      m.AddChoice(c, {{a, 0.05}, {next, 0.01}, {sink, 0.94}});
      next = a;
    } else if (lotteries < 8) {
      ++lotteries;
      const StateIndex s = m.AddState();
      const std::vector<double> p = DecimalDistribution(rng, 3);
      m.AddChoice(s, {{target, p[0]}, {next, p[1]}, {sink, p[2]}});
      next = s;
    }
  }
  m.Finish();
  return m;
}

TEST(SoundReachability, RandomDeepModelsWithDecimalProbabilitiesAgainstExactValues) {
  std::mt19937_64 rng(29);
  constexpr int kModels = 2000;
  size_t states = 0, iterated = 0, end_components = 0, zero_lower = 0;
  int deepest = 0;
  for (int i = 0; i < kModels; ++i) {
    // Mostly shallow; every 400th from 1,000 to 30,000 gadgets deep, the first 100,000,
    // where slack that adds up per component would show. (The oracle's rationals are most
    // of the time.)
    int depth = int(rng() % 40);
    if (i % 400 == 0) {
      depth = i == 0 ? 100'000 : int(std::pow(10.0, 3.0 + double(rng() % 1000) / 666.0));
    }
    deepest = std::max(deepest, depth);
    const double epsilon =
        i == 0 ? 1e-10 : std::pow(10.0, -10.0 + 9.0 * double(rng() % 10'000) / 9'999);
    const Model m = RandomModel(rng, depth);
    const std::string where =
        absl::StrCat("model ", i, " (depth ", depth, ", epsilon ", epsilon, ")");
    absl::StatusOr<MaxReachabilityResult> r = Solve(m, epsilon);
    ASSERT_TRUE(r.ok()) << where << ": " << r.status();
    states += m.num_states();
    iterated += r->iterated_components;
    end_components += r->end_components;
    for (StateIndex s = 0; s < m.num_states(); ++s) {
      if (r->lo[s] == 0 && r->hi[s] > 0) ++zero_lower;
    }
    const Verdict v = Check(m, *r, epsilon);
    ASSERT_EQ(v.bad_intervals, 0u) << where << ": " << v.first;
    ASSERT_EQ(v.bad_strategies, 0u) << where;
    ASSERT_EQ(v.broken_promises, 0u) << where << ": " << v.first;
  }
  // The models exercised what they are for.
  EXPECT_EQ(deepest, 100'000);
  EXPECT_GT(iterated, 10'000u);
  EXPECT_GT(end_components, 10'000u);
  EXPECT_GT(zero_lower, 0u);
  std::cout << states << " states, " << iterated << " components iterated, "
            << end_components << " end components, " << zero_lower
            << " positive states with lower bound 0\n";
}

}  // namespace
}  // namespace opportune::planning::sound_reachability_test
