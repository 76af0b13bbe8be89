#include "tools/opportune/dfa_command.h"

#include <memory>
#include <string>

#include "absl/status/status.h"
#include "core/automata/dfa_export.h"
#include "core/automata/translate.h"
#include "core/util/text_file.h"
#include "tools/opportune/cli_util.h"

namespace opportune::cli {
namespace {

struct DfaArgs {
  std::string formula;
  std::string file;
  std::string format = "summary";
  std::string output;
};

int RunDfa(const DfaArgs& args) {
  std::string text = args.formula;
  if (!args.file.empty()) {
    if (absl::Status s = ReadTextFile(args.file, text); !s.ok()) {
      return Fail("dfa", s);
    }
  }
  absl::StatusOr<automata::Dfa> dfa = automata::TranslateScLtl(text);
  if (!dfa.ok()) {
    return Fail("dfa", dfa.status());
  }
  std::string rendered;
  if (args.format == "hoa") rendered = automata::ToHoa(*dfa);
  if (args.format == "dot") rendered = automata::ToDot(*dfa);
  if (args.format == "json") rendered = automata::ToJson(*dfa);
  if (args.format == "summary") rendered = automata::ToSummary(*dfa);
  if (absl::Status s = WriteTextFile(args.output, rendered); !s.ok()) {
    return Fail("dfa", s);
  }
  return 0;
}

}  // namespace

Subcommand AddDfaCommand(CLI::App& app) {
  auto args = std::make_shared<DfaArgs>();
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
  dfa->add_option("formula", args->formula, "The scLTL formula (quote it for the shell)");
  dfa->add_option("-f,--file", args->file, "Read the formula from FILE ('-' for stdin)");
  dfa->add_option("--format", args->format,
                  "Output: summary (default, for people), hoa (HOA v1, e.g. for Spot's "
                  "autfilt), dot (Graphviz), json")
      ->check(CLI::IsMember({"summary", "hoa", "dot", "json"}));
  dfa->add_option("-o,--output", args->output, "Write to FILE instead of stdout");
  dfa->callback([args] {
    if (args->formula.empty() == args->file.empty()) {
      throw CLI::ValidationError("give exactly one of FORMULA or --file");
    }
  });
  return {dfa, [args] { return RunDfa(*args); }};
}

}  // namespace opportune::cli
