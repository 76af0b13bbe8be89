// `opportune`: the command-line tool. Thin over the core library; one function per
// subcommand.
#include <cstdio>
#include <exception>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "core/automata/dfa_export.h"
#include "core/automata/translate.h"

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

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (dfa->parsed()) return RunDfa(dfa_args);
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
