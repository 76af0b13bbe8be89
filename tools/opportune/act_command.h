// `opportune act`: the action at a state, or a robot's update, asked of a server.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_ACT_COMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_ACT_COMMAND_H_

#include "CLI/CLI.hpp"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

Subcommand AddActCommand(CLI::App& app);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_ACT_COMMAND_H_
