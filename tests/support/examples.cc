#include "tests/support/examples.h"

#include <cstdio>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/util/text_file.h"

namespace opportune::testing {

std::string ReadExample(absl::string_view name) {
  std::string text;
  const std::string path = absl::StrCat(OPPORTUNE_SOURCE_DIR, "/examples/", name);
  if (absl::Status s = ReadTextFile(path, text); !s.ok()) {
    std::fprintf(stderr, "ReadExample: %s\n", s.ToString().c_str());
    return "";
  }
  return text;
}

}  // namespace opportune::testing
