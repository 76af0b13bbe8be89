// `opportune export`: a session's preference automaton, from the server.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_EXPORT_COMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_EXPORT_COMMAND_H_

#include "CLI/CLI.hpp"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

Subcommand AddExportCommand(CLI::App& app);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_EXPORT_COMMAND_H_
