// Loads a model from files in any supported format, chosen by the file name:
// `.json` (opportune's JSON format), `.grid` (a gridworld config), anything else a
// PRISM explicit transition file (.tra or .tra.xz), which needs its label file and may
// come with a state file.
#ifndef OPPORTUNE_CORE_MDP_MODEL_FILES_H_
#define OPPORTUNE_CORE_MDP_MODEL_FILES_H_

#include <string>

#include "absl/status/statusor.h"
#include "core/mdp/mdp.h"

namespace opportune::mdp {

struct ModelFiles {
  std::string model;  // "-" reads JSON from stdin
  std::string lab;    // PRISM only
  std::string sta;    // PRISM only, optional
  // The model's memory may not exceed this (RESOURCE_EXHAUSTED before building).
  uint64_t memory_budget_mb = kDefaultModelMemoryBytes >> 20;
};

absl::StatusOr<Mdp> LoadModelFiles(const ModelFiles& files);

}  // namespace opportune::mdp

#endif  // OPPORTUNE_CORE_MDP_MODEL_FILES_H_
