// What every `opportune` subcommand shares: the exit status for rejected input and
// the one error printer.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_CLI_UTIL_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_CLI_UTIL_H_

#include <iostream>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace opportune::cli {

inline constexpr int kExitInputError = 2;

// Prints "opportune COMMAND: message" and returns the input-error exit status.
inline int Fail(absl::string_view command, const absl::Status& s) {
  std::cerr << "opportune " << command << ": " << s.message() << "\n";
  return kExitInputError;
}

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_CLI_UTIL_H_
