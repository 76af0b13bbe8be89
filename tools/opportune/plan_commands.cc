#include "tools/opportune/plan_commands.h"

#include <iostream>
#include <memory>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/mdp/gridworld.h"
#include "core/planning/executor.h"
#include "core/planning/gridworld_picture.h"
#include "core/planning/plan.h"
#include "core/planning/simulation.h"
#include "core/preferences/preference_automaton.h"
#include "core/util/outward_decimal.h"
#include "core/util/text_file.h"
#include "tools/opportune/cli_util.h"

namespace opportune::cli {
namespace {

struct Problem {
  std::shared_ptr<const planning::Plan> plan;
  std::vector<mdp::StateIndex> starts;
};

absl::StatusOr<Problem> Load(const PlanArgs& args) {
  absl::StatusOr<mdp::Mdp> m = mdp::LoadModelFiles(args.files);
  if (!m.ok()) return m.status();
  auto model = std::make_shared<const mdp::Mdp>(*std::move(m));
  std::string text;
  if (absl::Status s = ReadTextFile(args.spec, text); !s.ok()) return s;
  auto automaton = preferences::CompileSpecification(text, args.spec);
  if (!automaton.ok()) return automaton.status();
  Problem p;
  for (const std::string& s : args.states) {
    absl::StatusOr<mdp::StateIndex> state = mdp::ParseState(*model, s);
    if (!state.ok()) return state.status();
    p.starts.push_back(*state);
  }
  if (p.starts.empty()) p.starts = model->initial_states();
  planning::SolveOptions options;
  options.starts = p.starts;
  options.improvement_probabilities =
      args.probabilities || args.opportunism == "max-probability";
  options.node_probabilities = args.probabilities;
  options.max_solve_bytes = args.solve_memory_mb << 20;
  absl::StatusOr<std::shared_ptr<const planning::Plan>> plan =
      planning::Plan::Solve(model, *automaton, options);
  if (!plan.ok()) return plan.status();
  p.plan = *plan;
  return p;
}

void PrintSizes(const planning::Plan& plan) {
  std::cout << "model: " << plan.model().num_states() << " states, "
            << plan.model().num_transitions()
            << " transitions; product: " << plan.product().num_states() << " states, "
            << plan.product().num_transitions() << " transitions; "
            << plan.regions().num_nodes() << " preference nodes\nphases:";
  for (const planning::PhaseTime& p : plan.phases()) {
    std::cout << absl::StrFormat(" %s %.1f ms;", p.phase, p.seconds * 1e3);
  }
  std::cout << "\n";
}

std::string Names(const planning::Plan& plan, const std::vector<int>& nodes) {
  std::vector<std::string> names;
  names.reserve(nodes.size());
  for (int n : nodes) names.push_back(plan.NodeName(n));
  return absl::StrCat("[", absl::StrJoin(names, ", "), "]");
}

planning::Mode ModeOf(const PlanArgs& args) {
  if (args.opportunism == "max-probability") return planning::Mode::kMaxProbability;
  return args.positive ? planning::Mode::kAllowPositive : planning::Mode::kAlmostSureOnly;
}

void AddOpportunism(CLI::App* cmd, PlanArgs& args) {
  cmd->add_option(
         "--opportunism", args.opportunism,
         "qualitative (SASI, else SPI with --positive) or max-probability (SASI, "
         "else the SPI action with the best probability of an improvement)")
      ->check(CLI::IsMember({"qualitative", "max-probability"}));
}

// --solve-memory-mb for a command that solves.
void AddSolveMemoryOption(CLI::App* cmd, PlanArgs& args) {
  cmd->add_option("--solve-memory-mb", args.solve_memory_mb,
                  "Memory the solve may take at its peak, checked once the product is "
                  "built (per-node results grow with the preference's nodes)")
      ->capture_default_str()
      ->check(CLI::Range(uint64_t{1}, uint64_t{1} << 24));
}

}  // namespace

CLI::App* RegisterPlan(CLI::App& app, PlanArgs& args) {
  CLI::App* cmd = app.add_subcommand(
      "plan",
      "Plan opportunistically offline: build the product of a model with a preference\n"
      "specification, solve every preference node, the improvement MDP (SPI, SASI) and\n"
      "the improvement ranks, and answer for the given states.");
  cmd->footer(
      "Example:\n"
      "  opportune plan examples/cleaning-robot.grid --spec examples/po1.pref \\\n"
      "      --state x=2,y=1,battery=4 --state 2,1,2\n"
      "Each answer gives the rule (SASI, SPI, almost-sure fallback, no winning action),\n"
      "the actions that keep its guarantee, the canonical one, MP(Z_v), the nodes aimed\n"
      "at and the improvements guaranteed / possible in sequence.");
  cmd->add_option("model", args.files.model, "A .json, .grid or PRISM .tra model")
      ->required();
  cmd->add_option("--lab", args.files.lab, "PRISM label file");
  cmd->add_option("--sta", args.files.sta, "PRISM state file");
  AddMemoryBudgetOption(cmd, args.files);
  cmd->add_option("--spec", args.spec, "Preference specification (docs/preferences.md)")
      ->required();
  cmd->add_option("--state", args.states,
                  "A state to answer for: x=2,y=1,battery=4, 2,1,4 or an index "
                  "(repeatable; default: the model's initial states)");
  cmd->add_flag("--positive", args.positive,
                "Allow positive-probability improvement (SPI) when SASI is undefined");
  AddSolveMemoryOption(cmd, args);
  AddOpportunism(cmd, args);
  cmd->add_flag("--probabilities", args.probabilities,
                "Print p*, the best probability of an improvement (certified to 1e-6), "
                "and p*_W, the best probability of securing each better node W");
  return cmd;
}

CLI::App* RegisterSimulate(CLI::App& app, PlanArgs& args) {
  CLI::App* cmd = app.add_subcommand(
      "simulate",
      "Run seeded episodes of the opportunistic executor from a state and report the\n"
      "distribution of final preference nodes next to a non-opportunistic baseline\n"
      "(the almost-sure strategy of the best node securable at the start, never\n"
      "re-planned).");
  cmd->add_option("model", args.files.model, "A .json, .grid or PRISM .tra model")
      ->required();
  cmd->add_option("--lab", args.files.lab, "PRISM label file");
  cmd->add_option("--sta", args.files.sta, "PRISM state file");
  AddMemoryBudgetOption(cmd, args.files);
  AddSolveMemoryOption(cmd, args);
  cmd->add_option("--spec", args.spec, "Preference specification")->required();
  cmd->add_option("--state", args.states, "The start state (default: the first initial)");
  cmd->add_flag("--positive", args.positive, "Allow SPI when SASI is undefined");
  cmd->add_option("--opportunism", args.opportunism,
                  "qualitative, or max-probability: then three policies side by side "
                  "(baseline, qualitative with SPI, max-probability)")
      ->check(CLI::IsMember({"qualitative", "max-probability"}));
  cmd->add_option("--episodes", args.episodes, "Episodes (default 1000)")
      ->check(CLI::Range(1, 10000000));
  cmd->add_option("--steps", args.steps, "Steps per episode at most (default 100)")
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--seed", args.seed, "Random seed (default 1)");
  return cmd;
}

CLI::App* RegisterDraw(CLI::App& app, PlanArgs& args) {
  CLI::App* cmd = app.add_subcommand(
      "draw",
      "Draw a gridworld as SVG: obstacles, stochastic cells' arrows, regions, starts;\n"
      "with --spec, also the executor's action from every cell for a battery level.");
  cmd->footer(
      "Example:\n"
      "  opportune draw examples/cleaning-robot.grid --spec examples/po1.pref --battery "
      "4 "
      "\\\n      -o po1-4.svg");
  cmd->add_option("grid", args.files.model, "A .grid gridworld config")->required();
  cmd->add_option("--spec", args.spec, "Preference specification: draw the decisions");
  AddSolveMemoryOption(cmd, args);
  cmd->add_option("--battery", args.battery,
                  "Battery level for the decisions (default: full)");
  cmd->add_flag("--positive", args.positive, "Allow SPI when SASI is undefined");
  cmd->add_option("-o,--output", args.output, "Write to FILE instead of stdout");
  return cmd;
}

int RunDraw(const PlanArgs& args) {
  auto fail = [](const absl::Status& s) { return Fail("draw", s); };
  std::string text;
  if (absl::Status s = ReadTextFile(args.files.model, text); !s.ok()) return fail(s);
  absl::StatusOr<mdp::GridworldSpec> grid = mdp::ParseGridworld(text, args.files.model);
  if (!grid.ok()) return fail(grid.status());
  planning::PictureOptions options;
  options.title = args.files.model.substr(args.files.model.rfind('/') + 1);
  options.battery = args.battery < 0 ? grid->battery_capacity : args.battery;
  options.mode =
      args.positive ? planning::Mode::kAllowPositive : planning::Mode::kAlmostSureOnly;
  if (!args.spec.empty()) {
    absl::StatusOr<mdp::Mdp> m = mdp::BuildGridworld(*grid);
    if (!m.ok()) return fail(m.status());
    auto model = std::make_shared<const mdp::Mdp>(*std::move(m));
    std::string spec_text;
    if (absl::Status s = ReadTextFile(args.spec, spec_text); !s.ok()) return fail(s);
    auto automaton = preferences::CompileSpecification(spec_text, args.spec);
    if (!automaton.ok()) return fail(automaton.status());
    planning::SolveOptions solve;
    for (mdp::StateIndex s = 0; s < model->num_states(); ++s) solve.starts.push_back(s);
    solve.max_solve_bytes = args.solve_memory_mb << 20;
    absl::StatusOr<std::shared_ptr<const planning::Plan>> plan =
        planning::Plan::Solve(model, *automaton, solve);
    if (!plan.ok()) return fail(plan.status());
    options.plan = *plan;
    auto base = [](const std::string& path) { return path.substr(path.rfind('/') + 1); };
    options.title = absl::StrCat(base(args.files.model), " with ", base(args.spec), ", ",
                                 options.battery, " units");
  }
  absl::StatusOr<std::string> svg = planning::GridworldSvg(*grid, options);
  if (!svg.ok()) return fail(svg.status());
  if (absl::Status s = WriteTextFile(args.output, *svg); !s.ok()) return fail(s);
  return 0;
}

int RunPlan(const PlanArgs& args) {
  absl::StatusOr<Problem> p = Load(args);
  if (!p.ok()) return Fail("plan", p.status());
  const planning::Plan& plan = *p->plan;
  PrintSizes(plan);
  for (mdp::StateIndex s : p->starts) {
    planning::Executor executor(p->plan, ModeOf(args));
    absl::StatusOr<planning::Decision> d = executor.Start(s);
    if (!d.ok()) return Fail("plan", d.status());
    // The first label is read at the start, so a start cell inside a region already
    // satisfies what that region's outcomes ask.
    const bool satisfied =
        d->node != planning::kNoLocalNode &&
        !plan.automaton().node(plan.regions().nodes[size_t(d->node)]).IsBottom();
    std::cout << "\nat " << plan.model().StateName(s)
              << (satisfied
                      ? absl::StrCat(" (satisfied at the start: ", plan.NodeName(d->node),
                                     ")")
                      : std::string(" (nothing satisfied yet)"))
              << ":\n"
              << "  rule:        " << planning::RuleName(d->rule) << "\n"
              << "  do:          " << d->action
              << "   (allowed: " << absl::StrJoin(d->actions, ", ") << ")\n"
              << "  secured now: " << Names(plan, d->mp) << "\n";
    if (d->aim != planning::kNoLocalNode) {
      std::cout << "  aims at:     " << plan.NodeName(d->aim) << "\n";
    }
    if (!d->improvement_targets.empty()) {  // as the service's improvement_targets
      std::cout << (d->aim != planning::kNoLocalNode ? "  may improve: one of "
                                                     : "  improves to: one of ")
                << Names(plan, d->improvement_targets) << "\n";
    }
    std::cout << "  improvements in sequence: " << d->guaranteed << " guaranteed, "
              << d->possible << " possible\n";
    if (args.probabilities) {
      const planning::MaxReachabilityResult& best = *plan.improvement_probability();
      const planning::StateIndex v = d->product_state;
      std::cout << "  p*:          " << RoundDown(best.lo[v]) << " (in "
                << OutwardInterval(best.lo[v], best.hi[v]) << ")\n";
      std::vector<std::string> per_node;
      for (int w : d->improvement_targets) {
        const planning::MaxReachabilityResult& node =
            (*plan.node_probabilities())[size_t(w)];
        per_node.push_back(absl::StrCat(plan.NodeName(w), " in ",
                                        OutwardInterval(node.lo[v], node.hi[v])));
      }
      if (!per_node.empty()) {
        std::cout << "  p*_W:        " << absl::StrJoin(per_node, ", ") << "\n";
      }
    }
    std::cout << "  why:         " << d->explanation << "\n";
  }
  return 0;
}

// Baseline, qualitative (SASI, else SPI) and max-probability side by side, on the
// same seed: the final nodes and the frequency of at least one improvement.
int SimulateThreePolicies(const PlanArgs& args, const Problem& p,
                          planning::SimulationOptions options) {
  const planning::Plan& plan = *p.plan;
  options.mode = planning::Mode::kAllowPositive;
  absl::StatusOr<planning::SimulationResult> qualitative =
      planning::Simulate(p.plan, p.starts.front(), options);
  if (!qualitative.ok()) return Fail("simulate", qualitative.status());
  options.mode = planning::Mode::kMaxProbability;
  absl::StatusOr<planning::SimulationResult> best =
      planning::Simulate(p.plan, p.starts.front(), options);
  if (!best.ok()) return Fail("simulate", best.status());
  const planning::StateIndex v0 = plan.StartState(p.starts.front()).value();
  std::cout << "\n"
            << args.episodes << " episodes per policy from "
            << plan.model().StateName(p.starts.front()) << " (seed " << args.seed
            << "); p* in "
            << OutwardInterval(plan.improvement_probability()->lo[v0],
                               plan.improvement_probability()->hi[v0])
            << "\n";
  std::cout << absl::StrFormat("  %-28s %10s %12s %16s\n", "final node", "baseline",
                               "qualitative", "max-probability");
  const int k = plan.regions().num_nodes();
  auto percent = [&](size_t count) { return 100.0 * double(count) / args.episodes; };
  for (int n = 0; n <= k; ++n) {
    const size_t b = qualitative->baseline[size_t(n)];
    const size_t q = qualitative->opportunistic[size_t(n)];
    const size_t m = best->opportunistic[size_t(n)];
    if (b == 0 && q == 0 && m == 0) continue;
    std::cout << absl::StrFormat("  %-28s %9.1f%% %11.1f%% %15.1f%%\n",
                                 n == k ? "no node" : plan.NodeName(n), percent(b),
                                 percent(q), percent(m));
  }
  std::cout << absl::StrFormat("  %-28s %10s %11.1f%% %15.1f%%\n",
                               "at least one improvement", "-",
                               percent(qualitative->opportunistic_improved_episodes),
                               percent(best->opportunistic_improved_episodes));
  return 0;
}

int RunSimulate(const PlanArgs& args) {
  if (args.states.size() > 1) {
    return Fail("simulate", absl::InvalidArgumentError("give one --state to start from"));
  }
  absl::StatusOr<Problem> p = Load(args);
  if (!p.ok()) return Fail("simulate", p.status());
  const planning::Plan& plan = *p->plan;
  PrintSizes(plan);
  planning::SimulationOptions options;
  options.episodes = args.episodes;
  options.max_steps = args.steps;
  options.seed = args.seed;
  if (args.opportunism == "max-probability")
    return SimulateThreePolicies(args, *p, options);
  options.mode = ModeOf(args);
  absl::StatusOr<planning::SimulationResult> r =
      planning::Simulate(p->plan, p->starts.front(), options);
  if (!r.ok()) return Fail("simulate", r.status());
  std::cout << "\n"
            << args.episodes << " episodes from "
            << plan.model().StateName(p->starts.front()) << " (seed " << args.seed
            << "); the baseline secures "
            << (r->baseline_node == planning::kNoLocalNode
                    ? "nothing"
                    : plan.NodeName(r->baseline_node))
            << "\n";
  std::cout << absl::StrFormat("  %-28s %14s %10s\n", "final node", "opportunistic",
                               "baseline");
  const int k = plan.regions().num_nodes();
  for (int n = 0; n <= k; ++n) {
    const size_t o = r->opportunistic[size_t(n)];
    const size_t b = r->baseline[size_t(n)];
    if (o == 0 && b == 0) continue;
    std::cout << absl::StrFormat(
        "  %-28s %13.1f%% %9.1f%%\n", n == k ? "no node" : plan.NodeName(n),
        100.0 * double(o) / args.episodes, 100.0 * double(b) / args.episodes);
  }
  std::cout << "  improvements taken: " << r->opportunistic_improvements
            << ", worsening transitions: " << r->opportunistic_worsening << "\n";
  return 0;
}

Subcommand AddPlanCommand(CLI::App& app) {
  auto args = std::make_shared<PlanArgs>();
  return {RegisterPlan(app, *args), [args] { return RunPlan(*args); }};
}

Subcommand AddSimulateCommand(CLI::App& app) {
  auto args = std::make_shared<PlanArgs>();
  return {RegisterSimulate(app, *args), [args] { return RunSimulate(*args); }};
}

Subcommand AddDrawCommand(CLI::App& app) {
  auto args = std::make_shared<PlanArgs>();
  return {RegisterDraw(app, *args), [args] { return RunDraw(*args); }};
}

}  // namespace opportune::cli
