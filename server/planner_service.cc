#include "server/planner_service.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/util/bounded_text.h"
#include "proto/robot_update.h"
#include "proto/status_details.h"
#include "server/content_hash.h"
#include "spdlog/spdlog.h"

namespace opportune::server {

using rpc::ReasonOf;
using rpc::ToGrpcStatus;
using rpc::ToRpcStatus;
using rpc::WithField;
using rpc::WithReason;
namespace {

std::string CodeName(absl::StatusCode code) { return absl::StatusCodeToString(code); }

// Counts an action stream as open while it lives (ServerStatus.open_streams).
class OpenStream {
 public:
  explicit OpenStream(std::atomic<uint64_t>& count) : count_(count) { ++count_; }
  ~OpenStream() { --count_; }
  OpenStream(const OpenStream&) = delete;
  OpenStream& operator=(const OpenStream&) = delete;

 private:
  std::atomic<uint64_t>& count_;
};

// Logs quote at most this much of a request's identifiers (they may be megabytes).
constexpr size_t kIdBytes = 80;

}  // namespace

PlannerService::PlannerService(SessionManager* manager, const Tenants* tenants,
                               Metrics* metrics)
    : manager_(manager), tenants_(tenants), metrics_(metrics) {}

absl::StatusOr<std::string> PlannerService::Admit(grpc::ServerContext* context) const {
  if (draining_) {
    return WithReason(
        absl::UnavailableError("the server is shutting down; retry elsewhere"),
        "DRAINING");
  }
  const auto& metadata = context->client_metadata();
  auto it = metadata.find("authorization");
  const std::string authorization =
      it == metadata.end() ? std::string()
                           : std::string(it->second.data(), it->second.size());
  absl::StatusOr<std::string> tenant = tenants_->Authenticate(authorization);
  if (!tenant.ok()) return WithReason(tenant.status(), "UNAUTHENTICATED");
  return tenant;
}

StopFn PlannerService::StopWorkFor(grpc::ServerContext* context) const {
  return LimitedStop(StopFor(context), max_work_seconds_);
}

StopFn PlannerService::StopFor(grpc::ServerContext* context) const {
  return [this, context]() -> absl::Status {
    if (draining_) {
      return WithReason(absl::UnavailableError("the server is shutting down"),
                        "DRAINING");
    }
    const auto now = std::chrono::system_clock::now();
    if (context->deadline() <= now) {
      return absl::DeadlineExceededError("the call's deadline passed while solving");
    }
    if (context->IsCancelled()) {
      // gRPC cancels an expired call by its own timer, which can fire a little before
      // the system clock reaches the deadline: a cancellation that close to the
      // deadline is the deadline.
      if (context->deadline() - now < std::chrono::milliseconds(100)) {
        return absl::DeadlineExceededError("the call's deadline passed while solving");
      }
      return absl::CancelledError("the client cancelled the call");
    }
    return absl::OkStatus();
  };
}

grpc::Status PlannerService::Finish(const char* method, absl::Time start,
                                    const absl::Status& status,
                                    const std::string& session,
                                    const std::string& robot) const {
  const double seconds = absl::ToDoubleSeconds(absl::Now() - start);
  metrics_->CountRequest(method, CodeName(status.code()), seconds);
  if (!status.ok()) {
    const auto level = status.code() == absl::StatusCode::kInternal ||
                               status.code() == absl::StatusCode::kDataLoss
                           ? spdlog::level::err
                           : spdlog::level::info;
    spdlog::log(level, "{} session={} robot={} -> {} [{}] {}", method,
                QuoteExcerpt(session, kIdBytes), QuoteExcerpt(robot, kIdBytes),
                CodeName(status.code()), QuoteExcerpt(ReasonOf(status), kIdBytes),
                BoundedText(status.message()));
  } else {
    spdlog::debug("{} session={} robot={} -> OK in {:.3f} ms", method, session, robot,
                  seconds * 1e3);
  }
  return ToGrpcStatus(status);
}

grpc::Status PlannerService::UploadBlob(grpc::ServerContext* context,
                                        grpc::ServerReader<v1::UploadBlobRequest>* reader,
                                        v1::Blob* response) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  auto run = [&]() -> absl::Status {
    absl::StatusOr<std::string> tenant = Admit(context);
    if (!tenant.ok()) return tenant.status();
    v1::UploadBlobRequest message;
    if (!reader->Read(&message) || !message.has_header()) {
      return WithReason(
          WithField(absl::InvalidArgumentError("the first message must be the header"),
                    "header"),
          "BAD_UPLOAD");
    }
    const v1::UploadHeader header = message.header();
    if (!IsSha256Hex(header.sha256())) {
      return WithReason(WithField(absl::InvalidArgumentError(absl::StrCat(
                                      "`", header.sha256(),
                                      "` is not a SHA-256 (64 lowercase hex digits)")),
                                  "header.sha256"),
                        "BAD_UPLOAD");
    }
    const uint64_t limit = manager_->limits().max_model_bytes;
    if (header.size() > limit) {
      return WithReason(WithField(absl::ResourceExhaustedError(absl::StrCat(
                                      "the upload announces ", header.size(),
                                      " bytes; this server accepts at most ", limit)),
                                  "header.size"),
                        "MODEL_TOO_LARGE", {{"max_bytes", absl::StrCat(limit)}});
    }
    absl::StatusOr<bool> known = manager_->HasBlob(header.sha256());
    if (!known.ok()) return known.status();
    response->set_sha256(header.sha256());
    response->set_size(header.size());
    if (*known) {  // idempotent: nothing more to read
      response->set_deduplicated(true);
      return absl::OkStatus();
    }
    std::string data;
    data.reserve(header.size());
    Sha256 hash;
    while (reader->Read(&message)) {
      if (message.has_header()) {
        return WithReason(
            WithField(absl::InvalidArgumentError("a second header in one upload"),
                      "header"),
            "BAD_UPLOAD");
      }
      if (data.size() + message.chunk().size() > header.size()) {
        return WithReason(absl::FailedPreconditionError(
                              absl::StrCat("the upload sends more than the ",
                                           header.size(), " bytes its header announces")),
                          "SIZE_MISMATCH");
      }
      hash.Update(message.chunk());
      data += message.chunk();
      if (absl::Status s = StopFor(context)(); !s.ok()) return s;
    }
    if (context->IsCancelled()) return absl::CancelledError("the upload was cancelled");
    if (data.size() != header.size()) {
      return WithReason(absl::FailedPreconditionError(
                            absl::StrCat("truncated upload: ", data.size(), " of ",
                                         header.size(), " bytes arrived")),
                        "SIZE_MISMATCH");
    }
    const std::string digest = hash.HexDigest();
    if (digest != header.sha256()) {
      return WithReason(
          WithField(absl::FailedPreconditionError(absl::StrCat(
                        "the bytes hash to ", digest, ", not ", header.sha256())),
                    "header.sha256"),
          "SHA_MISMATCH");
    }
    return manager_->PutBlob(digest, data);
  };
  return Finish("UploadBlob", start, run());
}

