// `opportune status`: a server's version, sessions and caches.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_STATUS_COMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_STATUS_COMMAND_H_

#include "CLI/CLI.hpp"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

Subcommand AddStatusCommand(CLI::App& app);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_STATUS_COMMAND_H_
