#include "core/planning/strongly_connected_components.h"

#include <algorithm>
#include <limits>

namespace opportune::planning {

Components StronglyConnectedComponents(const std::vector<uint32_t>& begin,
                                       const std::vector<uint32_t>& successor) {
  constexpr uint32_t kUnvisited = std::numeric_limits<uint32_t>::max();
  const auto n = static_cast<uint32_t>(begin.size() - 1);
  Components out;
  out.of.assign(n, kUnvisited);
  std::vector<uint32_t> index(n, kUnvisited);
  std::vector<uint32_t> low(n, 0);
  std::vector<uint32_t> stack;  // Tarjan's stack of open nodes
  std::vector<bool> on_stack(n, false);
  struct Frame {
    uint32_t node;
    uint32_t next;  // the next edge to follow
  };
  std::vector<Frame> calls;
  uint32_t counter = 0;
  for (uint32_t root = 0; root < n; ++root) {
    if (index[root] != kUnvisited) continue;
    calls.push_back({root, begin[root]});
    index[root] = low[root] = counter++;
    stack.push_back(root);
    on_stack[root] = true;
    while (!calls.empty()) {
      Frame& f = calls.back();
      const uint32_t v = f.node;
      if (f.next < begin[v + 1]) {
        const uint32_t w = successor[f.next++];
        if (index[w] == kUnvisited) {
          index[w] = low[w] = counter++;
          stack.push_back(w);
          on_stack[w] = true;
          calls.push_back({w, begin[w]});  // f may dangle from here on
        } else if (on_stack[w]) {
          low[v] = std::min(low[v], index[w]);
        }
        continue;
      }
      if (low[v] == index[v]) {  // v is the root of a component: pop it
        for (;;) {
          const uint32_t w = stack.back();
          stack.pop_back();
          on_stack[w] = false;
          out.of[w] = out.count;
          if (w == v) break;
        }
        ++out.count;
      }
      calls.pop_back();
      if (!calls.empty()) {
        const uint32_t parent = calls.back().node;
        low[parent] = std::min(low[parent], low[v]);
      }
    }
  }
  return out;
}

}  // namespace opportune::planning
