// How much memory a solution takes, estimated from its sizes: what a solved plan holds
// (the plan cache's measure) and what its solve needs at the peak (the solve's budget,
// SolveOptions::max_solve_bytes). Per-node results are the part that grows with the
// preference: with k nodes, each product state costs about 5k bytes for the regions
// and strategies, and 21k more for p*_W (node probabilities), so a specification with
// many nodes can take far more than its product's size suggests.
#ifndef OPPORTUNE_CORE_PLANNING_SOLVE_MEMORY_H_
#define OPPORTUNE_CORE_PLANNING_SOLVE_MEMORY_H_

#include <cstdint>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace opportune::planning {

struct SolutionShape {
  uint64_t product_states = 0;
  uint64_t product_choices = 0;
  uint64_t product_transitions = 0;
  uint64_t model_states = 0;
  uint64_t model_transitions = 0;
  uint64_t nodes = 0;  // local preference nodes
  bool improvement_probability = false;
  bool node_probabilities = false;
};

// What a solved plan holds: the product (4 bytes per transition, 8 per choice, 24 per
// state), the improvement MDP's choice bits, per state and node a strategy entry and
// region bits, per probability result two bounds and a strategy entry per state; and
// the model it shares.
uint64_t HeldBytes(const SolutionShape& shape);
// HeldBytes and what the solve needs meanwhile: the predecessor lists (4 bytes per
// transition and per state) and, with probabilities, the transition probabilities (8
// bytes per transition) and one query's working arrays (16 bytes per state).
uint64_t PeakSolveBytes(const SolutionShape& shape);

// The payload of CheckSolveMemory's error; its value is "node_probabilities" when the
// solve would fit without them, empty otherwise.
inline constexpr absl::string_view kSolveMemoryPayload = "opportune.planning.SolveMemory";

// RESOURCE_EXHAUSTED, saying what the solve would take and why, when PeakSolveBytes is
// above `budget` (0: no budget).
absl::Status CheckSolveMemory(const SolutionShape& shape, uint64_t budget);

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_SOLVE_MEMORY_H_
