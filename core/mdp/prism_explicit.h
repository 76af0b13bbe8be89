// PRISM's explicit model export (`prism -exportmodel`, explicit engine): a transition
// file (.tra: "states choices transitions", then "source choice target probability
// [action]" sorted by source and choice) and a label file (.lab: `0="init" 1="..."`, then
// "state: label label ..."). Files ending in .xz are decompressed while reading.
// The labels become the model's propositions; states labeled "init" are initial.
// An optional state file (.sta: "(x,y)", then "state:(1,2)") gives the states'
// variable valuations (booleans become 1/0).
#ifndef OPPORTUNE_CORE_MDP_PRISM_EXPLICIT_H_
#define OPPORTUNE_CORE_MDP_PRISM_EXPLICIT_H_

#include <functional>
#include <string>

#include "absl/status/statusor.h"
#include "core/mdp/mdp.h"

namespace opportune::mdp {

// Errors are "FILE:LINE: what" (INVALID_ARGUMENT) or NOT_FOUND for missing files.
absl::StatusOr<Mdp> ReadPrismExplicit(const std::string& tra_path,
                                      const std::string& lab_path,
                                      const std::string& sta_path = "",
                                      size_t max_bytes = kDefaultModelMemoryBytes);

// The same from the files' contents (plain text), for tests and uploads; an empty
// sta_text means no state file.
// `should_stop` is polled while reading (CANCELLED once it answers true).
absl::StatusOr<Mdp> ParsePrismExplicit(const std::string& tra_text,
                                       const std::string& lab_text,
                                       const std::string& sta_text = "",
                                       const std::function<bool()>& should_stop = nullptr,
                                       size_t max_bytes = kDefaultModelMemoryBytes);

// The model in PRISM's explicit format. Label 0 is "init" (the initial states; a
// proposition named init is folded into it); .sta is empty without state variables.
// Probabilities are written with 17 significant digits, so they read back exactly.
struct PrismFiles {
  std::string tra;
  std::string lab;
  std::string sta;
};
PrismFiles MdpToPrismExplicit(const Mdp& m);

}  // namespace opportune::mdp

#endif  // OPPORTUNE_CORE_MDP_PRISM_EXPLICIT_H_
