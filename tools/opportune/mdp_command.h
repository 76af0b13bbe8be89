// `opportune mdp`: validates a labeled MDP, summarizes or converts it.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_MDP_COMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_MDP_COMMAND_H_

#include "CLI/CLI.hpp"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

Subcommand AddMdpCommand(CLI::App& app);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_MDP_COMMAND_H_
