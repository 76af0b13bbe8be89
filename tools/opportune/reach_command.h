// `opportune reach`: the almost-sure or positive region of reaching a labeled target.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_REACH_COMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_REACH_COMMAND_H_

#include "CLI/CLI.hpp"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

Subcommand AddReachCommand(CLI::App& app);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_REACH_COMMAND_H_
