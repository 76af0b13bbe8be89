#include "proto/status_details.h"

#include "absl/strings/cord.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "core/util/bounded_text.h"

namespace opportune::rpc {
namespace {

constexpr absl::string_view kFieldUrl = "opportune/field";
constexpr absl::string_view kReasonUrl = "opportune/reason";
constexpr absl::string_view kMetadataPrefix = "opportune/metadata/";
// Field paths, reasons and metadata are short by nature; a long one quotes input.
constexpr size_t kMaxFieldBytes = 256;

std::string PayloadOf(const absl::Status& status, absl::string_view url) {
  absl::optional<absl::Cord> payload = status.GetPayload(url);
  return payload.has_value() ? std::string(*payload) : std::string();
}

}  // namespace

absl::Status WithField(absl::Status status, absl::string_view field) {
  if (!status.ok()) status.SetPayload(kFieldUrl, absl::Cord(field));
  return status;
}

absl::Status WithReason(
    absl::Status status, absl::string_view reason,
    const std::vector<std::pair<std::string, std::string>>& metadata) {
  if (status.ok()) return status;
  status.SetPayload(kReasonUrl, absl::Cord(reason));
  for (const auto& [key, value] : metadata) {
    status.SetPayload(absl::StrCat(kMetadataPrefix, key), absl::Cord(value));
  }
  return status;
}

absl::Status WithMessageSuffix(const absl::Status& status, absl::string_view suffix) {
  if (status.ok()) return status;
  absl::Status out(status.code(), absl::StrCat(status.message(), " ", suffix));
  status.ForEachPayload([&](absl::string_view url, const absl::Cord& value) {
    out.SetPayload(url, value);
  });
  return out;
}

std::string ReasonOf(const absl::Status& status) { return PayloadOf(status, kReasonUrl); }
std::string FieldOf(const absl::Status& status) { return PayloadOf(status, kFieldUrl); }

// Every string of the status is bounded and valid UTF-8 here, whatever its producer
// quoted: protobuf refuses invalid UTF-8 and gRPC refuses trailers above its metadata
// limit, and either failure would replace the error the client needs by another.
google::rpc::Status ToRpcStatus(const absl::Status& status) {
  google::rpc::Status rpc;
  rpc.set_code(static_cast<int>(status.code()));
  const std::string message = BoundedText(status.message(), kMaxMessageBytes);
  rpc.set_message(message);
  if (status.ok()) return rpc;
  const std::string field = FieldOf(status);
  if (!field.empty()) {
    google::rpc::BadRequest bad_request;
    google::rpc::BadRequest::FieldViolation* violation =
        bad_request.add_field_violations();
    violation->set_field(BoundedText(field, kMaxFieldBytes));
    violation->set_description(message);
    rpc.add_details()->PackFrom(bad_request);
  }
  google::rpc::ErrorInfo info;
  info.set_domain(std::string(kErrorDomain));
  info.set_reason(BoundedText(ReasonOf(status), kMaxFieldBytes));
  status.ForEachPayload([&](absl::string_view url, const absl::Cord& value) {
    if (absl::StartsWith(url, kMetadataPrefix)) {
      (*info.mutable_metadata())[BoundedText(url.substr(kMetadataPrefix.size()),
                                             kMaxFieldBytes)] =
          BoundedText(std::string(value), kMaxFieldBytes);
    }
  });
  if (!info.reason().empty()) rpc.add_details()->PackFrom(info);
  return rpc;
}

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  const google::rpc::Status rpc = ToRpcStatus(status);
  // absl and gRPC share the canonical code numbers.
  return {static_cast<grpc::StatusCode>(rpc.code()), rpc.message(),
          rpc.SerializeAsString()};
}

absl::Status FromRpcStatus(const google::rpc::Status& rpc) {
  absl::Status status(static_cast<absl::StatusCode>(rpc.code()), rpc.message());
  if (status.ok()) return status;
  for (const google::protobuf::Any& detail : rpc.details()) {
    google::rpc::BadRequest bad_request;
    google::rpc::ErrorInfo info;
    if (detail.UnpackTo(&bad_request) && bad_request.field_violations_size() > 0) {
      status = WithField(status, bad_request.field_violations(0).field());
    } else if (detail.UnpackTo(&info)) {
      std::vector<std::pair<std::string, std::string>> metadata(info.metadata().begin(),
                                                                info.metadata().end());
      status = WithReason(status, info.reason(), metadata);
    }
  }
  return status;
}

absl::Status FromGrpcStatus(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  google::rpc::Status rpc;
  if (status.error_details().empty() || !rpc.ParseFromString(status.error_details())) {
    return {static_cast<absl::StatusCode>(status.error_code()), status.error_message()};
  }
  return FromRpcStatus(rpc);
}

std::string MetadataOf(const absl::Status& status, absl::string_view key) {
  return PayloadOf(status, absl::StrCat(kMetadataPrefix, key));
}

}  // namespace opportune::rpc
