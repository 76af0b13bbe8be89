// Letters of the automata: sets of true propositions as 64-bit sets, and cubes
// (conjunctions of literals) as the symbolic guards of transitions.
#ifndef OPPORTUNE_CORE_AUTOMATA_LABEL_H_
#define OPPORTUNE_CORE_AUTOMATA_LABEL_H_

#include <cstdint>
#include <string>
#include <vector>

namespace opportune::automata {

// Bit i is set iff proposition i (in the automaton's own numbering) is true.
using Label = uint64_t;

// The conjunction of literals: proposition i appears iff bit i of `care` is set, and
// positively iff bit i of `value` is set as well (value is a subset of care).
struct Cube {
  Label care = 0;
  Label value = 0;
  bool Matches(Label label) const { return (label & care) == value; }
  bool operator==(const Cube&) const = default;
};

// "a & !b", "true" for the empty cube.
std::string CubeToString(const Cube& cube, const std::vector<std::string>& propositions);

// The disjunction of cubes: "a & !b | c"; "true" / "false" for the trivial cases.
std::string GuardToString(const Cube* begin, const Cube* end,
                          const std::vector<std::string>& propositions);

}  // namespace opportune::automata

#endif  // OPPORTUNE_CORE_AUTOMATA_LABEL_H_
