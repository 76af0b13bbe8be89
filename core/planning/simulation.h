// Seeded episodes of the opportunistic executor next to a non-opportunistic baseline
// (play the almost-sure strategy of a most-preferred node winnable from the start and
// never re-plan), so that a user sees what opportunism buys. Episodes end after
// `max_steps` or in a state whose every action is a self-loop (e.g. an empty battery).
#ifndef OPPORTUNE_CORE_PLANNING_SIMULATION_H_
#define OPPORTUNE_CORE_PLANNING_SIMULATION_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "core/planning/executor.h"
#include "core/planning/plan.h"

namespace opportune::planning {

struct SimulationOptions {
  int episodes = 1000;
  int max_steps = 100;
  uint64_t seed = 1;
  Mode mode = Mode::kAlmostSureOnly;
};

struct SimulationResult {
  int baseline_node = kNoLocalNode;  // the node the baseline secures from the start
  // Episodes ending in each local node; the last entry counts "no node".
  std::vector<size_t> opportunistic;
  std::vector<size_t> baseline;
  size_t opportunistic_worsening = 0;  // worsening transitions taken (SASI/SPI: none)
  size_t opportunistic_improvements = 0;
  size_t opportunistic_improved_episodes = 0;  // episodes with at least one improvement
  size_t steps = 0;
};

absl::StatusOr<SimulationResult> Simulate(const std::shared_ptr<const Plan>& plan,
                                          mdp::StateIndex start,
                                          const SimulationOptions& options);

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_SIMULATION_H_
