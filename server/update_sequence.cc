#include "server/update_sequence.h"

#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/util/bounded_text.h"
#include "proto/status_details.h"

namespace opportune::server {
namespace {

absl::Status Refused(absl::string_view message, absl::string_view reason,
                     uint64_t current) {
  // Written so that current + 1 cannot wrap: a robot at the largest seq takes no more.
  const std::string next = current == UINT64_MAX ? "none" : absl::StrCat(current + 1);
  return rpc::WithReason(
      rpc::WithField(absl::FailedPreconditionError(message), "seq"), reason,
      std::vector<std::pair<std::string, std::string>>{
          {"expected_seq", next}, {"current_seq", absl::StrCat(current)}});
}

}  // namespace

absl::StatusOr<SequenceStep> CheckSequence(absl::string_view robot_id, uint64_t current,
                                           uint64_t seq,
                                           absl::string_view last_fingerprint,
                                           absl::string_view fingerprint) {
  const std::string robot = QuoteExcerpt(robot_id);
  if (seq == current) {
    if (!last_fingerprint.empty() && last_fingerprint != fingerprint) {
      return Refused(
          absl::StrCat("update ", current, " of robot ", robot,
                       " was applied with another state, action or resync "
                       "flag: a retry repeats the update exactly; a new update "
                       "takes seq ",
                       current + 1),
          "SEQUENCE_REUSED", current);
    }
    return SequenceStep::kReplay;
  }
  if (seq < current) {
    return Refused(absl::StrCat("stale update: robot ", robot, " has applied update ",
                                current, "; send seq ", current + 1),
                   "STALE_SEQUENCE", current);
  }
  if (seq - current > 1) {
    return Refused(absl::StrCat("update ", seq, " skips ahead: robot ", robot,
                                " expects seq ", current + 1),
                   "SKIPPED_SEQUENCE", current);
  }
  return SequenceStep::kApply;
}

}  // namespace opportune::server
