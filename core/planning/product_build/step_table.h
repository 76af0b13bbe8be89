// The automaton's steps on the model's labels (a phase of BuildProduct, see
// core/planning/product.h), filled on first use. The automaton states reached get
// dense local ids in discovery order; the table's entries are then exactly the
// automaton steps that some product transition takes, which is what
// Product::own_block_predecessors is computed from.
//
// Who writes it: the reachability sweep's threads only read it (Known, Stays, through
// a const reference); the misses are stepped between rounds, by one thread (Take).
#ifndef OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_STEP_TABLE_H_
#define OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_STEP_TABLE_H_

#include <cstdint>
#include <limits>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/functional/function_ref.h"
#include "core/planning/product_build/label_table.h"

namespace opportune::planning::product_build {

class StepTable {
 public:
  static constexpr uint32_t kUnknown = std::numeric_limits<uint32_t>::max();
  // The automaton's transition function on global automaton states.
  using Step = absl::FunctionRef<uint32_t(uint32_t q, uint64_t automaton_label)>;

  // `step` must outlive the table.
  StepTable(const LabelTable& labels, Step step);

  // The automaton states given local ids so far.
  size_t width() const { return global_of_local_.size(); }
  uint32_t Global(uint32_t local) const { return global_of_local_[local]; }
  // The step from local state q on label id `label`, or kUnknown if not taken yet.
  uint32_t Known(uint32_t q, uint32_t label) const {
    const std::vector<uint32_t>& column = table_[label];
    return q < column.size() ? column[q] : kUnknown;
  }
  // The local states below 64 known to stay put on label id `label`, as bits. Most
  // model states leave the automaton where it is (a gridworld's cells outside every
  // region), so most transitions carry a state's new pairs over as one word.
  uint64_t Stays(uint32_t label) const { return stays_[label]; }

  // The step from local state q on label id `label`, taken and recorded if new.
  uint32_t Take(uint32_t q, uint32_t label);
  // The local id of the step from global state `initial` on the label of model state
  // s. Not recorded: the table holds the steps of product transitions only.
  uint32_t Start(uint32_t initial, mdp::StateIndex s);

  // The table in one array, entry [label * width() + q] (kUnknown where not taken).
  std::vector<uint32_t> Flatten() const;
  // Per [label * width() + q]: whether a step from another automaton state enters q
  // on that label.
  std::vector<uint8_t> EnteredFromElsewhere() const;

 private:
  uint32_t Local(uint32_t global);

  const LabelTable& labels_;
  Step step_;
  std::vector<uint32_t> global_of_local_;
  absl::flat_hash_map<uint32_t, uint32_t> local_of_global_;
  std::vector<std::vector<uint32_t>> table_;  // [label id][local q]
  std::vector<uint64_t> stays_;               // per label id
};

}  // namespace opportune::planning::product_build

#endif  // OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_STEP_TABLE_H_
