// The JSON model format, opportune's own (docs/formats.md):
//
//   {"propositions": ["a", "b"],
//    "initial": [0],
//    "states": [
//      {"labels": ["a"],
//       "choices": [{"action": "north", "transitions": [[1, 0.5], [2, 0.5]]}]},
//      ...]}
//
// States are numbered by their position; every state needs at least one choice, and
// action names must be unique at a state.
#ifndef OPPORTUNE_CORE_MDP_JSON_FORMAT_H_
#define OPPORTUNE_CORE_MDP_JSON_FORMAT_H_

#include <functional>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/mdp/mdp.h"

namespace opportune::mdp {

// Errors name the JSON path (states[3].choices[1].transitions[0]) or the byte offset of
// a syntax error, and what is wrong.
// `should_stop` is polled while building (CANCELLED once it answers true).
// `max_bytes` bounds the model built (at least one choice and transition per state);
// the document itself is bounded by the caller's limit on the text.
absl::StatusOr<Mdp> ParseMdpJson(absl::string_view text,
                                 absl::string_view name = "model.json",
                                 std::function<bool()> should_stop = nullptr,
                                 size_t max_bytes = kDefaultModelMemoryBytes);

// Choices whose action names clash at a state (possible in PRISM models) are written
// as "name#k", k their position at the state, so the output reads back.
std::string MdpToJson(const Mdp& m);

}  // namespace opportune::mdp

#endif  // OPPORTUNE_CORE_MDP_JSON_FORMAT_H_
