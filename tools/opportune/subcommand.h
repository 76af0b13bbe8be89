// One subcommand of `opportune`: the CLI11 subcommand with its options (bound to
// arguments the subcommand owns) and what runs when it is the one parsed.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_SUBCOMMAND_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_SUBCOMMAND_H_

#include <functional>

#include "CLI/CLI.hpp"

namespace opportune::cli {

struct Subcommand {
  CLI::App* cli;
  std::function<int()> run;  // the exit status
};

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_SUBCOMMAND_H_
