#include "tools/opportune/export_command.h"

#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/util/text_file.h"
#include "tools/opportune/cli_util.h"
#include "tools/opportune/remote_common.h"

namespace opportune::cli {
namespace {

int RunExport(const RemoteArgs& args) {
  return WithClient("export", args.connection, [&](client::Client& c) -> absl::Status {
    const v1::ExportFormat format = args.format == "dot"    ? v1::EXPORT_FORMAT_DOT
                                    : args.format == "json" ? v1::EXPORT_FORMAT_JSON
                                    : args.format == "hoa"  ? v1::EXPORT_FORMAT_HOA
                                                            : v1::EXPORT_FORMAT_GRAPH;
    absl::StatusOr<v1::ExportAutomatonResponse> e =
        c.ExportAutomaton(args.session, format);
    if (!e.ok()) return e.status();
    if (absl::Status s = WriteTextFile(args.output, e->content()); !s.ok()) {
      return s;
    }
    return absl::OkStatus();
  });
}

}  // namespace

Subcommand AddExportCommand(CLI::App& app) {
  auto args = std::make_shared<RemoteArgs>();
  CLI::App* export_command =
      app.add_subcommand("export", "Export a session's preference automaton");
  export_command->add_option("session", args->session, "Session id")->required();
  export_command
      ->add_option("--format", args->format,
                   "graph (preference graph, DOT; default), dot (automaton), json, hoa")
      ->check(CLI::IsMember({"graph", "dot", "json", "hoa"}));
  export_command->add_option("-o,--output", args->output,
                             "Write to FILE instead of stdout");

  AddConnection(export_command, args->connection);
  return {export_command, [args] { return RunExport(*args); }};
}

}  // namespace opportune::cli
