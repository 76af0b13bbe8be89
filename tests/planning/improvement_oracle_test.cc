// SPI and SASI against the paper's definitions, by brute force on thousands of random
// small products (seeded): every memoryless deterministic strategy is enumerated and
// its induced chain examined directly, independently of the improvement MDP:
//   ASWin(W) / positive region:  some strategy reaches node W from v with probability 1
//                                / with positive probability;
//   improvement (Def.):          MP(Z_v2) has a node better than one of MP(Z_v1);
//   SPI at v (Def., (a) exists, (b)): some strategy whose chain, on its paths from v up
//       to their first improving transition, takes no worsening transition and takes
//       an improving one on some path;
//   SASI at v: the same with the improving transition taken with probability 1 (the
//       definition's "for all paths" read as almost all, which is what the Theorem's
//       almost-sure equivalence needs: a strategy may loop with probability 0).
// The Theorem is then asserted: SPI / SASI regions equal the positive / almost-sure
// regions of the improvement MDP as the solver computes them, and the solver's own
// strategies (canonical and permissive) satisfy the definitions.
#include <algorithm>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/mdp/mdp.h"
#include "core/planning/plan.h"
#include "core/preferences/preference_automaton.h"
#include "core/preferences/specification.h"
#include "gtest/gtest.h"