grpc::Status PlannerService::ValidateSpecification(
    grpc::ServerContext* context, const v1::ValidateSpecificationRequest* request,
    v1::ValidateSpecificationResponse* response) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  if (!tenant.ok()) return Finish("ValidateSpecification", start, tenant.status());
  absl::StatusOr<v1::ValidateSpecificationResponse> validated =
      manager_->ValidateSpecification(request->specification(), StopWorkFor(context));
  const absl::Status status = validated.status();
  if (validated.ok()) *response = *std::move(validated);
  return Finish("ValidateSpecification", start, status);
}

grpc::Status PlannerService::CreateSession(
    grpc::ServerContext* context, const v1::CreateSessionRequest* request,
    grpc::ServerWriter<v1::CreateSessionResponse>* writer) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  if (!tenant.ok()) return Finish("CreateSession", start, tenant.status());
  auto progress = [&](const v1::Progress& p) {
    v1::CreateSessionResponse message;
    *message.mutable_progress() = p;
    writer->Write(message);  // a gone client shows up as cancellation
  };
  absl::StatusOr<v1::Session> session =
      manager_->CreateSession(*tenant, *request, progress, StopWorkFor(context));
  if (session.ok()) {
    v1::CreateSessionResponse message;
    *message.mutable_session() = *session;
    writer->Write(message);
    spdlog::info("session={} tenant={} created: {} product states, {} nodes{}{}",
                 session->id(), *tenant, session->sizes().product_states(),
                 session->sizes().preference_nodes(),
                 session->automaton_cache_hit() ? ", automaton from cache" : "",
                 session->plan_cache_hit() ? ", plan from cache" : "");
  }
  return Finish("CreateSession", start, session.status(),
                session.ok() ? session->id() : "");
}

grpc::Status PlannerService::GetSession(grpc::ServerContext* context,
                                        const v1::GetSessionRequest* request,
                                        v1::Session* response) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  absl::StatusOr<v1::Session> s =
      tenant.ok() ? manager_->GetSession(*tenant, request->session_id())
                  : absl::StatusOr<v1::Session>(tenant.status());
  const absl::Status status = s.status();
  if (s.ok()) *response = *std::move(s);
  return Finish("GetSession", start, status, request->session_id());
}

