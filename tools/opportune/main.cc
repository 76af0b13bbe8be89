// `opportune`: the command-line tool, thin over the core library and the C++ client.
// Each subcommand is a file of its own (its options and what it runs); this one
// registers them and runs the one given.
#include <exception>
#include <iostream>
#include <utility>
#include <vector>

#include "CLI/CLI.hpp"
#include "tools/opportune/act_command.h"
#include "tools/opportune/dfa_command.h"
#include "tools/opportune/export_command.h"
#include "tools/opportune/fleet_command.h"
#include "tools/opportune/health_command.h"
#include "tools/opportune/mdp_command.h"
#include "tools/opportune/plan_commands.h"
#include "tools/opportune/pref_command.h"
#include "tools/opportune/reach_command.h"
#include "tools/opportune/robot_command.h"
#include "tools/opportune/session_command.h"
#include "tools/opportune/status_command.h"
#include "tools/opportune/subcommand.h"

namespace {

int Main(int argc, char** argv) {
  namespace cli = opportune::cli;
  CLI::App app{
      "opportune: opportunistic planning for robot fleets with preferences over\n"
      "temporal-logic outcomes (scLTL). Run `opportune SUBCOMMAND --help` for details."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "opportune " OPPORTUNE_VERSION);

  // In the order `opportune --help` lists them: offline, then against a server.
  std::vector<cli::Subcommand> commands = {
      cli::AddDfaCommand(app),   cli::AddPrefCommand(app), cli::AddMdpCommand(app),
      cli::AddReachCommand(app), cli::AddPlanCommand(app), cli::AddSimulateCommand(app),
      cli::AddDrawCommand(app)};
  for (cli::Subcommand& c : cli::AddSessionCommands(app))
    commands.push_back(std::move(c));
  for (cli::Subcommand& c : cli::AddRobotCommands(app)) commands.push_back(std::move(c));
  for (auto add : {cli::AddActCommand, cli::AddFleetCommand, cli::AddExportCommand,
                   cli::AddStatusCommand, cli::AddHealthCommand}) {
    commands.push_back(add(app));
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11 prints the message (or the help); its own codes (105, 106, ...) are not
    // ours: a usage error exits with 1, as documented, and --help with 0.
    return app.exit(e) == 0 ? 0 : 1;
  }
  for (const cli::Subcommand& c : commands) {
    if (c.cli->parsed()) return c.run();
  }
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
