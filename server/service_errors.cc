#include "server/service_errors.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "core/util/bounded_text.h"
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

absl::Status ProductTooLarge(absl::Status s) {
  return BadField(std::move(s), "options.max_product_states", "PRODUCT_TOO_LARGE");
}

}  // namespace opportune::server
