#include "server/planner_service.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/util/bounded_text.h"
#include "proto/status_details.h"
#include "server/content_hash.h"
#include "spdlog/spdlog.h"

namespace opportune::server {

using rpc::ReasonOf;
using rpc::ToGrpcStatus;
using rpc::WithField;
using rpc::WithReason;
namespace {

std::string CodeName(absl::StatusCode code) { return absl::StatusCodeToString(code); }

// Logs quote at most this much of a request's identifiers (they may be megabytes).
constexpr size_t kIdBytes = 80;

}  // namespace

PlannerService::PlannerService(SessionManager* manager, const Tenants* tenants,
                               Metrics* metrics, const StreamOptions& streams,
                               const CallPool::Options& calls)
    : manager_(manager),
      tenants_(tenants),
      metrics_(metrics),
      streams_(std::make_unique<ActionStreams>(
          streams, manager, metrics,
          StreamCalls{
              [this](grpc::ServerContextBase* context) { return Admit(context); },
              [this](grpc::ServerContextBase* context) { return StopFor(context); },
              [this](const char* method, absl::Time start, const absl::Status& status) {
                return Finish(method, start, status);
              }},
          draining_, in_flight_)),
      calls_(calls) {}

PlannerService::~PlannerService() = default;

absl::StatusOr<std::string> PlannerService::Admit(
    grpc::ServerContextBase* context) const {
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

StopFn PlannerService::StopWorkFor(grpc::ServerContextBase* context) const {
  return LimitedStop(StopFor(context), max_work_seconds_);
}

StopFn PlannerService::StopFor(grpc::ServerContextBase* context) const {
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

namespace {

// The response of a call that succeeded, and its status.
template <typename T>
absl::Status Into(absl::StatusOr<T> result, T* response) {
  if (!result.ok()) return result.status();
  *response = *std::move(result);
  return absl::OkStatus();
}

// What a queued request holds of the memory budget: its wire size is what it took to
// receive; the parsed message takes about as much again.
constexpr uint64_t kCallOverheadBytes = 1024;

}  // namespace

grpc::ServerUnaryReactor* PlannerService::Serve(grpc::CallbackServerContext* context,
                                                const char* method,
                                                const google::protobuf::Message& request,
                                                CallLog log, UnaryWork work) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const absl::Time start = absl::Now();
  ++in_flight_;
  auto finish = [this, reactor, method, start](const absl::Status& status,
                                               const CallLog& log) {
    reactor->Finish(Finish(method, start, status, log.session, log.robot));
    --in_flight_;
  };
  absl::StatusOr<MemoryLease> lease = manager_->memory().Reserve(
      2 * uint64_t(request.ByteSizeLong()) + kCallOverheadBytes, "a queued call");
  if (!lease.ok()) {
    finish(lease.status(), log);
    return reactor;
  }
  absl::Status queued = calls_.Submit([this, context, finish, lease = *std::move(lease),
                                       log, work = std::move(work)]() mutable {
    absl::StatusOr<std::string> tenant = Admit(context);
    // The call may have waited for a thread past its deadline or its client.
    absl::Status status = tenant.ok() ? StopFor(context)() : tenant.status();
    if (status.ok()) status = std::move(work)(*tenant, log);
    lease.Release();
    finish(status, log);
  });
  if (!queued.ok()) finish(queued, log);
  return reactor;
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

grpc::ServerUnaryReactor* PlannerService::ValidateSpecification(
    grpc::CallbackServerContext* context, const v1::ValidateSpecificationRequest* request,
    v1::ValidateSpecificationResponse* response) {
  return Serve(context, "ValidateSpecification", *request, {},
               [this, context, request, response](const std::string&, CallLog&) {
                 return Into(manager_->ValidateSpecification(request->specification(),
                                                             StopWorkFor(context)),
                             response);
               });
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

grpc::ServerUnaryReactor* PlannerService::GetSession(grpc::CallbackServerContext* context,
                                                     const v1::GetSessionRequest* request,
                                                     v1::Session* response) {
  return Serve(context, "GetSession", *request, {request->session_id(), ""},
               [this, request, response](const std::string& tenant, CallLog&) {
                 return Into(manager_->GetSession(tenant, request->session_id()),
                             response);
               });
}

grpc::ServerUnaryReactor* PlannerService::ListSessions(
    grpc::CallbackServerContext* context, const v1::ListSessionsRequest* request,
    v1::ListSessionsResponse* response) {
  return Serve(context, "ListSessions", *request, {},
               [this, request, response](const std::string& tenant, CallLog&) {
                 return Into(manager_->ListSessions(tenant, *request), response);
               });
}

grpc::ServerUnaryReactor* PlannerService::DeleteSession(
    grpc::CallbackServerContext* context, const v1::DeleteSessionRequest* request,
    v1::DeleteSessionResponse* /*response*/) {
  return Serve(context, "DeleteSession", *request, {request->session_id(), ""},
               [this, request](const std::string& tenant, CallLog&) {
                 return manager_->DeleteSession(tenant, request->session_id());
               });
}

grpc::ServerUnaryReactor* PlannerService::CreateRobot(
    grpc::CallbackServerContext* context, const v1::CreateRobotRequest* request,
    v1::Robot* response) {
  return Serve(
      context, "CreateRobot", *request, {request->session_id(), request->robot_id()},
      [this, context, request, response](const std::string& tenant, CallLog& log) {
        absl::Status status =
            Into(manager_->CreateRobot(tenant, *request, StopFor(context)), response);
        if (status.ok()) log.robot = response->robot_id();
        return status;
      });
}

grpc::ServerUnaryReactor* PlannerService::GetRobot(grpc::CallbackServerContext* context,
                                                   const v1::GetRobotRequest* request,
                                                   v1::Robot* response) {
  return Serve(context, "GetRobot", *request,
               {request->session_id(), request->robot_id()},
               [this, context, request, response](const std::string& tenant, CallLog&) {
                 return Into(manager_->GetRobot(tenant, request->session_id(),
                                                request->robot_id(), StopFor(context)),
                             response);
               });
}

grpc::ServerUnaryReactor* PlannerService::ListRobots(grpc::CallbackServerContext* context,
                                                     const v1::ListRobotsRequest* request,
                                                     v1::ListRobotsResponse* response) {
  return Serve(context, "ListRobots", *request, {request->session_id(), ""},
               [this, request, response](const std::string& tenant, CallLog&) {
                 return Into(manager_->ListRobots(tenant, *request), response);
               });
}

grpc::ServerUnaryReactor* PlannerService::DeleteRobot(
    grpc::CallbackServerContext* context, const v1::DeleteRobotRequest* request,
    v1::DeleteRobotResponse* /*response*/) {
  return Serve(
      context, "DeleteRobot", *request, {request->session_id(), request->robot_id()},
      [this, request](const std::string& tenant, CallLog&) {
        return manager_->DeleteRobot(tenant, request->session_id(), request->robot_id());
      });
}

grpc::ServerUnaryReactor* PlannerService::GetAction(grpc::CallbackServerContext* context,
                                                    const v1::GetActionRequest* request,
                                                    v1::ActionResponse* response) {
  return Serve(context, "GetAction", *request,
               {request->session_id(), request->robot_id()},
               [this, context, request, response](const std::string& tenant, CallLog&) {
                 return Into(manager_->Act(tenant, *request, StopFor(context)), response);
               });
}

grpc::ServerBidiReactor<v1::RobotUpdate, v1::StreamActionsResponse>*
PlannerService::StreamActions(grpc::CallbackServerContext* context) {
  return streams_->StreamActions(context);
}

grpc::ServerBidiReactor<v1::RobotUpdateBatch, v1::ActionBatch>*
PlannerService::StreamActionBatches(grpc::CallbackServerContext* context) {
  return streams_->StreamActionBatches(context);
}

void PlannerService::StartDraining() {
  draining_ = true;
  streams_->StopAll();
}

grpc::ServerUnaryReactor* PlannerService::ExportAutomaton(
    grpc::CallbackServerContext* context, const v1::ExportAutomatonRequest* request,
    v1::ExportAutomatonResponse* response) {
  return Serve(context, "ExportAutomaton", *request, {request->session_id(), ""},
               [this, request, response](const std::string& tenant, CallLog&) {
                 return Into(manager_->ExportAutomaton(tenant, *request), response);
               });
}

grpc::ServerUnaryReactor* PlannerService::CompareOutcomes(
    grpc::CallbackServerContext* context, const v1::CompareOutcomesRequest* request,
    v1::CompareOutcomesResponse* response) {
  return Serve(context, "CompareOutcomes", *request, {request->session_id(), ""},
               [this, request, response](const std::string& tenant, CallLog&) {
                 return Into(manager_->CompareOutcomes(tenant, *request), response);
               });
}

grpc::ServerUnaryReactor* PlannerService::GetServerStatus(
    grpc::CallbackServerContext* context, const v1::GetServerStatusRequest* request,
    v1::ServerStatus* response) {
  return Serve(context, "GetServerStatus", *request, {},
               [this, response](const std::string&, CallLog&) {
                 *response = manager_->Status();
                 response->set_version(OPPORTUNE_VERSION);
                 response->set_serving(!draining_);
                 response->set_open_streams(streams_->open());
                 response->set_queued_calls(calls_.queued());
                 return absl::OkStatus();
               });
}

}  // namespace opportune::server
