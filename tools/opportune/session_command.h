// `opportune session create|list|get|delete`: sessions on an opportune-server.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_SESSION_COMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_SESSION_COMMAND_H_

#include <vector>

#include "CLI/CLI.hpp"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

std::vector<Subcommand> AddSessionCommands(CLI::App& app);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_SESSION_COMMAND_H_
