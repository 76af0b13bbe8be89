// The running example end to end (paper notes, section 7): every claim the paper makes
// about its gridworld, read from the solver's answers on examples/cleaning-robot.grid;
// the executor's rationale on the PO2 run; and seeded simulations: runs that follow
// SASI never take a worsening transition, and the opportunistic executor does at least
// as well as the non-opportunistic baseline (see AtLeastAsGoodAsTheBaseline).
#include "tests/support/running_example.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>

#include "core/mdp/gridworld.h"
#include "core/planning/executor.h"
#include "core/planning/gridworld_picture.h"
#include "core/planning/simulation.h"
#include "gtest/gtest.h"

namespace opportune::planning {
namespace {

std::string Read(const std::string& name) {
  std::ifstream in(std::string(OPPORTUNE_SOURCE_DIR) + "/examples/" + name);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::shared_ptr<const mdp::Mdp> Robot() {
  auto spec = mdp::ParseGridworld(Read("cleaning-robot.grid"), "cleaning-robot.grid");
  EXPECT_TRUE(spec.ok()) << spec.status();
  auto m = mdp::BuildGridworld(*spec);
  EXPECT_TRUE(m.ok()) << m.status();
  return std::make_shared<const mdp::Mdp>(*std::move(m));
}

std::shared_ptr<const Plan> SolveSpec(const std::string& file) {
  auto automaton = testing::AutomatonOf(Read(file));
  EXPECT_TRUE(automaton.ok()) << automaton.status();
  auto plan = testing::SolveFromEverywhere(Robot(), *automaton);
  EXPECT_TRUE(plan.ok()) << plan.status();
  return *plan;
}

mdp::StateIndex At(const Plan& plan, int x, int y, int battery) {
  return *plan.model().FindState(std::vector<int32_t>{x, y, battery});
}

TEST(RunningExample, EveryClaimOfThePaperHolds) {
  const auto po1 = SolveSpec("po1.pref");
  const auto po2 = SolveSpec("po2.pref");
  const std::vector<testing::Claim> claims = testing::RunningExampleClaims(*po1, *po2);
  EXPECT_EQ(claims.size(), 19u);
  for (const testing::Claim& c : claims) EXPECT_TRUE(c.holds) << c.what;
}

TEST(RunningExample, TheExecutorExplainsThePo2Run) {
  const auto po2 = SolveSpec("po2.pref");
  Executor robot(po2, Mode::kAlmostSureOnly);
  absl::StatusOr<Decision> d = robot.Start(At(*po2, 2, 1, 4));
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->rule, Rule::kSasi);
  EXPECT_NE(std::find(d->actions.begin(), d->actions.end(), "north"), d->actions.end());
  EXPECT_EQ(po2->NodeName(d->mp.front()), "{A}");
  EXPECT_GE(d->possible, 2);
  // North lands on (2,3) with 3 units: an improvement (C is now sure), re-planned.
  d = robot.Observe(At(*po2, 2, 3, 3), "north");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_TRUE(d->improved);
  EXPECT_TRUE(d->replanned);
  EXPECT_EQ(d->rule, Rule::kSasi);
  EXPECT_EQ(po2->NodeName(d->mp.front()), "{B~C}");
  EXPECT_NE(d->explanation.find("improvement!"), std::string::npos) << d->explanation;
  // An observation the model rules out is refused, and the executor keeps its state.
  absl::StatusOr<Decision> bad = robot.Observe(At(*po2, 0, 0, 2), "north");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(bad.status().message().find("impossible observation"), std::string::npos);
  EXPECT_EQ(robot.last()->model_state, At(*po2, 2, 3, 3));
  EXPECT_EQ(robot.Observe(At(*po2, 2, 4, 2), "fly").status().code(),
            absl::StatusCode::kInvalidArgument);
  // Resynchronised elsewhere, it plans from there.
  d = robot.Resync(At(*po2, 2, 1, 4), robot.last()->automaton_state);
  EXPECT_TRUE(d.ok()) << d.status();
}

// "At least as good": with the almost-sure-only executor, (1) no run ever takes a
// worsening transition, (2) no run ends in a node strictly worse than the node the
// baseline secures, and (3) for every node W, the fraction of runs ending in W or in a
// node strictly better than W is at least the baseline's (up to 3 standard errors).
void AtLeastAsGoodAsTheBaseline(const std::string& spec, int x, int y, int battery) {
  SCOPED_TRACE(spec);
  const auto plan = SolveSpec(spec);
  SimulationOptions options;
  options.episodes = 2000;
  options.seed = 7;
  absl::StatusOr<SimulationResult> r = Simulate(plan, At(*plan, x, y, battery), options);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->opportunistic_worsening, 0u);
  const NodeRegions& regions = plan->regions();
  const int k = regions.num_nodes();
  ASSERT_NE(r->baseline_node, kNoLocalNode);
  for (int w = 0; w < k; ++w) {
    if (regions.Better(r->baseline_node, w)) {
      EXPECT_EQ(r->opportunistic[size_t(w)], 0u) << plan->NodeName(w);
    }
  }
  EXPECT_EQ(r->opportunistic[size_t(k)], 0u);  // always some node
  const double n = options.episodes;
  for (int w = 0; w < k; ++w) {
    double opp = 0, base = 0;
    for (int u = 0; u < k; ++u) {
      if (u == w || regions.Better(u, w)) {
        opp += double(r->opportunistic[size_t(u)]);
        base += double(r->baseline[size_t(u)]);
      }
    }
    EXPECT_GE(opp / n, base / n - 3 * 0.5 / std::sqrt(n)) << plan->NodeName(w);
  }
  EXPECT_GT(r->opportunistic_improvements, 0u);
}

TEST(RunningExample, OpportunismIsAtLeastAsGoodAsTheBaseline) {
  AtLeastAsGoodAsTheBaseline("po1.pref", 2, 1, 4);
  AtLeastAsGoodAsTheBaseline("po2.pref", 2, 1, 4);
}

}  // namespace
}  // namespace opportune::planning

