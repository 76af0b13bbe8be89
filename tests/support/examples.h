// The files of examples/ (the paper's running example and its preferences), as the tests
// read them.
#ifndef OPPORTUNE_TESTS_SUPPORT_EXAMPLES_H_
#define OPPORTUNE_TESTS_SUPPORT_EXAMPLES_H_

#include <string>

#include "absl/strings/string_view.h"

namespace opportune::testing {

// The text of examples/NAME; empty (and a line on stderr naming the file and why) when it
// cannot be read, which the caller's assertions then report.
std::string ReadExample(absl::string_view name);

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SUPPORT_EXAMPLES_H_
