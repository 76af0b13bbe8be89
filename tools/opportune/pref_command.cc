#include "tools/opportune/pref_command.h"

#include <cstdio>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/preferences/preference_automaton.h"
#include "core/preferences/preference_export.h"
#include "core/util/text_file.h"
#include "tools/opportune/cli_util.h"
#include "tools/opportune/graphviz.h"

namespace opportune::cli {
namespace {

struct PrefArgs {
  std::string file;
  std::string format = "summary";
  std::string output;
  std::string svg;
};

int RunPref(const PrefArgs& args) {
  namespace pref = preferences;
  auto fail = [](const absl::Status& s) { return Fail("pref", s); };
  std::string text;
  if (absl::Status s = ReadTextFile(args.file, text); !s.ok()) return fail(s);
  absl::StatusOr<std::shared_ptr<const pref::PreferenceAutomaton>> automaton =
      pref::CompileSpecification(text, args.file);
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
  if (absl::Status s = WriteTextFile(args.output, rendered); !s.ok()) return fail(s);
  if (!args.svg.empty()) {
    const std::string dot_file = args.svg + ".dot";
    if (absl::Status s = WriteTextFile(
            dot_file, pref::Render(*view, pref::PreferenceFormat::kGraphDot));
        !s.ok())
      return fail(s);
    if (absl::Status s = RenderSvg(dot_file, args.svg); !s.ok()) return fail(s);
    std::remove(dot_file.c_str());
  }
  return 0;
}

}  // namespace

Subcommand AddPrefCommand(CLI::App& app) {
  auto args = std::make_shared<PrefArgs>();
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
  pref->add_option("file", args->file, "The specification file ('-' for stdin)")
      ->required();
  pref->add_option("--format", args->format,
                   "Output: summary (default), dot (the minimized automaton), graph (the "
                   "preference graph as DOT), json (everything)")
      ->check(CLI::IsMember({"summary", "dot", "graph", "json"}));
  pref->add_option("-o,--output", args->output, "Write to FILE instead of stdout");
  pref->add_option("--svg", args->svg,
                   "Also render the preference graph to this SVG file (needs Graphviz)");
  return {pref, [args] { return RunPref(*args); }};
}

}  // namespace opportune::cli