namespace opportune::planning {
namespace {

// The picture shows what the executor does: every drawn decision is read back from the
// SVG and compared with a fresh executor's answer; arrows, obstacles and regions are
// all there.
TEST(RunningExample, ThePictureShowsTheExecutorsDecisions) {
  auto grid = mdp::ParseGridworld(Read("cleaning-robot.grid"));
  ASSERT_TRUE(grid.ok()) << grid.status();
  grid->obstacles.push_back(mdp::Cell{4, 4});  // one obstacle, to see it drawn
  auto model = std::make_shared<const mdp::Mdp>(*mdp::BuildGridworld(*grid));
  auto plan =
      testing::SolveFromEverywhere(model, *testing::AutomatonOf(Read("po1.pref")));
  ASSERT_TRUE(plan.ok()) << plan.status();
  for (const Mode mode : {Mode::kAlmostSureOnly, Mode::kAllowPositive}) {
    PictureOptions options;
    options.plan = *plan;
    options.battery = 2;
    options.mode = mode;
    absl::StatusOr<std::string> svg = GridworldSvg(*grid, options);
    ASSERT_TRUE(svg.ok()) << svg.status();
    size_t pushes = 0;
    for (const auto& sc : grid->stochastic) pushes += sc.pushes.size();
    auto count = [&](const std::string& what) {
      size_t n = 0;
      for (size_t at = svg->find(what); at != std::string::npos;
           at = svg->find(what, at + 1))
        ++n;
      return n;
    };
    EXPECT_EQ(count("class=\"push\""), pushes);
    EXPECT_EQ(count("class=\"obstacle\""), 1u);
    EXPECT_EQ(count("class=\"region\""), 6u);
    EXPECT_EQ(count("class=\"start\""), 1u);
    // <g class="decision" data-cell="x,y" data-action="..." data-rule="...">
    auto attribute = [&](size_t from, const std::string& name) {
      const size_t start = svg->find(name + "=\"", from) + name.size() + 2;
      return svg->substr(start, svg->find('"', start) - start);
    };
    size_t decisions = 0;
    for (size_t at = svg->find("class=\"decision\""); at != std::string::npos;
         at = svg->find("class=\"decision\"", at + 1)) {
      const std::string cell = attribute(at, "data-cell");
      const int x = std::stoi(cell.substr(0, cell.find(',')));
      const int y = std::stoi(cell.substr(cell.find(',') + 1));
      Executor executor(*plan, mode);
      absl::StatusOr<Decision> d = executor.Start(At(**plan, x, y, 2));
      ASSERT_TRUE(d.ok()) << d.status();
      EXPECT_EQ(attribute(at, "data-action"), d->action) << cell;
      EXPECT_EQ(attribute(at, "data-rule"), RuleName(d->rule)) << cell;
      ++decisions;
    }
    EXPECT_EQ(decisions, 24u);  // every free cell
    // At (2,1) with 2 units SASI is undefined: SPI when allowed, the fallback if not.
    const bool spi =
        svg->find("data-cell=\"2,1\" data-action=\"north\" data-rule=\"SPI\"") !=
        std::string::npos;
    EXPECT_EQ(spi, mode == Mode::kAllowPositive);
  }
}

}  // namespace
}  // namespace opportune::planning
