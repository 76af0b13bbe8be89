// What a decision shows, checked against exact values (GMP) and plain searches:
// - every bound the executor's rationale prints, read back as exact decimals,
//   contains the exact p* (and the shared interval format contains p* and p*_W), at
//   every product state of the running example;
// - improvement targets are the better nodes a strategy that never worsens can
//   secure, exactly the nodes with p*_W > 0 (PO1 at (x=2,y=0,battery=3) once listed
//   {B}, which only a worsening leads to);
// - a state with p* > 0 and no better node in sight says what its improvement is;
// - a state whose every action is a worsening says so, and plays one.
#include <gmpxx.h>

#include <memory>
#include <regex>
#include <string>
#include <vector>

#include "core/mdp/gridworld.h"
#include "core/mdp/json_format.h"
#include "core/planning/executor.h"
#include "core/planning/improvement_probability.h"
#include "core/planning/simulation.h"
#include "core/util/outward_decimal.h"
#include "gtest/gtest.h"
#include "tests/support/exact_decimal.h"
#include "tests/support/exact_reachability.h"
#include "tests/support/examples.h"
#include "tests/support/running_example.h"

namespace opportune::planning {
namespace {

std::shared_ptr<const Plan> SolveWithProbabilities(std::shared_ptr<const mdp::Mdp> model,
                                                   const std::string& spec) {
  SolveOptions options;
  options.improvement_probabilities = true;
  options.node_probabilities = true;
  return testing::SolveFromEverywhere(std::move(model),
                                      testing::AutomatonOf(spec).value(), options)
      .value();
}

std::shared_ptr<const mdp::Mdp> Grid() {
  return std::make_shared<const mdp::Mdp>(
      mdp::BuildGridworld(
          mdp::ParseGridworld(testing::ReadExample("cleaning-robot.grid")).value())
          .value());
}

std::shared_ptr<const mdp::Mdp> Json(const std::string& text) {
  return std::make_shared<const mdp::Mdp>(mdp::ParseMdpJson(text).value());
}

// The improvement MDP for the oracle: exits are the improving transitions (p*), or,
// given a node, its ASWin is the target (p*_W).
std::vector<mpq_class> Exact(const Plan& plan, int node) {
  const Product& p = plan.product();
  const mdp::GraphView g = p.graph();
  const TransitionProbabilities probability = ProductProbabilities(p, plan.model());
  const ExitRelation exits = plan.regions().Exits();
  testing::ExactMdp m;
  m.choices.resize(p.num_states());
  m.target.assign(p.num_states(), false);
  for (StateIndex s = 0; s < p.num_states(); ++s) {
    if (node != kNoLocalNode) {
      m.target[s] = plan.regions().almost_sure[size_t(node)].region.Test(s);
    }
    for (ChoiceIndex c = g.choice_begin(s); c < g.choice_end(s); ++c) {
      if (!plan.improvement().enabled.Test(c)) continue;
      testing::ExactChoice choice;
      for (size_t t = g.transition_begin(c); t < g.transition_end(c); ++t) {
        choice.transitions.push_back(
            {int(g.successor(t)), probability[t],
             node == kNoLocalNode && exits.Exits(s, g.successor(t))});
      }
      m.choices[s].push_back(choice);
    }
  }
  return testing::ExactMaxReachability(m);
}

using testing::ExactDecimal;

// Every number the text shows as a probability: "in [a, b]" intervals, and points
// "probability 0.17" (a point is a claim that both bounds are that number).
struct Shown {
  mpq_class lo, hi;
};
// The model's 1/3 is a double, so the exact values are near the rationals, not on them.
bool Near(const mpq_class& x, int p, int q) {
  return abs(x - mpq_class(p, q)) < mpq_class(1, 1000000000);
}

std::vector<Shown> BoundsIn(const std::string& text) {
  std::vector<Shown> out;
  static const std::regex interval(R"(\[([0-9.]+), ([0-9.]+)\])");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), interval);
       it != std::sregex_iterator(); ++it) {
    out.push_back({ExactDecimal((*it)[1]), ExactDecimal((*it)[2])});
  }
  static const std::regex point(R"(probability ([0-9]+\.[0-9]+))");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), point);
       it != std::sregex_iterator(); ++it) {
    out.push_back({ExactDecimal((*it)[1]), ExactDecimal((*it)[1])});
  }
  return out;
}

