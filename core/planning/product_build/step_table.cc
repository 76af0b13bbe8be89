#include "core/planning/product_build/step_table.h"

#include <algorithm>

namespace opportune::planning::product_build {

StepTable::StepTable(const LabelTable& labels, Step step)
    : labels_(labels),
      step_(step),
      table_(labels.num_labels()),
      stays_(labels.num_labels(), 0) {}

uint32_t StepTable::Local(uint32_t global) {
  auto [it, inserted] = local_of_global_.try_emplace(
      global, static_cast<uint32_t>(global_of_local_.size()));
  if (inserted) global_of_local_.push_back(global);
  return it->second;
}

uint32_t StepTable::Take(uint32_t q, uint32_t label) {
  std::vector<uint32_t>& column = table_[label];
  if (column.size() <= q) column.resize(q + 1, kUnknown);
  uint32_t& slot = column[q];
  if (slot == kUnknown) {
    const uint32_t next =
        Local(step_(global_of_local_[q], labels_.AutomatonLabel(label)));
    // Local may have grown global_of_local_, never table_: `slot` is still valid.
    slot = next;
    if (slot == q && q < 64) stays_[label] |= uint64_t{1} << q;
  }
  return slot;
}

uint32_t StepTable::Start(uint32_t initial, mdp::StateIndex s) {
  return Local(step_(initial, labels_.AutomatonLabel(labels_.OfState(s))));
}

std::vector<uint32_t> StepTable::Flatten() const {
  std::vector<uint32_t> flat(table_.size() * width(), kUnknown);
  for (size_t l = 0; l < table_.size(); ++l) {
    std::copy(table_[l].begin(), table_[l].end(), flat.begin() + l * width());
  }
  return flat;
}

std::vector<uint8_t> StepTable::EnteredFromElsewhere() const {
  std::vector<uint8_t> entered(table_.size() * width(), 0);
  for (size_t l = 0; l < table_.size(); ++l) {
    for (uint32_t from = 0; from < table_[l].size(); ++from) {
      const uint32_t to = table_[l][from];
      if (to != kUnknown && to != from) entered[l * width() + to] = 1;
    }
  }
  return entered;
}

}  // namespace opportune::planning::product_build
