// `opportune`: the command-line tool. Thin over the core library; one function per
// subcommand.
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <iostream>
#include <iterator>
#include <memory>
#include <sstream>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "core/automata/dfa_export.h"
#include "core/automata/translate.h"
#include "core/preferences/preference_automaton.h"
#include "core/preferences/preference_export.h"

namespace {

constexpr int kExitInputError = 2;

struct DfaArgs {
  std::string formula;
  std::string file;
  std::string format = "summary";
  std::string output;
};

absl::Status ReadAll(const std::string& path, std::string& out) {
  if (path == "-") {
    out.assign(std::istreambuf_iterator<char>(std::cin),
               std::istreambuf_iterator<char>());
    return absl::OkStatus();
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError("cannot open `" + path + "` for reading");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  out = buffer.str();
  return absl::OkStatus();
}

absl::Status WriteAll(const std::string& path, const std::string& text) {
  if (path.empty() || path == "-") {
    std::cout << text;
    return std::cout ? absl::OkStatus() : absl::DataLossError("cannot write to stdout");
  }
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out) return absl::PermissionDeniedError("cannot write `" + path + "`");
  return absl::OkStatus();
}

int RunDfa(const DfaArgs& args) {
  std::string text = args.formula;
  if (!args.file.empty()) {
    if (absl::Status s = ReadAll(args.file, text); !s.ok()) {
      std::cerr << "opportune dfa: " << s.message() << "\n";
      return kExitInputError;
    }
  }
  absl::StatusOr<opportune::automata::Dfa> dfa =
      opportune::automata::TranslateScLtl(text);
  if (!dfa.ok()) {
    std::cerr << "opportune dfa: " << dfa.status().message() << "\n";
    return kExitInputError;
  }
  std::string rendered;
  if (args.format == "hoa") rendered = opportune::automata::ToHoa(*dfa);
  if (args.format == "dot") rendered = opportune::automata::ToDot(*dfa);
  if (args.format == "json") rendered = opportune::automata::ToJson(*dfa);
  if (args.format == "summary") rendered = opportune::automata::ToSummary(*dfa);
  if (absl::Status s = WriteAll(args.output, rendered); !s.ok()) {
    std::cerr << "opportune dfa: " << s.message() << "\n";
    return kExitInputError;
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
  auto fail = [](const absl::Status& s) {
    std::cerr << "opportune pref: " << s.message() << "\n";
    return kExitInputError;
  };
  std::string text;
  if (absl::Status s = ReadAll(args.file, text); !s.ok()) return fail(s);
  absl::StatusOr<pref::Specification> spec = pref::ParseSpecification(text, args.file);
  if (!spec.ok()) return fail(spec.status());
  absl::StatusOr<pref::PreferenceOrder> order = pref::BuildPreferenceOrder(*spec);
  if (!order.ok()) return fail(order.status());
  absl::StatusOr<std::shared_ptr<const pref::PreferenceAutomaton>> automaton =
      pref::PreferenceAutomaton::Build(
          std::make_shared<const pref::PreferenceOrder>(*std::move(order)));
  if (!automaton.ok()) return fail(automaton.status());
  const pref::PreferenceAutomaton& a = **automaton;
  absl::StatusOr<std::vector<pref::Label>> letters = pref::AllLetters(a);
  absl::StatusOr<pref::ExplicitPreferenceDfa> expanded =
      letters.ok() ? pref::Expand(a, *letters) : letters.status();
  if (!expanded.ok()) {
    return fail(absl::Status(
        expanded.status().code(),
        absl::StrCat(expanded.status().message(),
                     "; the planner expands the automaton lazily over the labels a model "
                     "uses, so such specifications still plan")));
  }
  const pref::ExplicitPreferenceDfa minimized = pref::MinimizeMoore(*expanded);
  std::string rendered;
  if (args.format == "summary")
    rendered = pref::PreferenceSummary(a, *expanded, minimized);
  if (args.format == "dot") rendered = pref::PreferenceDfaDot(a, minimized);
  if (args.format == "graph") rendered = pref::PreferenceGraphDot(a);
  if (args.format == "json") rendered = pref::PreferenceJson(a, *expanded, minimized);
  if (absl::Status s = WriteAll(args.output, rendered); !s.ok()) return fail(s);
  if (!args.svg.empty()) {
    const std::string dot_file = args.svg + ".dot";
    if (absl::Status s = WriteAll(dot_file, pref::PreferenceGraphDot(a)); !s.ok())
      return fail(s);
    const std::string command = "dot -Tsvg '" + dot_file + "' -o '" + args.svg + "'";
    if (std::system("command -v dot >/dev/null 2>&1") != 0) {
      return fail(
          absl::FailedPreconditionError("--svg needs Graphviz's `dot` (apt-get install "
                                        "graphviz); the graph's DOT is in " +
                                        dot_file));
    }
    if (std::system(command.c_str()) != 0) {
      return fail(absl::InternalError("`" + command + "` failed"));
    }
    std::remove(dot_file.c_str());
  }
  return 0;
}

int Main(int argc, char** argv) {
  CLI::App app{
      "opportune: opportunistic planning for robot fleets with preferences over\n"
      "temporal-logic outcomes (scLTL). Run `opportune SUBCOMMAND --help` for details."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "opportune 0.1.0");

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

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (dfa->parsed()) return RunDfa(dfa_args);
  if (pref->parsed()) return RunPref(pref_args);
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
