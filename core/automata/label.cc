#include "core/automata/label.h"

#include "absl/strings/str_cat.h"

namespace opportune::automata {

std::string CubeToString(const Cube& cube, const std::vector<std::string>& propositions) {
  if (cube.care == 0) return "true";
  std::string out;
  for (size_t i = 0; i < propositions.size(); ++i) {
    const Label bit = Label{1} << i;
    if ((cube.care & bit) == 0) continue;
    if (!out.empty()) out += " & ";
    if ((cube.value & bit) == 0) out += '!';
    out += propositions[i];
  }
  return out;
}

std::string GuardToString(const Cube* begin, const Cube* end,
                          const std::vector<std::string>& propositions) {
  if (begin == end) return "false";
  std::string out;
  for (const Cube* c = begin; c != end; ++c) {
    if (c != begin) out += " | ";
    absl::StrAppend(&out, CubeToString(*c, propositions));
  }
  return out;
}

}  // namespace opportune::automata
