// `opportune health`: the gRPC health protocol, for probes and health checks.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_HEALTH_COMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_HEALTH_COMMAND_H_

#include "CLI/CLI.hpp"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

Subcommand AddHealthCommand(CLI::App& app);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_HEALTH_COMMAND_H_
