// Errors on the wire: absl::Status values carrying, as payloads, the request field at
// fault and a machine-readable reason with metadata. ToGrpcStatus turns them into a
// grpc::Status whose `grpc-status-details-bin` trailer is a google.rpc.Status with
// google.rpc.BadRequest and google.rpc.ErrorInfo details (proto/google/rpc);
// FromGrpcStatus reads such a status back (clients), so both ends share one mapping.
#ifndef OPPORTUNE_PROTO_STATUS_DETAILS_H_
#define OPPORTUNE_PROTO_STATUS_DETAILS_H_

#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "google/rpc/status.pb.h"
#include "grpcpp/support/status.h"

namespace opportune::rpc {

inline constexpr absl::string_view kErrorDomain = "opportune.v1";

// Marks `status` (not OK) as caused by the request field `field` ("options.starts[2]").
absl::Status WithField(absl::Status status, absl::string_view field);
// Adds the ErrorInfo reason ("STALE_SEQUENCE") and metadata ({"expected_seq", "5"}).
absl::Status WithReason(
    absl::Status status, absl::string_view reason,
    const std::vector<std::pair<std::string, std::string>>& metadata = {});

// The status with " SUFFIX" appended to its message, keeping code and payloads (the
// field and reason travel as payloads).
absl::Status WithMessageSuffix(const absl::Status& status, absl::string_view suffix);

// The google.rpc.Status of an absl::Status (code, message, details).
google::rpc::Status ToRpcStatus(const absl::Status& status);
grpc::Status ToGrpcStatus(const absl::Status& status);

// The inverse of ToGrpcStatus: the first field violation and the ErrorInfo reason and
// metadata become payloads again.
absl::Status FromGrpcStatus(const grpc::Status& status);
absl::Status FromRpcStatus(const google::rpc::Status& rpc);
// The metadata value `key` of a status's reason, "" when absent.
std::string MetadataOf(const absl::Status& status, absl::string_view key);

// The reason and field of a status, "" when it has none (for logs and metrics).
std::string ReasonOf(const absl::Status& status);
std::string FieldOf(const absl::Status& status);

}  // namespace opportune::rpc

#endif  // OPPORTUNE_PROTO_STATUS_DETAILS_H_
