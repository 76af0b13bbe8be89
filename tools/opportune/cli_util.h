// What every `opportune` subcommand shares: the exit status for rejected input and
// the one error printer.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_CLI_UTIL_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_CLI_UTIL_H_

#include <cstdint>
#include <iostream>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "core/mdp/model_files.h"

namespace opportune::cli {

inline constexpr int kExitInputError = 2;

// Prints "opportune COMMAND: message" and returns the input-error exit status.
inline int Fail(absl::string_view command, const absl::Status& s) {
  std::cerr << "opportune " << command << ": " << s.message() << "\n";
  return kExitInputError;
}

// --memory-budget-mb for a command that loads a model.
inline void AddMemoryBudgetOption(CLI::App* cmd, mdp::ModelFiles& files) {
  cmd->add_option("--memory-budget-mb", files.memory_budget_mb,
                  "Memory the model may take, checked before it is built")
      ->capture_default_str()
      ->check(CLI::Range(uint64_t{1}, uint64_t{1} << 24));
}

// The model options shared by every subcommand that reads a model (--lab, --sta,
// --memory-budget-mb).
inline void AddModelOptions(CLI::App* cmd, mdp::ModelFiles& files) {
  cmd->add_option("--lab", files.lab, "PRISM label file (.lab or .lab.xz)");
  AddMemoryBudgetOption(cmd, files);
  cmd->add_option("--sta", files.sta,
                  "PRISM state file (.sta): names states by their variables");
}

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_CLI_UTIL_H_
