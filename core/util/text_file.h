// Whole-file text I/O for small inputs (formulas, specifications, configs, JSON
// models); large models stream through core/mdp/line_reader.h instead.
#ifndef OPPORTUNE_CORE_UTIL_TEXT_FILE_H_
#define OPPORTUNE_CORE_UTIL_TEXT_FILE_H_

#include <string>

#include "absl/status/status.h"

namespace opportune {

// "-" reads standard input. NOT_FOUND when the file cannot be opened.
absl::Status ReadTextFile(const std::string& path, std::string& out);
// "" or "-" writes standard output.
absl::Status WriteTextFile(const std::string& path, const std::string& text);

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_TEXT_FILE_H_