namespace opportune::planning {
namespace {

constexpr size_t kMaxStates = 10;  // product states; 2^10 strategies to enumerate

struct Problem {
  std::shared_ptr<const mdp::Mdp> model;
  std::shared_ptr<const preferences::PreferenceAutomaton> automaton;
  std::string spec;
};

absl::StatusOr<Problem> RandomProblem(std::mt19937& rng) {
  auto pick = [&](int lo, int hi) { return std::uniform_int_distribution(lo, hi)(rng); };
  const int n = pick(3, 6);
  mdp::MdpBuilder b({"p", "q"});
  // Most models start with a coin flip between two states (the gadget that makes
  // an improvement sure although no outcome is); the rest is random.
  const bool flip = pick(0, 3) != 0;
  for (int s = 0; s < n; ++s) {
    const bool gadget = flip && (s == 1 || s == 2);  // absorbing, labeled p or q
    const bool absorbing = gadget || (s > 0 && pick(0, 1) == 0);
    // Sparse labels on transient states (outcomes are decided by the moves), mostly
    // labeled absorbing ones: their risk is what makes improvements matter.
    b.AddState(static_cast<mdp::Label>(gadget           ? s
                                       : flip && s == 0 ? 0
                                       : absorbing ? (pick(0, 3) == 0 ? 0 : pick(1, 3))
                                                   : (pick(0, 3) == 0 ? pick(1, 3) : 0)));
    if (absorbing) {
      for (int a = 0; a < 2; ++a) {
        b.AddChoice(absl::StrCat("a", a));
        b.AddTransition(s, 1);
      }
      continue;
    }
    for (int a = 0; a < 2; ++a) {
      b.AddChoice(absl::StrCat("a", a));
      if (flip && s == 0 && a == 0) {
        b.AddTransition(1, 0.5);
        b.AddTransition(2, 0.5);
        continue;
      }
      const int t1 = pick(0, n - 1);
      const int t2 = pick(0, n - 1);
      if (t1 == t2 || pick(0, 4) == 0) {
        b.AddTransition(t1, 1);
      } else {
        b.AddTransition(t1, 0.5);
        b.AddTransition(t2, 0.5);
      }
    }
  }
  b.AddInitialState(0);
  absl::StatusOr<mdp::Mdp> m = std::move(b).Build();
  if (!m.ok()) return m.status();
  const std::vector<std::string> pool = {"F p",   "F q",    "F (p & q)", "F p & F q",
                                         "p U q", "!q U p", "X F p"};
  const int k = pick(2, 3);
  std::vector<std::string> lines;
  std::vector<std::string> used;
  for (int i = 0; i < k; ++i) {
    std::string f;
    do {
      f = pool[size_t(pick(0, int(pool.size()) - 1))];
    } while (std::find(used.begin(), used.end(), f) != used.end());
    used.push_back(f);
    lines.push_back(absl::StrCat("outcome o", i, " = ", f));
  }
  // A random strict order: pairs forward in index order, so it is acyclic.
  for (int i = 0; i < k; ++i) {
    for (int j = i + 1; j < k; ++j) {
      if (pick(0, 3) != 0) lines.push_back(absl::StrCat("o", j, " > o", i));
    }
  }
  const char* completions[] = {"minimal", "minimal", "incomparable", "none"};
  lines.push_back(absl::StrCat("completion = ", completions[pick(0, 3)]));
  Problem p;
  p.spec = absl::StrJoin(lines, "\n");
  absl::StatusOr<preferences::Specification> spec =
      preferences::ParseSpecification(p.spec);
  if (!spec.ok()) return spec.status();
  absl::StatusOr<preferences::PreferenceOrder> order =
      preferences::BuildPreferenceOrder(*spec);
  if (!order.ok()) return order.status();
  absl::StatusOr<std::shared_ptr<const preferences::PreferenceAutomaton>> automaton =
      preferences::PreferenceAutomaton::Build(
          std::make_shared<const preferences::PreferenceOrder>(*order));
  if (!automaton.ok()) return automaton.status();
  p.model = std::make_shared<const mdp::Mdp>(*std::move(m));
  p.automaton = *automaton;
  return p;
}

// The induced chain of strategy `sigma` (a choice per state) on the product.
struct Chain {
  mdp::GraphView m;
  const std::vector<ChoiceIndex>& sigma;
  template <typename F>
  void Successors(StateIndex v, F f) const {
    const ChoiceIndex c = sigma[v];
    for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t)
      f(m.successor(t));
  }
};

// States reachable from v in the chain, not expanding past `stop(u, w)` transitions
// (they are reported to `on_stop` instead).
template <typename Stop, typename OnStop>
std::vector<bool> Reachable(const Chain& chain, StateIndex v, Stop stop, OnStop on_stop) {
  std::vector<bool> seen(chain.m.num_states(), false);
  std::vector<StateIndex> stack{v};
  seen[v] = true;
  while (!stack.empty()) {
    const StateIndex u = stack.back();
    stack.pop_back();
    chain.Successors(u, [&](StateIndex w) {
      if (stop(u, w)) {
        on_stop(u, w);
        return;
      }
      if (!seen[w]) {
        seen[w] = true;
        stack.push_back(w);
      }
    });
  }
  return seen;
}

// Can `goal` (a state predicate, or a stopping transition) be reached from u within the
// chain restricted to `inside`?
template <typename Goal, typename Stop>
bool CanReach(const Chain& chain, StateIndex u, Goal goal, Stop stop) {
  std::vector<bool> seen(chain.m.num_states(), false);
  std::vector<StateIndex> stack{u};
  seen[u] = true;
  while (!stack.empty()) {
    const StateIndex x = stack.back();
    stack.pop_back();
    if (goal(x)) return true;
    bool hit = false;
    chain.Successors(x, [&](StateIndex w) {
      if (stop(x, w)) {
        hit = true;
        return;
      }
      if (!seen[w]) {
        seen[w] = true;
        stack.push_back(w);
      }
    });
    if (hit) return true;
  }
  return false;
}

struct BruteForce {
  std::vector<std::vector<bool>> as_win, pos_win;  // [node][state]
  std::vector<bool> spi, sasi;                     // [state]
};

BruteForce Solve(const Plan& plan) {
  const mdp::GraphView m = plan.product().graph();
  const NodeRegions& r = plan.regions();
  const size_t n = m.num_states();
  const int k = r.num_nodes();
  BruteForce bf;
  bf.as_win.assign(size_t(k), std::vector<bool>(n, false));
  bf.pos_win.assign(size_t(k), std::vector<bool>(n, false));
  std::vector<ChoiceIndex> sigma(n);
  auto enumerate = [&](auto visit) {
    std::vector<size_t> digit(n, 0);
    while (true) {
      for (StateIndex v = 0; v < n; ++v)
        sigma[v] = m.choice_begin(v) + ChoiceIndex(digit[v]);
      visit(Chain{m, sigma});
      size_t i = 0;
      while (i < n &&
             ++digit[i] == m.choice_end(StateIndex(i)) - m.choice_begin(StateIndex(i))) {
        digit[i++] = 0;
      }
      if (i == n) break;
    }
  };
  auto never = [](StateIndex, StateIndex) { return false; };
  // Node regions by definition.
  enumerate([&](const Chain& chain) {
    for (int w = 0; w < k; ++w) {
      auto in_w = [&](StateIndex x) { return r.node_of_state[x] == w; };
      for (StateIndex v = 0; v < n; ++v) {
        if (CanReach(chain, v, in_w, never)) bf.pos_win[w][v] = true;
        // Almost surely: every state reachable before W can still reach W.
        bool all = true;
        const std::vector<bool> seen = Reachable(
            chain, v, [&](StateIndex u, StateIndex) { return in_w(u); },
            [](StateIndex, StateIndex) {});
        for (StateIndex x = 0; x < n && all; ++x) {
          if (seen[x] && !in_w(x)) all = CanReach(chain, x, in_w, never);
        }
        if (all) bf.as_win[w][v] = true;
      }
    }
  });
  // Improvement by definition, from the brute-force regions.
  auto mp_of = [&](StateIndex v) {
    std::vector<int> z, mp;
    for (int w = 0; w < k; ++w) {
      if (bf.as_win[w][v]) z.push_back(w);
    }
    for (int w : z) {
      bool beaten = false;
      for (int o : z) beaten = beaten || r.Better(o, w);
      if (!beaten) mp.push_back(w);
    }
    return mp;
  };
  std::vector<std::vector<int>> mp(n);
  for (StateIndex v = 0; v < n; ++v) mp[v] = mp_of(v);
  auto improvement = [&](StateIndex v1, StateIndex v2) {
    for (int w1 : mp[v1]) {
      for (int w2 : mp[v2]) {
        if (r.Better(w2, w1)) return true;
      }
    }
    return false;
  };
  bf.spi.assign(n, false);
  bf.sasi.assign(n, false);
  enumerate([&](const Chain& chain) {
    for (StateIndex v = 0; v < n; ++v) {
      bool worsening = false;
      bool improving = false;
      const std::vector<bool> seen = Reachable(
          chain, v, improvement, [&](StateIndex, StateIndex) { improving = true; });
      for (StateIndex u = 0; u < n; ++u) {
        if (!seen[u]) continue;
        chain.Successors(u, [&](StateIndex w) {
          // Def. (b): u is an improvement over w. A transition can be improving and
          // worsening at once (MP sets with incomparable nodes); it is a worsening.
          if (improvement(w, u)) worsening = true;
        });
      }
      if (worsening) continue;  // (b) fails
      if (improving) bf.spi[v] = true;
      bool sure = true;
      for (StateIndex u = 0; u < n && sure; ++u) {
        if (seen[u])
          sure = CanReach(
              chain, u, [](StateIndex) { return false; }, improvement);
      }
      if (sure) bf.sasi[v] = true;
    }
  });
  return bf;
}

// The solver's SASI / SPI strategy (canonical choices) satisfies the definition at v.
void CheckSolverStrategy(const Plan& plan, const ReachabilityResult& r, bool almost_sure,
                         const BruteForce& bf) {
  const mdp::GraphView m = plan.product().graph();
  const size_t n = m.num_states();
  std::vector<ChoiceIndex> sigma(n);
  for (StateIndex v = 0; v < n; ++v) {
    sigma[v] = r.strategy[v] == kNoChoice ? m.choice_begin(v) : r.strategy[v];
  }
  const Chain chain{m, sigma};
  auto improvement = [&](StateIndex a, StateIndex b) {
    return plan.regions().Improves(a, b);
  };
  for (StateIndex v = 0; v < n; ++v) {
    if (!r.region.Test(v)) continue;
    bool improving = false;
    const std::vector<bool> seen = Reachable(
        chain, v, improvement, [&](StateIndex, StateIndex) { improving = true; });
    for (StateIndex u = 0; u < n; ++u) {
      if (!seen[u]) continue;
      ASSERT_TRUE(plan.improvement().enabled.Test(sigma[u])) << "worsening choice played";
      if (almost_sure) {
        ASSERT_TRUE(r.region.Test(u));
        ASSERT_TRUE(CanReach(
            chain, u, [](StateIndex) { return false; }, improvement));
      }
    }
    ASSERT_TRUE(improving);
    ASSERT_TRUE(almost_sure ? bf.sasi[v] : bf.spi[v]);
  }
}

TEST(ImprovementOracle, SpiAndSasiAreTheDefinitionsAndTheTheoremHolds) {
  std::mt19937 rng(20261214);
  int checked = 0;
  size_t sasi_states = 0, spi_only_states = 0, states = 0, improvements = 0;
  for (int round = 0; checked < 2000 && round < 20000; ++round) {
    absl::StatusOr<Problem> p = RandomProblem(rng);
    ASSERT_TRUE(p.ok()) << p.status();
    absl::StatusOr<std::shared_ptr<const Plan>> plan =
        Plan::Solve(p->model, p->automaton);
    ASSERT_TRUE(plan.ok()) << plan.status();
    const mdp::GraphView pm = (*plan)->product().graph();
    if (pm.num_states() > kMaxStates) continue;
    ++checked;
    SCOPED_TRACE(p->spec);
    const BruteForce bf = Solve(**plan);
    const NodeRegions& r = (*plan)->regions();
    const ImprovementSolution& imp = (*plan)->improvement();
    for (int w = 0; w < r.num_nodes(); ++w) {
      for (StateIndex v = 0; v < pm.num_states(); ++v) {
        ASSERT_EQ(r.almost_sure[w].region.Test(v), bf.as_win[w][v])
            << "node " << w << " v " << v;
        ASSERT_EQ(r.positive[w].Test(v), bf.pos_win[w][v]) << "node " << w << " v " << v;
      }
    }
    for (StateIndex v = 0; v < pm.num_states(); ++v) {
      ASSERT_EQ(imp.spi.region.Test(v), bf.spi[v]) << "SPI at " << v;
      ASSERT_EQ(imp.sasi.region.Test(v), bf.sasi[v]) << "SASI at " << v;
      // Ranks are consistent with the regions.
      ASSERT_EQ(imp.guaranteed[v] >= 1, bf.sasi[v]);
      ASSERT_EQ(imp.possible[v] >= 1, bf.spi[v]);
      ASSERT_GE(imp.possible[v], imp.guaranteed[v]);
      sasi_states += bf.sasi[v] ? 1 : 0;
      spi_only_states += bf.spi[v] && !bf.sasi[v] ? 1 : 0;
      for (ChoiceIndex c = pm.choice_begin(v); c < pm.choice_end(v); ++c) {
        for (size_t t = pm.transition_begin(c); t < pm.transition_end(c); ++t) {
          improvements += r.Improves(v, pm.successor(t)) ? 1 : 0;
        }
      }
    }
    states += pm.num_states();
    CheckSolverStrategy(**plan, imp.sasi, true, bf);
    CheckSolverStrategy(**plan, imp.spi, false, bf);
    if (HasFatalFailure()) return;
  }
  EXPECT_EQ(checked, 2000);
  std::printf(
      "checked %d products, %zu states: %zu SASI, %zu SPI only, %zu improving "
      "transitions\n",
      checked, states, sasi_states, spi_only_states, improvements);
  // Non-trivial: SASI states, SPI-only states and improving transitions all occur.
  EXPECT_GT(sasi_states, 50u);
  EXPECT_GT(spi_only_states, states / 50);
  EXPECT_GT(improvements, 500u);
}

}  // namespace
}  // namespace opportune::planning