grpc::Status PlannerService::ListSessions(grpc::ServerContext* context,
                                          const v1::ListSessionsRequest* request,
                                          v1::ListSessionsResponse* response) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  absl::StatusOr<v1::ListSessionsResponse> page =
      tenant.ok() ? manager_->ListSessions(*tenant, *request)
                  : absl::StatusOr<v1::ListSessionsResponse>(tenant.status());
  const absl::Status status = page.status();
  if (page.ok()) *response = *std::move(page);
  return Finish("ListSessions", start, status);
}

grpc::Status PlannerService::DeleteSession(grpc::ServerContext* context,
                                           const v1::DeleteSessionRequest* request,
                                           v1::DeleteSessionResponse* /*response*/) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  const absl::Status s = tenant.ok()
                             ? manager_->DeleteSession(*tenant, request->session_id())
                             : tenant.status();
  return Finish("DeleteSession", start, s, request->session_id());
}

grpc::Status PlannerService::CreateRobot(grpc::ServerContext* context,
                                         const v1::CreateRobotRequest* request,
                                         v1::Robot* response) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  absl::StatusOr<v1::Robot> r =
      tenant.ok() ? manager_->CreateRobot(*tenant, *request, StopFor(context))
                  : absl::StatusOr<v1::Robot>(tenant.status());
  const absl::Status status = r.status();
  if (r.ok()) *response = *std::move(r);
  return Finish("CreateRobot", start, status, request->session_id(),
                status.ok() ? response->robot_id() : request->robot_id());
}

grpc::Status PlannerService::GetRobot(grpc::ServerContext* context,
                                      const v1::GetRobotRequest* request,
                                      v1::Robot* response) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  absl::StatusOr<v1::Robot> r =
      tenant.ok() ? manager_->GetRobot(*tenant, request->session_id(),
                                       request->robot_id(), StopFor(context))
                  : absl::StatusOr<v1::Robot>(tenant.status());
  const absl::Status status = r.status();
  if (r.ok()) *response = *std::move(r);
  return Finish("GetRobot", start, status, request->session_id(), request->robot_id());
}

grpc::Status PlannerService::ListRobots(grpc::ServerContext* context,
                                        const v1::ListRobotsRequest* request,
                                        v1::ListRobotsResponse* response) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  absl::StatusOr<v1::ListRobotsResponse> page =
      tenant.ok() ? manager_->ListRobots(*tenant, *request)
                  : absl::StatusOr<v1::ListRobotsResponse>(tenant.status());
  const absl::Status status = page.status();
  if (page.ok()) *response = *std::move(page);
  return Finish("ListRobots", start, status, request->session_id());
}

grpc::Status PlannerService::DeleteRobot(grpc::ServerContext* context,
                                         const v1::DeleteRobotRequest* request,
                                         v1::DeleteRobotResponse* /*response*/) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  const absl::Status s =
      tenant.ok()
          ? manager_->DeleteRobot(*tenant, request->session_id(), request->robot_id())
          : tenant.status();
  return Finish("DeleteRobot", start, s, request->session_id(), request->robot_id());
}

grpc::Status PlannerService::GetAction(grpc::ServerContext* context,
                                       const v1::GetActionRequest* request,
                                       v1::ActionResponse* response) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  absl::StatusOr<v1::ActionResponse> a =
      tenant.ok() ? manager_->Act(*tenant, *request, StopFor(context))
                  : absl::StatusOr<v1::ActionResponse>(tenant.status());
  const absl::Status status = a.status();
  if (a.ok()) *response = *std::move(a);
  return Finish("GetAction", start, status, request->session_id(), request->robot_id());
}

namespace {

absl::Status MissingRobotId() {
  return WithReason(
      WithField(absl::InvalidArgumentError("a stream update needs a robot_id"),
                "robot_id"),
      "ROBOT_NOT_FOUND");
}

}  // namespace

void PlannerService::Report(const v1::RobotUpdate& update,
                            absl::StatusOr<v1::ActionResponse> result,
                            v1::StreamActionsResponse& out) const {
  out.set_robot_id(update.robot_id());
  out.set_seq(update.seq());
  metrics_->CountStreamUpdate(CodeName(result.status().code()));
  if (result.ok()) {
    *out.mutable_action() = *std::move(result);
    return;
  }
  *out.mutable_error() = ToRpcStatus(result.status());
  spdlog::info("stream update session={} robot={} seq={} -> {} [{}] {}",
               QuoteExcerpt(update.session_id(), kIdBytes),
               QuoteExcerpt(update.robot_id(), kIdBytes), update.seq(),
               CodeName(result.status().code()), ReasonOf(result.status()),
               BoundedText(result.status().message()));
}

