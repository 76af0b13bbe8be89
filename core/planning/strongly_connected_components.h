// Strongly connected components of a directed graph in compressed sparse rows
// (Tarjan's algorithm, iterative: no recursion depth to overflow on long chains).
// Components are numbered in the order Tarjan completes them, which is a reverse
// topological order: every edge goes from a component to one with a smaller or equal
// number, so solving components in increasing number solves successors first.
#ifndef OPPORTUNE_CORE_PLANNING_STRONGLY_CONNECTED_COMPONENTS_H_
#define OPPORTUNE_CORE_PLANNING_STRONGLY_CONNECTED_COMPONENTS_H_

#include <cstdint>
#include <vector>

namespace opportune::planning {

struct Components {
  std::vector<uint32_t> of;  // per node
  uint32_t count = 0;
};

// Nodes 0 .. begin.size() - 2; the successors of node v are
// successor[begin[v] .. begin[v + 1]).
Components StronglyConnectedComponents(const std::vector<uint32_t>& begin,
                                       const std::vector<uint32_t>& successor);

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_STRONGLY_CONNECTED_COMPONENTS_H_
