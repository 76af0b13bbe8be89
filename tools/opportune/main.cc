// `opportune`: the command-line tool. Thin over the core library; one function per
// subcommand.
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <memory>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/automata/dfa_export.h"
#include "core/automata/translate.h"
#include "core/mdp/json_format.h"
#include "core/mdp/model_files.h"
#include "core/mdp/prism_explicit.h"
#include "core/planning/qualitative.h"
#include "core/preferences/preference_automaton.h"
#include "core/preferences/preference_export.h"
#include "core/util/text_file.h"
#include "tools/opportune/cli_util.h"
#include "tools/opportune/graphviz.h"
#include "tools/opportune/plan_commands.h"
#include "tools/opportune/remote_commands.h"

namespace {

struct DfaArgs {
  std::string formula;
  std::string file;
  std::string format = "summary";
  std::string output;
};

using opportune::cli::Fail;

int RunDfa(const DfaArgs& args) {
  std::string text = args.formula;
  if (!args.file.empty()) {
    if (absl::Status s = opportune::ReadTextFile(args.file, text); !s.ok()) {
      return Fail("dfa", s);
    }
  }
  absl::StatusOr<opportune::automata::Dfa> dfa =
      opportune::automata::TranslateScLtl(text);
  if (!dfa.ok()) {
    return Fail("dfa", dfa.status());
  }
  std::string rendered;
  if (args.format == "hoa") rendered = opportune::automata::ToHoa(*dfa);
  if (args.format == "dot") rendered = opportune::automata::ToDot(*dfa);
  if (args.format == "json") rendered = opportune::automata::ToJson(*dfa);
  if (args.format == "summary") rendered = opportune::automata::ToSummary(*dfa);
  if (absl::Status s = opportune::WriteTextFile(args.output, rendered); !s.ok()) {
    return Fail("dfa", s);
  }
  return 0;
}

struct PrefArgs {
  std::string file;
  std::string format = "summary";
  std::string output;
  std::string svg;
};

int RunPref(const PrefArgs& args) {
  namespace pref = opportune::preferences;
  auto fail = [](const absl::Status& s) { return Fail("pref", s); };
  std::string text;
  if (absl::Status s = opportune::ReadTextFile(args.file, text); !s.ok()) return fail(s);
  absl::StatusOr<pref::Specification> spec = pref::ParseSpecification(text, args.file);
  if (!spec.ok()) return fail(spec.status());
  absl::StatusOr<pref::PreferenceOrder> order = pref::BuildPreferenceOrder(*spec);
  if (!order.ok()) return fail(order.status());
  absl::StatusOr<std::shared_ptr<const pref::PreferenceAutomaton>> automaton =
      pref::PreferenceAutomaton::Build(
          std::make_shared<const pref::PreferenceOrder>(*std::move(order)));
  if (!automaton.ok()) return fail(automaton.status());
  absl::StatusOr<pref::PreferenceView> view = pref::ViewPreference(**automaton);
  if (!view.ok()) {
    return fail(absl::Status(
        view.status().code(),
        absl::StrCat(view.status().message(),
                     "; the planner expands the automaton lazily over the labels a model "
                     "uses, so such specifications still plan")));
  }
  pref::PreferenceFormat format = pref::PreferenceFormat::kSummary;
  if (args.format == "dot") format = pref::PreferenceFormat::kAutomatonDot;
  if (args.format == "graph") format = pref::PreferenceFormat::kGraphDot;
  if (args.format == "json") format = pref::PreferenceFormat::kJson;
  const std::string rendered = pref::Render(*view, format);
  if (absl::Status s = opportune::WriteTextFile(args.output, rendered); !s.ok())
    return fail(s);
  if (!args.svg.empty()) {
    const std::string dot_file = args.svg + ".dot";
    if (absl::Status s = opportune::WriteTextFile(
            dot_file, pref::Render(*view, pref::PreferenceFormat::kGraphDot));
        !s.ok())
      return fail(s);
    if (absl::Status s = opportune::cli::RenderSvg(dot_file, args.svg); !s.ok())
      return fail(s);
    std::remove(dot_file.c_str());
  }
  return 0;
}

// The model options shared by every subcommand that reads a model.
void AddModelOptions(CLI::App* cmd, opportune::mdp::ModelFiles& files) {
  cmd->add_option("--lab", files.lab, "PRISM label file (.lab or .lab.xz)");
  opportune::cli::AddMemoryBudgetOption(cmd, files);
  cmd->add_option("--sta", files.sta,
                  "PRISM state file (.sta): names states by their variables");
}

struct MdpArgs {
  opportune::mdp::ModelFiles files;
  std::string to;
  std::string output;
};

int RunMdp(const MdpArgs& args) {
  absl::StatusOr<opportune::mdp::Mdp> m = opportune::mdp::LoadModelFiles(args.files);
  if (!m.ok()) {
    return Fail("mdp", m.status());
  }
  std::string out;
  if (args.to == "json") {
    out = opportune::mdp::MdpToJson(*m);
  } else if (args.to == "prism") {
    if (args.output.empty() || args.output == "-") {
      return Fail("mdp", absl::InvalidArgumentError(
                             "--to prism writes three files: give -o BASE for "
                             "BASE.tra, BASE.lab and BASE.sta"));
    }
    const opportune::mdp::PrismFiles files = opportune::mdp::MdpToPrismExplicit(*m);
    for (const auto& [ext, text] :
         {std::pair{".tra", &files.tra}, std::pair{".lab", &files.lab},
          std::pair{".sta", &files.sta}}) {
      if (text->empty()) continue;
      if (absl::Status s = opportune::WriteTextFile(args.output + ext, *text); !s.ok()) {
        return Fail("mdp", s);
      }
    }
    return 0;
  } else {
    out = "states:       " + std::to_string(m->num_states()) +
          "\nchoices:      " + std::to_string(m->num_choices()) +
          "\ntransitions:  " + std::to_string(m->num_transitions()) +
          "\ninitial:      " + std::to_string(m->initial_states().size()) +
          " state(s)\nvariables:    " +
          (m->variables().empty() ? "none" : absl::StrJoin(m->variables(), ", ")) +
          "\npropositions:\n";
    for (size_t p = 0; p < m->propositions().size(); ++p) {
      size_t count = 0;
      for (opportune::mdp::StateIndex s = 0; s < m->num_states(); ++s) {
        count += ((m->label(s) >> p) & 1) != 0 ? 1 : 0;
      }
      out += "  " + m->propositions()[p] + ": " + std::to_string(count) + " states\n";
    }
  }
  if (absl::Status s = opportune::WriteTextFile(args.output, out); !s.ok()) {
    return Fail("mdp", s);
  }
  return 0;
}

struct ReachArgs {
  opportune::mdp::ModelFiles files;
  std::string target;
  std::string avoid;
  bool positive = false;
  std::string states_file;
};

int RunReach(const ReachArgs& args) {
  namespace planning = opportune::planning;
  auto fail = [](const absl::Status& s) { return Fail("reach", s); };
  absl::Time t = absl::Now();
  auto phase = [&t](const char* name) {
    const absl::Time now = absl::Now();
    std::cout << "  " << name << ": " << absl::ToDoubleMilliseconds(now - t) << " ms\n";
    t = now;
  };
  std::cout << "phases:\n";
  absl::StatusOr<opportune::mdp::Mdp> m = opportune::mdp::LoadModelFiles(args.files);
  if (!m.ok()) return fail(m.status());
  phase("load");
  auto label_set = [&](const std::string& name) -> absl::StatusOr<opportune::Bitset> {
    const int p = m->proposition_index(name);
    if (p < 0) {
      return absl::InvalidArgumentError("the model has no label `" + name + "`");
    }
    opportune::Bitset set(m->num_states());
    for (opportune::mdp::StateIndex s = 0; s < m->num_states(); ++s) {
      if (((m->label(s) >> p) & 1) != 0) set.Set(s);
    }
    return set;
  };
  absl::StatusOr<opportune::Bitset> target = label_set(args.target);
  if (!target.ok()) return fail(target.status());
  absl::StatusOr<opportune::Bitset> avoid =
      args.avoid.empty() ? opportune::Bitset(m->num_states()) : label_set(args.avoid);
  if (!avoid.ok()) return fail(avoid.status());
  const planning::Predecessors pred(*m);
  phase("predecessors");
  const planning::ReachabilityQuery q{&*target, args.avoid.empty() ? nullptr : &*avoid,
                                      nullptr};
  const planning::ReachabilityResult r = args.positive
                                             ? planning::PositiveRegion(*m, pred, q)
                                             : planning::AlmostSureRegion(*m, pred, q);
  phase(args.positive ? "positive region" : "almost-sure region");
  size_t initial_in = 0;
  for (opportune::mdp::StateIndex s : m->initial_states())
    initial_in += r.region.Test(s) ? 1 : 0;
  std::cout << "model: " << m->num_states() << " states, " << m->num_choices()
            << " choices, " << m->num_transitions() << " transitions\n"
            << (args.positive ? "Pmax > 0" : "Pmax = 1") << " for "
            << (args.avoid.empty() ? "" : "!" + args.avoid + " U ") << args.target << ": "
            << r.region.Count() << " states (" << initial_in << " of "
            << m->initial_states().size() << " initial)";
  if (!args.positive) std::cout << ", " << r.rounds << " rounds";
  std::cout << "\n";
  if (!args.states_file.empty()) {
    std::string out;
    for (opportune::mdp::StateIndex s = 0; s < m->num_states(); ++s) {
      if (r.region.Test(s)) out += std::to_string(s) + "\n";
    }
    if (absl::Status s = opportune::WriteTextFile(args.states_file, out); !s.ok())
      return fail(s);
  }
  return 0;
}

int Main(int argc, char** argv) {
  CLI::App app{
      "opportune: opportunistic planning for robot fleets with preferences over\n"
      "temporal-logic outcomes (scLTL). Run `opportune SUBCOMMAND --help` for details."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "opportune " OPPORTUNE_VERSION);

  DfaArgs dfa_args;
  CLI::App* dfa = app.add_subcommand(
      "dfa",
      "Translate an scLTL formula into the minimal complete DFA of its good prefixes\n"
      "(the finite prefixes all of whose infinite extensions satisfy the formula).");
  dfa->footer(
      "Formula syntax (docs/formulas.md): propositions (a, door_open, \"F\"), true, "
      "false,\n"
      "!, &, |, ->, <->, X (next), F (eventually), G (always), U (until), R (release).\n"
      "Binding, tightest first: ! X F G, then U R (right-assoc.), &, |, -> (right), "
      "<->.\n"
      "After negations are pushed to the propositions, G and R must not remain.\n\n"
      "Examples:\n"
      "  opportune dfa 'F a & F b'\n"
      "  opportune dfa '!(b | c) U a' --format hoa\n"
      "  opportune dfa --file goal.ltl --format dot -o goal.dot && dot -Tsvg goal.dot\n\n"
      "Exit status: 0 on success, 2 when the formula or a file is rejected (the message\n"
      "gives line, column and what was expected), 1 for bad command-line usage.");
  dfa->add_option("formula", dfa_args.formula,
                  "The scLTL formula (quote it for the shell)");
  dfa->add_option("-f,--file", dfa_args.file,
                  "Read the formula from FILE ('-' for stdin)");
  dfa->add_option("--format", dfa_args.format,
                  "Output: summary (default, for people), hoa (HOA v1, e.g. for Spot's "
                  "autfilt), dot (Graphviz), json")
      ->check(CLI::IsMember({"summary", "hoa", "dot", "json"}));
  dfa->add_option("-o,--output", dfa_args.output, "Write to FILE instead of stdout");
  dfa->callback([&] {
    if (dfa_args.formula.empty() == dfa_args.file.empty()) {
      throw CLI::ValidationError("give exactly one of FORMULA or --file");
    }
  });

  PrefArgs pref_args;
  CLI::App* pref = app.add_subcommand(
      "pref",
      "Read a preference specification, check it, and build its preference automaton:\n"
      "outcomes, the closed strict preference, the MP classes (preference-graph nodes)\n"
      "and the automaton before and after minimization.");
  pref->footer(
      "Specification format (docs/preferences.md):\n"
      "  outcome A = F a          # a named outcome and its scLTL formula\n"
      "  B > A                    # strictly preferred; also >=, ~ (indifferent),\n"
      "  B <> E                   #   <> or || (incomparable); chains: D > B > A\n"
      "  completion = minimal     # or incomparable, none: the 'nothing satisfied' "
      "class\n"
      "The authors' format (prefscltl N, N formulas, lines 'op, i, j') is read too.\n\n"
      "Examples:\n"
      "  opportune pref examples/po1.pref\n"
      "  opportune pref examples/po2.pref --format graph | dot -Tpng > po2.png\n"
      "  opportune pref examples/po2.pref --svg po2-graph.svg\n\n"
      "The full automaton is expanded over all 2^|AP| letters when that fits 2^27\n"
      "transitions; larger specifications are only expanded lazily by the planner.\n"
      "Exit status: 0 on success, 2 when the specification is rejected (with file, "
      "line,\n"
      "column and the outcomes involved), 1 for bad command-line usage.");
  pref->add_option("file", pref_args.file, "The specification file ('-' for stdin)")
      ->required();
  pref->add_option("--format", pref_args.format,
                   "Output: summary (default), dot (the minimized automaton), graph (the "
                   "preference graph as DOT), json (everything)")
      ->check(CLI::IsMember({"summary", "dot", "graph", "json"}));
  pref->add_option("-o,--output", pref_args.output, "Write to FILE instead of stdout");
  pref->add_option("--svg", pref_args.svg,
                   "Also render the preference graph to this SVG file (needs Graphviz)");

  MdpArgs mdp_args;
  CLI::App* mdp_cmd = app.add_subcommand(
      "mdp",
      "Read a labeled MDP (JSON, a gridworld config, or PRISM's explicit export),\n"
      "validate it, print a summary or convert it.");
  mdp_cmd->footer(
      "Examples:\n"
      "  opportune mdp model.json\n"
      "  opportune mdp examples/cleaning-robot.grid --to json -o robot.json\n"
      "  opportune mdp zc.tra.xz --lab zc.lab --to json -o zc.json\n"
      "  opportune mdp robot.json --to prism -o robot   # robot.tra, .lab, .sta\n"
      "The formats are described in docs/formats.md.");
  mdp_cmd
      ->add_option("model", mdp_args.files.model,
                   "A .json model, a .grid gridworld or a PRISM .tra[.xz] file")
      ->required();
  AddModelOptions(mdp_cmd, mdp_args.files);
  mdp_cmd->add_option("--to", mdp_args.to, "Convert: json, prism")
      ->check(CLI::IsMember({"json", "prism"}));
  mdp_cmd->add_option("-o,--output", mdp_args.output, "Write to FILE instead of stdout");

  ReachArgs reach_args;
  CLI::App* reach = app.add_subcommand(
      "reach",
      "Qualitative reachability on a model (.json, .grid, or PRISM's -exportmodel .tra\n"
      "and .lab, optionally .xz-compressed): the almost-sure region (Pmax = 1, default) "
      "or\n"
      "the positive region (Pmax > 0) of reaching a labeled target, optionally avoiding "
      "a\n"
      "labeled set (!avoid U target).");
  reach->footer(
      "Example:\n"
      "  opportune reach --tra csma.tra.xz --lab csma.lab --target target --avoid avoid\n"
      "Prints the time of each phase and the region's size; --states writes the "
      "region's\n"
      "state indices (the model's own numbering, one a line) for comparison with PRISM.");
  reach
      ->add_option("--tra,--model", reach_args.files.model,
                   "The model: .json, .grid, or PRISM's .tra (.tra.xz) with --lab")
      ->required();
  AddModelOptions(reach, reach_args.files);
  reach->add_option("--target", reach_args.target, "Label of the target states")
      ->required();
  reach->add_option("--avoid", reach_args.avoid, "Label of states to avoid (optional)");
  reach->add_flag("--positive", reach_args.positive,
                  "Positive region instead of almost-sure");
  reach->add_option("--states", reach_args.states_file,
                    "Write the region's states to FILE");

  opportune::cli::PlanArgs plan_args;
  CLI::App* plan_cmd = opportune::cli::AddPlanCommand(app, plan_args);
  opportune::cli::PlanArgs simulate_args;
  CLI::App* simulate_cmd = opportune::cli::AddSimulateCommand(app, simulate_args);
  opportune::cli::PlanArgs draw_args;
  CLI::App* draw_cmd = opportune::cli::AddDrawCommand(app, draw_args);
  opportune::cli::RemoteCommands remote(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11 prints the message (or the help); its own codes (105, 106, ...) are not
    // ours: a usage error exits with 1, as documented, and --help with 0.
    return app.exit(e) == 0 ? 0 : 1;
  }
  if (dfa->parsed()) return RunDfa(dfa_args);
  if (pref->parsed()) return RunPref(pref_args);
  if (reach->parsed()) return RunReach(reach_args);
  if (mdp_cmd->parsed()) return RunMdp(mdp_args);
  if (plan_cmd->parsed()) return opportune::cli::RunPlan(plan_args);
  if (simulate_cmd->parsed()) return opportune::cli::RunSimulate(simulate_args);
  if (draw_cmd->parsed()) return opportune::cli::RunDraw(draw_args);
  if (const int status = remote.Run(); status >= 0) return status;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // The library reports errors as statuses; an exception here is an allocation failure
  // or a bug, and gets a message instead of an abort.
  try {
    return Main(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "opportune: internal error: " << e.what() << "\n";
    return 1;
  }
}
