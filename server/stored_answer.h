// A robot's last answer as the store keeps it: the ActionResponse that was sent, and
// the fingerprint of the update it answered, so that a retry (the same update again)
// can be told from a different update that reuses its seq, which is an error
// (idempotency keys work so in the payment APIs that introduced them).
//
// The fingerprint travels in field 100 of the stored bytes, a field ActionResponse
// does not declare: answers stored before it existed read with an empty fingerprint,
// and no store needed a new column. A creation's answer (seq 0) carries in field 101
// the fingerprint of the CreateRobot request that made it, when that request had a
// request_id: a retry of that request finds its robot instead of ROBOT_EXISTS.
#ifndef OPPORTUNE_SERVER_STORED_ANSWER_H_
#define OPPORTUNE_SERVER_STORED_ANSWER_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "opportune/v1/opportune.pb.h"

namespace opportune::server {

struct StoredAnswer {
  v1::ActionResponse response;  // without the fingerprint field
  std::string update;           // UpdateFingerprint of the update; "" when unknown
  std::string creation;         // CreationFingerprint of the creation; "" when none
};

// SHA-256 (hex) of the update's payload as sent: state text, action and resync flag.
// The same state spelled differently ("x=1,y=2" and "1,2") is a different payload.
std::string UpdateFingerprint(const v1::GetActionRequest& update);

// SHA-256 (hex) of a creation with a request_id: the session, robot id, request id,
// start state and mode; "" without a request_id.
std::string CreationFingerprint(const v1::CreateRobotRequest& request,
                                absl::string_view robot_id);

std::string EncodeStoredAnswer(const v1::ActionResponse& response,
                               absl::string_view update_fingerprint,
                               absl::string_view creation_fingerprint = "");
// DATA_LOSS when the bytes are no ActionResponse.
absl::StatusOr<StoredAnswer> DecodeStoredAnswer(absl::string_view bytes);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_STORED_ANSWER_H_