grpc::Status PlannerService::StreamActions(
    grpc::ServerContext* context,
    grpc::ServerReaderWriter<v1::StreamActionsResponse, v1::RobotUpdate>* stream) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  if (!tenant.ok()) return Finish("StreamActions", start, tenant.status());
  const OpenStream open(open_streams_);
  const StopFn stop = StopFor(context);
  v1::RobotUpdate update;
  v1::StreamActionsResponse response;
  while (stream->Read(&update)) {
    if (absl::Status s = stop(); !s.ok()) return Finish("StreamActions", start, s);
    response.Clear();
    Report(update,
           update.robot_id().empty()
               ? absl::StatusOr<v1::ActionResponse>(MissingRobotId())
               : manager_->Act(*tenant, rpc::ActionRequestOf(update), stop),
           response);
    if (!stream->Write(response)) break;  // the client is gone
  }
  if (context->IsCancelled()) {
    return Finish("StreamActions", start,
                  absl::CancelledError("the stream was cancelled"));
  }
  return Finish("StreamActions", start, absl::OkStatus());
}

grpc::Status PlannerService::StreamActionBatches(
    grpc::ServerContext* context,
    grpc::ServerReaderWriter<v1::ActionBatch, v1::RobotUpdateBatch>* stream) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  if (!tenant.ok()) return Finish("StreamActionBatches", start, tenant.status());
  const OpenStream open(open_streams_);
  const StopFn stop = StopFor(context);
  const uint64_t limit = manager_->limits().max_batch_updates;
  v1::RobotUpdateBatch batch;
  v1::ActionBatch answer;
  while (stream->Read(&batch)) {
    if (absl::Status s = stop(); !s.ok()) return Finish("StreamActionBatches", start, s);
    answer.Clear();
    if (uint64_t(batch.updates_size()) > limit) {
      *answer.mutable_error() = ToRpcStatus(WithReason(
          WithField(
              absl::ResourceExhaustedError(absl::StrCat(
                  "a batch of ", batch.updates_size(), " updates exceeds the limit of ",
                  limit, " (--max-batch-updates); nothing was applied")),
              "updates"),
          "BATCH_TOO_LARGE"));
    } else {
      // Updates without a robot fail on their own; the others are applied together,
      // stored in one commit before the answer goes out.
      std::vector<v1::GetActionRequest> requests;
      requests.reserve(size_t(batch.updates_size()));
      for (const v1::RobotUpdate& update : batch.updates()) {
        if (!update.robot_id().empty()) requests.push_back(rpc::ActionRequestOf(update));
      }
      std::vector<absl::StatusOr<v1::ActionResponse>> results =
          manager_->ActBatch(*tenant, requests, stop);
      answer.mutable_results()->Reserve(batch.updates_size());
      size_t next = 0;
      for (const v1::RobotUpdate& update : batch.updates()) {
        Report(update,
               update.robot_id().empty()
                   ? absl::StatusOr<v1::ActionResponse>(MissingRobotId())
                   : std::move(results[next++]),
               *answer.add_results());
      }
    }
    if (!stream->Write(answer)) break;  // the client is gone
  }
  if (context->IsCancelled()) {
    return Finish("StreamActionBatches", start,
                  absl::CancelledError("the stream was cancelled"));
  }
  return Finish("StreamActionBatches", start, absl::OkStatus());
}

grpc::Status PlannerService::ExportAutomaton(grpc::ServerContext* context,
                                             const v1::ExportAutomatonRequest* request,
                                             v1::ExportAutomatonResponse* response) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  absl::StatusOr<v1::ExportAutomatonResponse> e =
      tenant.ok() ? manager_->ExportAutomaton(*tenant, *request)
                  : absl::StatusOr<v1::ExportAutomatonResponse>(tenant.status());
  const absl::Status status = e.status();
  if (e.ok()) *response = *std::move(e);
  return Finish("ExportAutomaton", start, status, request->session_id());
}

grpc::Status PlannerService::CompareOutcomes(grpc::ServerContext* context,
                                             const v1::CompareOutcomesRequest* request,
                                             v1::CompareOutcomesResponse* response) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  absl::StatusOr<v1::CompareOutcomesResponse> c =
      tenant.ok() ? manager_->CompareOutcomes(*tenant, *request)
                  : absl::StatusOr<v1::CompareOutcomesResponse>(tenant.status());
  const absl::Status status = c.status();
  if (c.ok()) *response = *std::move(c);
  return Finish("CompareOutcomes", start, status, request->session_id());
}

grpc::Status PlannerService::GetServerStatus(
    grpc::ServerContext* context, const v1::GetServerStatusRequest* /*request*/,
    v1::ServerStatus* response) {
  const CallScope scope(this);
  const absl::Time start = scope.start();
  absl::StatusOr<std::string> tenant = Admit(context);
  if (tenant.ok()) {
    *response = manager_->Status();
    response->set_version(OPPORTUNE_VERSION);
    response->set_serving(!draining_);
    response->set_open_streams(open_streams_);
  }
  return Finish("GetServerStatus", start, tenant.status());
}

}  // namespace opportune::server
