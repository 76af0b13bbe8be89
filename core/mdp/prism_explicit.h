// PRISM's explicit model export (`prism -exportmodel`, explicit engine): a transition
// file (.tra: "states choices transitions", then "source choice target probability
// [action]" sorted by source and choice) and a label file (.lab: `0="init" 1="..."`, then
// "state: label label ..."). Files ending in .xz are decompressed while reading.
// The labels become the model's propositions; states labeled "init" are initial.
#ifndef OPPORTUNE_CORE_MDP_PRISM_EXPLICIT_H_
#define OPPORTUNE_CORE_MDP_PRISM_EXPLICIT_H_

#include <string>

#include "absl/status/statusor.h"
#include "core/mdp/mdp.h"

namespace opportune::mdp {

// Errors are "FILE:LINE: what" (INVALID_ARGUMENT) or NOT_FOUND for missing files.
absl::StatusOr<Mdp> ReadPrismExplicit(const std::string& tra_path,
                                      const std::string& lab_path);

// The same from the files' contents (plain text), for tests and uploads.
absl::StatusOr<Mdp> ParsePrismExplicit(const std::string& tra_text,
                                       const std::string& lab_text);

}  // namespace opportune::mdp

#endif  // OPPORTUNE_CORE_MDP_PRISM_EXPLICIT_H_
