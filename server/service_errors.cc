#include "server/service_errors.h"

#include <utility>

#include "absl/strings/cord.h"
#include "absl/strings/str_cat.h"
#include "absl/types/optional.h"
#include "core/planning/solve_memory.h"
#include "core/util/bounded_text.h"
#include "opportune/v1/opportune.pb.h"
#include "proto/status_details.h"

namespace opportune::server {

absl::Status BadField(absl::Status s, absl::string_view field, absl::string_view reason) {
  return rpc::WithReason(rpc::WithField(std::move(s), field), reason);
}

absl::Status SessionNotFound(absl::string_view session_id) {
  return BadField(
      absl::NotFoundError(absl::StrCat("no session `", QuoteExcerpt(session_id), "`")),
      "session_id", "SESSION_NOT_FOUND");
}

absl::Status RobotNotFound(absl::string_view session_id, absl::string_view robot_id) {
  return BadField(
      absl::NotFoundError(absl::StrCat("session ", QuoteExcerpt(session_id),
                                       " has no robot `", QuoteExcerpt(robot_id), "`")),
      "robot_id", "ROBOT_NOT_FOUND");
}

absl::Status UnknownMode(int mode, absl::string_view field) {
  return BadField(absl::InvalidArgumentError(absl::StrCat("unknown mode ", mode)), field,
                  "BAD_OPTIONS");
}

absl::Status CheckMode(int mode, bool session_has_probabilities,
                       absl::string_view field) {
  if (mode < 0 || mode > v1::MODE_MAX_PROBABILITY) return UnknownMode(mode, field);
  if (mode == v1::MODE_MAX_PROBABILITY && !session_has_probabilities) {
    return BadField(absl::FailedPreconditionError(
                        "MODE_MAX_PROBABILITY needs the improvement probabilities, which "
                        "this session does not compute (create it with "
                        "options.improvement_probabilities or that mode)"),
                    field, "PROBABILITIES_NOT_COMPUTED");
  }
  return absl::OkStatus();
}

absl::Status NodeProbabilitiesNotComputed() {
  return BadField(absl::FailedPreconditionError(
                      "this session does not compute per-node probabilities (create it "
                      "with options.node_probabilities)"),
                  "with_node_probabilities", "NODE_PROBABILITIES_NOT_COMPUTED");
}

absl::Status ProductTooLarge(absl::Status s) {
  return BadField(std::move(s), "options.max_product_states", "PRODUCT_TOO_LARGE");
}

absl::Status SolveTooLarge(absl::Status s) {
  const absl::optional<absl::Cord> blame = s.GetPayload(planning::kSolveMemoryPayload);
  const bool per_node = blame.has_value() && *blame == "node_probabilities";
  s.ErasePayload(planning::kSolveMemoryPayload);
  return BadField(std::move(s), per_node ? "options.node_probabilities" : "model",
                  "SOLVE_TOO_LARGE");
}

}  // namespace opportune::server
