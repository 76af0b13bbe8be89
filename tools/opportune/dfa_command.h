// `opportune dfa`: translates an scLTL formula into the minimal DFA of its good prefixes.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_DFA_COMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_DFA_COMMAND_H_

#include "CLI/CLI.hpp"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

Subcommand AddDfaCommand(CLI::App& app);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_DFA_COMMAND_H_
