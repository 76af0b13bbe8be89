#include "tools/opportune/mdp_command.h"

#include <memory>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_join.h"
#include "core/mdp/json_format.h"
#include "core/mdp/model_files.h"
#include "core/mdp/prism_explicit.h"
#include "core/util/text_file.h"
#include "tools/opportune/cli_util.h"

namespace opportune::cli {
namespace {

struct MdpArgs {
  mdp::ModelFiles files;
  std::string to;
  std::string output;
};

int RunMdp(const MdpArgs& args) {
  absl::StatusOr<mdp::Mdp> m = mdp::LoadModelFiles(args.files);
  if (!m.ok()) {
    return Fail("mdp", m.status());
  }
  std::string out;
  if (args.to == "json") {
    out = mdp::MdpToJson(*m);
  } else if (args.to == "prism") {
    if (args.output.empty() || args.output == "-") {
      return Fail("mdp", absl::InvalidArgumentError(
                             "--to prism writes three files: give -o BASE for "
                             "BASE.tra, BASE.lab and BASE.sta"));
    }
    const mdp::PrismFiles files = mdp::MdpToPrismExplicit(*m);
    for (const auto& [ext, text] :
         {std::pair{".tra", &files.tra}, std::pair{".lab", &files.lab},
          std::pair{".sta", &files.sta}}) {
      if (text->empty()) continue;
      if (absl::Status s = WriteTextFile(args.output + ext, *text); !s.ok()) {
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
      for (mdp::StateIndex s = 0; s < m->num_states(); ++s) {
        count += ((m->label(s) >> p) & 1) != 0 ? 1 : 0;
      }
      out += "  " + m->propositions()[p] + ": " + std::to_string(count) + " states\n";
    }
  }
  if (absl::Status s = WriteTextFile(args.output, out); !s.ok()) {
    return Fail("mdp", s);
  }
  return 0;
}

}  // namespace

Subcommand AddMdpCommand(CLI::App& app) {
  auto args = std::make_shared<MdpArgs>();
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
      ->add_option("model", args->files.model,
                   "A .json model, a .grid gridworld or a PRISM .tra[.xz] file")
      ->required();
  AddModelOptions(mdp_cmd, args->files);
  mdp_cmd->add_option("--to", args->to, "Convert: json, prism")
      ->check(CLI::IsMember({"json", "prism"}));
  mdp_cmd->add_option("-o,--output", args->output, "Write to FILE instead of stdout");
  return {mdp_cmd, [args] { return RunMdp(*args); }};
}

}  // namespace opportune::cli