namespace opportune::planning {
namespace {

// A coin flip between two absorbing outcomes, both better than nothing: moving is SASI.
TEST(ImprovementOracle, ACoinFlipBetweenTwoOutcomesIsSasi) {
  mdp::MdpBuilder b({"p", "q"});
  b.AddState(0);
  b.AddChoice("flip");
  b.AddTransition(1, 0.5);
  b.AddTransition(2, 0.5);
  b.AddChoice("wait");
  b.AddTransition(0, 1);
  b.AddState(2);
  b.AddChoice("stay");
  b.AddTransition(1, 1);
  b.AddState(1);
  b.AddChoice("stay");
  b.AddTransition(2, 1);
  b.AddInitialState(0);
  auto model = std::make_shared<const mdp::Mdp>(*std::move(b).Build());
  auto spec =
      preferences::ParseSpecification("outcome P = F p\noutcome Q = F q\nQ > P\n");
  auto order = preferences::BuildPreferenceOrder(*spec);
  auto automaton = *preferences::PreferenceAutomaton::Build(
      std::make_shared<const preferences::PreferenceOrder>(*order));
  absl::StatusOr<std::shared_ptr<const Plan>> plan = Plan::Solve(model, automaton);
  ASSERT_TRUE(plan.ok()) << plan.status();
  const Plan& p = **plan;
  const StateIndex v0 = *p.StartState(0);
  EXPECT_EQ(p.regions().num_nodes(), 3);
  EXPECT_EQ(p.NodeSetName(p.regions().class_mp[p.regions().class_of_state[v0]]),
            "[nothing satisfied]");
  EXPECT_TRUE(p.improvement().sasi.region.Test(v0));
  EXPECT_EQ(p.model().action(p.ModelChoice(p.improvement().sasi.strategy[v0])), "flip");
  // Waiting keeps the state winning (it is permissive: played together with flip, the
  // improvement still comes almost surely) but only flip makes progress.
  const ChoiceIndex wait = p.product().choice_begin[v0] + 1;
  EXPECT_TRUE(p.improvement().sasi.permissive.Test(wait));
  EXPECT_NE(p.improvement().sasi.strategy[v0], wait);
  EXPECT_EQ(p.improvement().guaranteed[v0], 1);
}

}  // namespace
}  // namespace opportune::planning
