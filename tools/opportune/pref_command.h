// `opportune pref`: checks a preference specification and shows its automaton and graph.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_PREF_COMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_PREF_COMMAND_H_

#include "CLI/CLI.hpp"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

Subcommand AddPrefCommand(CLI::App& app);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_PREF_COMMAND_H_
