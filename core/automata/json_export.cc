#include <string>

#include "core/automata/dfa_export.h"
#include "nlohmann/json.hpp"

namespace opportune::automata {

std::string ToJson(const Dfa& dfa) {
  using nlohmann::json;
  const std::vector<std::string>& props = dfa.propositions();
  json states = json::array();
  for (StateId q = 0; q < static_cast<StateId>(dfa.num_states()); ++q) {
    json edges = json::array();
    for (const DfaEdge& e : dfa.Edges(q)) {
      json cubes = json::array();
      for (const Cube& c : dfa.Guard(e)) {
        json pos = json::array();
        json neg = json::array();
        for (size_t i = 0; i < props.size(); ++i) {
          const Label bit = Label{1} << i;
          if ((c.care & bit) == 0) continue;
          ((c.value & bit) != 0 ? pos : neg).push_back(props[i]);
        }
        cubes.push_back({{"true", pos}, {"false", neg}});
      }
      edges.push_back(
          {{"target", e.target}, {"guard", dfa.GuardText(e)}, {"cubes", cubes}});
    }
    states.push_back({{"id", q}, {"accepting", dfa.IsAccepting(q)}, {"edges", edges}});
  }
  json doc = {{"formula", dfa.formula()},     {"propositions", props},
              {"initial", dfa.initial()},     {"num_states", dfa.num_states()},
              {"num_edges", dfa.num_edges()}, {"states", states}};
  return doc.dump(2) + "\n";
}

}  // namespace opportune::automata
