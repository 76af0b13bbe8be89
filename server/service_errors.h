// The errors the service answers with more than once: a status with the request field
// at fault and the machine-readable reason attached (proto/status_details.h), and its
// message quoting client-given text as a bounded excerpt.
#ifndef OPPORTUNE_SERVER_SERVICE_ERRORS_H_
#define OPPORTUNE_SERVER_SERVICE_ERRORS_H_

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace opportune::server {

// `s` blamed on request field `field`, with reason `reason`.
absl::Status BadField(absl::Status s, absl::string_view field, absl::string_view reason);

absl::Status SessionNotFound(absl::string_view session_id);  // NOT_FOUND
absl::Status RobotNotFound(absl::string_view session_id, absl::string_view robot_id);
// A mode outside the enum (BAD_OPTIONS on `field`).
absl::Status UnknownMode(int mode, absl::string_view field);
// A mode outside the enum, or MODE_MAX_PROBABILITY in a session without improvement
// probabilities (PROBABILITIES_NOT_COMPUTED), on request field `field`; OK otherwise.
absl::Status CheckMode(int mode, bool session_has_probabilities, absl::string_view field);
// Per-node probabilities asked of a session that does not compute them
// (NODE_PROBABILITIES_NOT_COMPUTED on with_node_probabilities).
absl::Status NodeProbabilitiesNotComputed();
// A product above max_product_states (PRODUCT_TOO_LARGE on that option).
absl::Status ProductTooLarge(absl::Status s);
// A solve above the server's memory budget (planning::CheckSolveMemory's error):
// SOLVE_TOO_LARGE, on options.node_probabilities when it would fit without them, on
// the model otherwise.
absl::Status SolveTooLarge(absl::Status s);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_SERVICE_ERRORS_H_
