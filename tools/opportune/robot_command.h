// `opportune robot add`: a robot of a session, and its first action; `opportune robot
// list`: a session's robots.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_ROBOT_COMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_ROBOT_COMMAND_H_

#include <vector>

#include "CLI/CLI.hpp"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

std::vector<Subcommand> AddRobotCommands(CLI::App& app);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_ROBOT_COMMAND_H_