TEST(PrintedBounds, EveryBoundShownContainsTheExactValue) {
  int sixths = 0, thirds = 0, two_thirds = 0, shown = 0;
  for (const char* spec : {"po1.pref", "po2.pref"}) {
    SCOPED_TRACE(spec);
    const std::shared_ptr<const Plan> plan =
        SolveWithProbabilities(Grid(), testing::ReadExample(spec));
    const std::vector<mpq_class> exact = Exact(*plan, kNoLocalNode);
    const MaxReachabilityResult& best = *plan->improvement_probability();
    for (StateIndex v = 0; v < plan->product().num_states(); ++v) {
      Executor executor(plan, Mode::kMaxProbability);
      absl::StatusOr<Decision> d = executor.Resync(plan->product().model_state[v],
                                                   plan->product().automaton_state[v]);
      ASSERT_TRUE(d.ok()) << d.status();
      std::vector<Shown> bounds = BoundsIn(d->explanation);
      for (const Shown& b :
           BoundsIn(OutwardInterval(best.lo[size_t(v)], best.hi[size_t(v)]))) {
        bounds.push_back(b);
      }
      for (const Shown& b : bounds) {
        EXPECT_LE(b.lo, exact[v]) << d->explanation << " at " << v << ": " << exact[v];
        EXPECT_GE(b.hi, exact[v]) << d->explanation << " at " << v << ": " << exact[v];
        ++shown;
      }
      sixths += Near(exact[v], 1, 6);
      thirds += Near(exact[v], 1, 3);
    }
    for (int w = 0; w < plan->regions().num_nodes(); ++w) {
      const std::vector<mpq_class> node = Exact(*plan, w);
      const MaxReachabilityResult& r = (*plan->node_probabilities())[size_t(w)];
      for (StateIndex v = 0; v < plan->product().num_states(); ++v) {
        const Shown b = BoundsIn(OutwardInterval(r.lo[v], r.hi[v])).front();
        EXPECT_LE(b.lo, node[v]) << "node " << w << " at " << v;
        EXPECT_GE(b.hi, node[v]) << "node " << w << " at " << v;
        sixths += Near(node[v], 1, 6);
        thirds += Near(node[v], 1, 3);
        two_thirds += Near(node[v], 2, 3);
      }
    }
  }
  EXPECT_GT(sixths, 0);
  EXPECT_GT(thirds, 0);
  EXPECT_GT(two_thirds, 0);
  EXPECT_GT(shown, 20);
}

TEST(PrintedBounds, TargetsAreTheBetterNodesWithPositiveNodeProbability) {
  int listed = 0;
  for (const char* spec : {"po1.pref", "po2.pref"}) {
    const std::shared_ptr<const Plan> plan =
        SolveWithProbabilities(Grid(), testing::ReadExample(spec));
    const NodeRegions& regions = plan->regions();
    std::vector<std::vector<mpq_class>> exact;
    for (int w = 0; w < regions.num_nodes(); ++w) exact.push_back(Exact(*plan, w));
    for (StateIndex v = 0; v < plan->product().num_states(); ++v) {
      Executor executor(plan, Mode::kAllowPositive);
      const Decision d =
          executor
              .Resync(plan->product().model_state[v], plan->product().automaton_state[v])
              .value();
      std::vector<int> expected;
      for (int w = 0; w < regions.num_nodes(); ++w) {
        bool better = false;
        for (int m : d.mp) better = better || regions.Better(w, m);
        if (better && exact[size_t(w)][v] > 0) expected.push_back(w);
      }
      EXPECT_EQ(d.improvement_targets, expected) << spec << " at product state " << v;
      listed += int(expected.size());
    }
  }
  EXPECT_GT(listed, 0);
}

