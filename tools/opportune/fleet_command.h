// `opportune fleet`: a simulated robot fleet streaming to a server.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_FLEET_COMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_FLEET_COMMAND_H_

#include "CLI/CLI.hpp"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

Subcommand AddFleetCommand(CLI::App& app);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_FLEET_COMMAND_H_