TEST(PrintedBounds, Po1DoesNotListWhatOnlyAWorseningReaches) {
  const std::shared_ptr<const Plan> plan =
      SolveWithProbabilities(Grid(), testing::ReadExample("po1.pref"));
  Executor executor(plan, Mode::kAllowPositive);
  const Decision d =
      executor.Start(mdp::ParseState(plan->model(), "x=2,y=0,battery=3").value()).value();
  std::vector<std::string> names;
  for (int w : d.improvement_targets) names.push_back(plan->NodeName(w));
  EXPECT_EQ(names, std::vector<std::string>{"{E}"});
  EXPECT_EQ(d.explanation.find("{B}"), std::string::npos) << d.explanation;
}

// v0 secures A, or gambles into u where X is secured (A and X incomparable: no
// worsening), and u gambles for Y > X, which is incomparable to A: an improvement
// with probability 1/4, over X, while no node better than A is in sight.
constexpr char kDrift[] = R"({"initial": [0], "propositions": ["a", "x", "y"],
  "states": [
    {"labels": [], "choices": [{"action": "toA", "transitions": [[1, 1.0]]},
                               {"action": "go", "transitions": [[1, 0.5], [2, 0.5]]}]},
    {"labels": ["a"], "choices": [{"action": "idle", "transitions": [[1, 1.0]]}]},
    {"labels": ["x"], "choices": [{"action": "gamble", "transitions": [[3, 0.5], [4, 0.5]]}]},
    {"labels": ["y"], "choices": [{"action": "idle", "transitions": [[3, 1.0]]}]},
    {"labels": [], "choices": [{"action": "idle", "transitions": [[4, 1.0]]}]}]})";
constexpr char kDriftSpec[] =
    "outcome A = F a\noutcome X = F x\noutcome Y = F y\nY > X\n";

TEST(PrintedBounds, AnImprovementOverANodeSecuredOnTheWaySaysSo) {
  const std::shared_ptr<const Plan> plan =
      SolveWithProbabilities(Json(kDrift), kDriftSpec);
  for (Mode mode : {Mode::kAllowPositive, Mode::kMaxProbability}) {
    Executor executor(plan, mode);
    const Decision d = executor.Start(0).value();
    EXPECT_EQ(d.rule, Rule::kSpi);
    EXPECT_EQ(d.action, "go");
    EXPECT_TRUE(d.improvement_targets.empty());
    EXPECT_GT(plan->improvement_probability()->hi[d.product_state], 0.2);
    EXPECT_EQ(d.explanation.find("[]"), std::string::npos) << d.explanation;
    EXPECT_NE(d.explanation.find("over a node secured on the way"), std::string::npos)
        << d.explanation;
  }
}

// The other way round: v0 secures A; a step that never worsens reaches v1, where X
// (incomparable to A) is secured, and a gamble from there reaches where {X, W} is
// secured, better than A (W > A) but no better than X. No step improves (p* = 0),
// and yet a node better than A is securable without a worsening: it is listed,
// with its p*_W of 1/4.
constexpr char kClimb[] = R"({"initial": [0], "propositions": ["a", "x", "w"],
  "states": [
    {"labels": [], "choices": [{"action": "toA", "transitions": [[1, 1.0]]},
                               {"action": "go", "transitions": [[1, 0.5], [2, 0.5]]}]},
    {"labels": ["a"], "choices": [{"action": "idle", "transitions": [[1, 1.0]]}]},
    {"labels": ["x"], "choices": [{"action": "try", "transitions": [[3, 0.5], [4, 0.5]]}]},
    {"labels": [], "choices": [{"action": "toW", "transitions": [[5, 1.0]]}]},
    {"labels": [], "choices": [{"action": "idle", "transitions": [[4, 1.0]]}]},
    {"labels": ["w"], "choices": [{"action": "idle", "transitions": [[5, 1.0]]}]}]})";

TEST(PrintedBounds, ANodeBetterThanNowIsListedThoughNoStepImproves) {
  const std::shared_ptr<const Plan> plan = SolveWithProbabilities(
      Json(kClimb), "outcome A = F a\noutcome X = F x\noutcome W = F w\nW > A\n");
  Executor executor(plan, Mode::kAllowPositive);
  const Decision d = executor.Start(0).value();
  EXPECT_EQ(d.rule, Rule::kAlmostSure);
  EXPECT_EQ(plan->improvement().possible[d.product_state], 0);
  std::vector<std::string> names;
  for (int w : d.improvement_targets) names.push_back(plan->NodeName(w));
  ASSERT_EQ(names, std::vector<std::string>{"{W, X}"});
  const MaxReachabilityResult& node =
      (*plan->node_probabilities())[size_t(d.improvement_targets.front())];
  EXPECT_LE(node.lo[d.product_state], 0.25);
  EXPECT_GE(node.hi[d.product_state], 0.25);
}

// At w, c1 secures P but risks s1a, where MP(Z) = {{P}, {P,R}} and Q > R makes
// {Q} better than {P,R}; c2 mirrors it (P > S). Both actions are worsenings.
constexpr char kTrap[] = R"({"initial": [0], "propositions": ["p", "q", "r", "s"],
  "states": [
    {"labels": [], "choices": [{"action": "c1", "transitions": [[1, 0.5], [2, 0.5]]},
                               {"action": "c2", "transitions": [[3, 0.5], [4, 0.5]]}]},
    {"labels": [], "choices": [{"action": "toP", "transitions": [[5, 1.0]]},
                               {"action": "toPR", "transitions": [[6, 1.0]]}]},
    {"labels": ["p"], "choices": [{"action": "idle", "transitions": [[2, 1.0]]}]},
    {"labels": [], "choices": [{"action": "toQ", "transitions": [[7, 1.0]]},
                               {"action": "toQS", "transitions": [[8, 1.0]]}]},
    {"labels": ["q"], "choices": [{"action": "idle", "transitions": [[4, 1.0]]}]},
    {"labels": ["p"], "choices": [{"action": "idle", "transitions": [[5, 1.0]]}]},
    {"labels": ["p", "r"], "choices": [{"action": "idle", "transitions": [[6, 1.0]]}]},
    {"labels": ["q"], "choices": [{"action": "idle", "transitions": [[7, 1.0]]}]},
    {"labels": ["q", "s"], "choices": [{"action": "idle", "transitions": [[8, 1.0]]}]}]})";
constexpr char kTrapSpec[] =
    "outcome P = F p\noutcome Q = F q\noutcome R = F r\noutcome S = F s\n"
    "Q > R\nP > S\n";

TEST(PrintedBounds, AWorseningThatCannotBeAvoidedIsSaid) {
  const std::shared_ptr<const Plan> plan = SolveWithProbabilities(Json(kTrap), kTrapSpec);
  const StateIndex v = plan->StartState(0).value();
  const mdp::GraphView g = plan->product().graph();
  for (ChoiceIndex c = g.choice_begin(v); c < g.choice_end(v); ++c) {
    ASSERT_FALSE(plan->improvement().enabled.Test(c)) << "choice " << c;
  }
  Executor executor(plan, Mode::kAllowPositive);
  const Decision d = executor.Start(0).value();
  EXPECT_EQ(d.rule, Rule::kAlmostSure);
  EXPECT_NE(d.explanation.find("every action here is a worsening"), std::string::npos)
      << d.explanation;
  // The simulation counts the worsening the rationale announced.
  SimulationOptions options;
  options.episodes = 50;
  options.mode = Mode::kAllowPositive;
  const SimulationResult r = Simulate(plan, 0, options).value();
  EXPECT_GT(r.opportunistic_worsening, 0u);
}

}  // namespace
}  // namespace opportune::planning
