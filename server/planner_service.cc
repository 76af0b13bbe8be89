#include "server/planner_service.h"

#include <algorithm>
#include <deque>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "absl/types/span.h"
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

// Logs quote at most this much of a request's identifiers (they may be megabytes).
constexpr size_t kIdBytes = 80;

}  // namespace

PlannerService::PlannerService(SessionManager* manager, const Tenants* tenants,
                               Metrics* metrics, const StreamOptions& streams,
                               const CallPool::Options& calls)
    : manager_(manager),
      tenants_(tenants),
      metrics_(metrics),
      stream_options_(streams),
      streams_(std::make_unique<Streams>(streams, draining_, open_streams_)),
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

void PlannerService::AnswerUpdates(const std::string& tenant,
                                   absl::Span<const v1::RobotUpdate> updates,
                                   const StopFn& stop,
                                   absl::Span<v1::StreamActionsResponse> out) const {
  if (updates.size() == 1) {
    const v1::RobotUpdate& update = updates[0];
    Report(update,
           update.robot_id().empty()
               ? absl::StatusOr<v1::ActionResponse>(MissingRobotId())
               : manager_->Act(tenant, rpc::ActionRequestOf(update), stop),
           out[0]);
    return;
  }
  // Updates that arrived while the stream's previous work ran: decided in order as
  // one Act each would decide them, and stored in one commit (SessionManager::
  // ActBatch) before any of their answers goes out.
  std::vector<v1::GetActionRequest> requests;
  requests.reserve(updates.size());
  for (const v1::RobotUpdate& update : updates) {
    if (!update.robot_id().empty()) requests.push_back(rpc::ActionRequestOf(update));
  }
  std::vector<absl::StatusOr<v1::ActionResponse>> results =
      manager_->ActBatch(tenant, requests, stop);
  size_t next = 0;
  for (size_t i = 0; i < updates.size(); ++i) {
    Report(updates[i],
           updates[i].robot_id().empty()
               ? absl::StatusOr<v1::ActionResponse>(MissingRobotId())
               : std::move(results[next++]),
           out[i]);
  }
}

void PlannerService::AnswerBatches(const std::string& tenant,
                                   absl::Span<const v1::RobotUpdateBatch> batches,
                                   const StopFn& stop,
                                   absl::Span<v1::ActionBatch> out) const {
  const uint64_t limit = manager_->limits().max_batch_updates;
  for (size_t b = 0; b < batches.size(); ++b) {
    const v1::RobotUpdateBatch& batch = batches[b];
    v1::ActionBatch& answer = out[b];
    if (uint64_t(batch.updates_size()) > limit) {
      *answer.mutable_error() = ToRpcStatus(WithReason(
          WithField(
              absl::ResourceExhaustedError(absl::StrCat(
                  "a batch of ", batch.updates_size(), " updates exceeds the limit of ",
                  limit, " (--max-batch-updates); nothing was applied")),
              "updates"),
          "BATCH_TOO_LARGE"));
      continue;
    }
    // Updates without a robot fail on their own; the others are applied together,
    // stored in one commit before the answer goes out.
    std::vector<v1::GetActionRequest> requests;
    requests.reserve(size_t(batch.updates_size()));
    for (const v1::RobotUpdate& update : batch.updates()) {
      if (!update.robot_id().empty()) requests.push_back(rpc::ActionRequestOf(update));
    }
    std::vector<absl::StatusOr<v1::ActionResponse>> results =
        manager_->ActBatch(tenant, requests, stop);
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
}

// One open action stream, as the registry, the workers and the idle sweep see it.
class PlannerService::Stream {
 public:
  virtual ~Stream() = default;
  // On a stream worker: the work of the stream's next message, and its answer queued
  // for writing. True when another message of the stream is ready after it: the
  // stream is still the worker's, to run again or to put back in the queue.
  virtual bool Work() = 0;
  // Ends the stream with `status`: at once when it is waiting for a message, else
  // once the message in work is answered. With `idle_before` (not InfiniteFuture),
  // only a stream that has received no message since then and has none in work.
  virtual void Stop(const absl::Status& status, absl::Time idle_before) = 0;
  const std::string& tenant() const { return tenant_; }

 protected:
  std::string tenant_;
};

// The open streams (for the limits, the drain and the idle sweep), the workers that
// run their messages, and the idle sweep's thread.
class PlannerService::Streams {
 public:
  Streams(const StreamOptions& options, const std::atomic<bool>& draining,
          std::atomic<uint64_t>& open_count)
      : options_(options),
        per_tenant_limit_(options.max_streams_per_tenant > 0
                              ? options.max_streams_per_tenant
                              : options.max_streams),
        draining_(draining),
        open_count_(open_count) {
    const int workers = std::max(1, options.workers);
    workers_.reserve(size_t(workers));
    try {
      for (int i = 0; i < workers; ++i) workers_.emplace_back([this] { Work(); });
      if (options.idle_seconds > 0) sweeper_ = std::thread([this] { Sweep(); });
    } catch (const std::system_error&) {
      // The system has no thread to give (a pids limit): stop the threads that
      // started rather than leave them joinable, and let the server refuse to start.
      Stop();
      throw;
    }
  }

  ~Streams() { Stop(); }

  Streams(const Streams&) = delete;
  Streams& operator=(const Streams&) = delete;

  // Counts the stream as open, or says why it may not open.
  absl::Status Open(Stream* stream) {
    absl::MutexLock lock(&mu_);
    // Checked here too: a stream admitted just before the drain began is either seen
    // by StopAll or sees the flag.
    if (draining_) return DrainingStatus();
    if (open_.size() >= options_.max_streams) {
      return WithReason(
          absl::ResourceExhaustedError(absl::StrCat(
              "this server has ", open_.size(),
              " action streams open, its limit (--max-streams); retry later or on "
              "another replica")),
          "TOO_MANY_STREAMS",
          {{"max_streams", absl::StrCat(options_.max_streams)}, {"scope", "server"}});
    }
    uint64_t& mine = per_tenant_[stream->tenant()];
    if (mine >= per_tenant_limit_) {
      return WithReason(
          absl::ResourceExhaustedError(absl::StrCat(
              "tenant `", QuoteExcerpt(stream->tenant(), kIdBytes), "` has ", mine,
              " action streams open, its limit (--max-streams-per-tenant); close "
              "some or retry later")),
          "TOO_MANY_STREAMS",
          {{"max_streams", absl::StrCat(per_tenant_limit_)}, {"scope", "tenant"}});
    }
    ++mine;
    open_.insert(stream);
    ++open_count_;
    return absl::OkStatus();
  }

  void Close(Stream* stream) {
    absl::MutexLock lock(&mu_);
    if (open_.erase(stream) == 0) return;
    --open_count_;
    auto it = per_tenant_.find(stream->tenant());
    if (it != per_tenant_.end() && --it->second == 0) per_tenant_.erase(it);
  }

  // Queues the stream's next message for a worker.
  void Schedule(Stream* stream) {
    absl::MutexLock lock(&queue_mu_);
    queue_.push_back(stream);
  }

  // On a gRPC callback thread, for a stream whose messages wait: works on them right
  // there, for as long as the stream has messages ready, if fewer than max_inline_
  // callback threads are doing so; else queues them for a worker. Work here saves
  // two thread switches per message, which on small updates cost more than the
  // update; keeping at least one callback thread free of it keeps every other
  // stream's reads and writes going while an update waits on the store or rebuilds a
  // plan (its own stream is then the only one held up).
  void Run(Stream* stream) {
    int busy = inline_.load(std::memory_order_relaxed);
    do {
      if (busy >= max_inline_) return Schedule(stream);
    } while (!inline_.compare_exchange_weak(busy, busy + 1));
    while (stream->Work()) {
    }
    --inline_;
  }

  void StopAll(const absl::Status& status) {
    absl::MutexLock lock(&mu_);
    for (Stream* stream : open_) stream->Stop(status, absl::InfiniteFuture());
  }

  static absl::Status DrainingStatus() {
    return WithReason(
        absl::UnavailableError("the server is shutting down; retry elsewhere"),
        "DRAINING");
  }

 private:
  // Streams take turns: a stream with more messages ready keeps its worker only
  // while no other stream waits.
  void Work() {
    for (;;) {
      Stream* stream = nullptr;
      {
        absl::MutexLock lock(&queue_mu_);
        queue_mu_.Await(absl::Condition(this, &Streams::HasWorkOrStopping));
        if (queue_.empty()) return;  // stopping, and nothing left
        stream = queue_.front();
        queue_.pop_front();
      }
      while (stream->Work()) {
        absl::MutexLock lock(&queue_mu_);
        if (!queue_.empty()) {
          queue_.push_back(stream);
          break;
        }
      }
    }
  }

  void Stop() {
    {
      absl::MutexLock lock(&sweep_mu_);
      sweep_stop_ = true;
    }
    if (sweeper_.joinable()) sweeper_.join();
    {
      absl::MutexLock lock(&queue_mu_);
      stopping_ = true;
    }
    for (std::thread& t : workers_) t.join();  // after what is queued has run
    workers_.clear();
  }

  bool HasWorkOrStopping() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(queue_mu_) {
    return stopping_ || !queue_.empty();
  }

  // Every quarter of the idle time (at least every second), ends the streams that
  // have been idle for longer.
  void Sweep() {
    const absl::Duration idle = absl::Seconds(options_.idle_seconds);
    const absl::Duration every =
        std::clamp(idle / 4, absl::Milliseconds(10), absl::Seconds(1));
    const absl::Status status = WithReason(
        absl::UnavailableError(absl::StrCat(
            "the stream sent no message for ", options_.idle_seconds,
            " s (--stream-idle-seconds) and was closed; open a new one when there is "
            "something to send")),
        "STREAM_IDLE", {{"idle_seconds", absl::StrCat(options_.idle_seconds)}});
    absl::MutexLock lock(&sweep_mu_);
    while (!sweep_mu_.AwaitWithTimeout(absl::Condition(&sweep_stop_), every)) {
      const absl::Time before = absl::Now() - idle;
      absl::MutexLock registry(&mu_);
      for (Stream* stream : open_) stream->Stop(status, before);
    }
  }

  const StreamOptions options_;
  const uint64_t per_tenant_limit_;
  const std::atomic<bool>& draining_;
  std::atomic<uint64_t>& open_count_;

  // The registry. A stream leaves it in OnDone, just before it is deleted: holding
  // mu_ keeps every stream in it alive.
  absl::Mutex mu_;
  absl::flat_hash_set<Stream*> open_ ABSL_GUARDED_BY(mu_);
  absl::flat_hash_map<std::string, uint64_t> per_tenant_ ABSL_GUARDED_BY(mu_);

  // gRPC 1.51 runs callbacks on clamp(cores / 2, 2, 16) threads of its own (which
  // also poll the connections); work may occupy all of them but one.
  const int max_inline_ =
      std::max(1, std::clamp(int(std::thread::hardware_concurrency()) / 2, 2, 16) - 1);
  std::atomic<int> inline_{0};
  absl::Mutex queue_mu_;
  std::deque<Stream*> queue_ ABSL_GUARDED_BY(queue_mu_);
  bool stopping_ ABSL_GUARDED_BY(queue_mu_) = false;
  std::vector<std::thread> workers_;

  absl::Mutex sweep_mu_;
  bool sweep_stop_ ABSL_GUARDED_BY(sweep_mu_) = false;
  std::thread sweeper_;
};

// A bidirectional action stream on the callback API.
//
// At most one read is outstanding. Messages that arrive while the stream's previous
// work runs wait, up to `max_group` of them, and reading stops until they are taken:
// a client that sends faster than it is answered is held back by flow control. They
// are then worked on together (StreamActions: one commit for the group), and their
// answers are written in order, one write outstanding; the answers of a group but
// the last go out with the buffer hint, so that a group costs the socket one send.
// Finish comes only once no work runs and every answer is written (or writing
// failed), so a worker never touches a finished stream.
template <typename Request, typename Response>
class StreamReactor final : public grpc::ServerBidiReactor<Request, Response>,
                            public PlannerService::Stream {
 public:
  using Answer = void (PlannerService::*)(const std::string& tenant,
                                          absl::Span<const Request> messages,
                                          const StopFn& stop,
                                          absl::Span<Response> out) const;

  StreamReactor(PlannerService* service, grpc::CallbackServerContext* context,
                const char* method, Answer answer, size_t max_group)
      : service_(service),
        context_(context),
        method_(method),
        answer_fn_(answer),
        max_group_(max_group),
        start_(absl::Now()),
        stop_(service->StopFor(context)),
        last_message_(start_) {
    ++service_->in_flight_;  // until OnDone, as CallScope counts a handler
  }

  // Admission (drain, authentication, the stream limits), then the first read.
  void Start() {
    absl::StatusOr<std::string> tenant = service_->Admit(context_);
    if (!tenant.ok()) return FinishWith(tenant.status());
    tenant_ = *std::move(tenant);
    if (absl::Status s = service_->streams_->Open(this); !s.ok()) return FinishWith(s);
    Next next;
    {
      absl::MutexLock lock(&mu_);
      registered_ = true;
      started_ = true;
      next = Pump(/*on_worker=*/false);
    }
    Then(next);
  }

  void OnReadDone(bool ok) override {
    Next next;
    {
      absl::MutexLock lock(&mu_);
      reading_ = false;
      if (!ok) {
        read_done_ = true;  // the client half-closed, or the call is over
      } else {
        last_message_ = absl::Now();
        if (!ending_) {
          ready_.emplace_back();
          if (!spare_requests_.empty()) {  // parsed into next: its strings reused
            ready_.back().Swap(&spare_requests_.back());
            spare_requests_.pop_back();
          }
          ready_.back().Swap(&incoming_);
        }
      }
      next = Pump(/*on_worker=*/false);
    }
    Then(next);
  }

  void OnWriteDone(bool ok) override {
    Next next;
    {
      absl::MutexLock lock(&mu_);
      writing_ = false;
      if (ok) {
        spare_.emplace_back();
        spare_.back().Swap(&answers_.front());
        answers_.pop_front();
      } else {  // the client is gone
        write_failed_ = true;
        End(context_->IsCancelled() ? absl::CancelledError("the stream was cancelled")
                                    : absl::OkStatus());
      }
      next = Pump(/*on_worker=*/false);
    }
    Then(next);
  }

  void OnDone() override {
    bool registered = false;
    {
      absl::MutexLock lock(&mu_);
      registered = registered_;
    }
    if (registered) service_->streams_->Close(this);
    --service_->in_flight_;
    delete this;
  }

  bool Work() override {
    // current_ and work_answers_ are the worker's alone while in_pool_. Answers are
    // built in messages used before (Clear keeps what they allocated).
    if (work_answers_.size() < current_.size()) work_answers_.resize(current_.size());
    for (size_t i = 0; i < current_.size(); ++i) work_answers_[i].Clear();
    (service_->*answer_fn_)(tenant_, current_, stop_,
                            absl::MakeSpan(work_answers_.data(), current_.size()));
    Next next;
    {
      absl::MutexLock lock(&mu_);
      in_pool_ = false;
      for (size_t i = 0; i < current_.size(); ++i) {
        answers_.emplace_back();
        if (!spare_.empty()) {
          answers_.back().Swap(&spare_.back());
          spare_.pop_back();
        }
        answers_.back().Swap(&work_answers_[i]);
      }
      for (Request& request : current_) {
        spare_requests_.emplace_back();
        spare_requests_.back().Swap(&request);
      }
      current_.clear();
      next = Pump(/*on_worker=*/true);
    }
    const bool more = next.more;
    Then(next);
    return more;
  }

  void Stop(const absl::Status& status, absl::Time idle_before) override {
    Next next;
    {
      absl::MutexLock lock(&mu_);
      bool cancel = false;
      if (idle_before != absl::InfiniteFuture()) {
        if (ending_ || in_pool_ || !ready_.empty() || last_message_ >= idle_before) {
          return;
        }
        // An answer the client does not read would hold the finish back forever.
        cancel = writing_;
      }
      End(status);
      next = Pump(/*on_worker=*/false);
      next.cancel = cancel;
    }
    Then(next);
  }

 private:
  // What to do once mu_ is released.
  struct Next {
    bool schedule = false;  // current_ holds messages for a worker
    bool more = false;      // the same, for the worker that called Work
    bool cancel = false;    // cancel the call (a write that does not complete)
    bool finish = false;    // Finish with `status`
    absl::Status status;
  };

  // The first reason to stop wins.
  void End(const absl::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (ending_) return;
    ending_ = true;
    end_ = status;
  }

  // Starts whatever the stream's state allows: work, a read, a write, the finish.
  Next Pump(bool on_worker) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    Next next;
    if (!started_) return next;
    if (write_failed_) answers_.clear();
    if (ending_) ready_.clear();  // read but not applied, as before a drain
    if (!ready_.empty() && !in_pool_ && answers_.size() <= max_group_) {
      // The stop function as the synchronous handler polled it after each read:
      // drain, deadline, cancellation.
      if (absl::Status s = stop_(); !s.ok()) {
        End(s);
        ready_.clear();
      } else {
        current_.swap(ready_);  // ready_ gets the empty vector, its capacity kept
        in_pool_ = true;
        (on_worker ? next.more : next.schedule) = true;
      }
    }
    if (!reading_ && ready_.size() < max_group_ && !read_done_ && !ending_) {
      reading_ = true;
      this->StartRead(&incoming_);
    }
    if (!writing_ && !answers_.empty()) {
      writing_ = true;
      grpc::WriteOptions options;
      if (answers_.size() > 1) options.set_buffer_hint();  // the next follows at once
      this->StartWrite(&answers_.front(), options);
    }
    if (!finished_ && !in_pool_ && !writing_ && answers_.empty() &&
        (ending_ || (read_done_ && ready_.empty()))) {
      finished_ = true;
      next.finish = true;
      if (ending_) {
        next.status = end_;
      } else if (context_->IsCancelled()) {
        next.status = absl::CancelledError("the stream was cancelled");
      }
    }
    return next;
  }

  void Then(const Next& next) {
    if (next.schedule) return service_->streams_->Run(this);
    if (next.cancel) context_->TryCancel();
    if (next.finish) FinishWith(next.status);  // last: OnDone may follow at once
  }

  void FinishWith(const absl::Status& status) {
    this->Finish(service_->Finish(method_, start_, status));
  }

  PlannerService* const service_;
  grpc::CallbackServerContext* const context_;
  const char* const method_;
  const Answer answer_fn_;
  const size_t max_group_;
  const absl::Time start_;
  const StopFn stop_;

  Request incoming_;                    // the outstanding read's (gRPC's until done)
  std::vector<Request> current_;        // in work (the worker's while in_pool_)
  std::vector<Response> work_answers_;  // their answers, being built (the same)

  absl::Mutex mu_;
  bool started_ ABSL_GUARDED_BY(mu_) = false;
  bool registered_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<Request> ready_ ABSL_GUARDED_BY(mu_);  // read, waiting for work
  bool in_pool_ ABSL_GUARDED_BY(mu_) = false;
  bool reading_ ABSL_GUARDED_BY(mu_) = false;
  bool read_done_ ABSL_GUARDED_BY(mu_) = false;
  std::deque<Response> answers_ ABSL_GUARDED_BY(mu_);         // front: being written
  std::vector<Response> spare_ ABSL_GUARDED_BY(mu_);          // written, for reuse
  std::vector<Request> spare_requests_ ABSL_GUARDED_BY(mu_);  // answered, the same
  bool writing_ ABSL_GUARDED_BY(mu_) = false;
  bool write_failed_ ABSL_GUARDED_BY(mu_) = false;
  bool ending_ ABSL_GUARDED_BY(mu_) = false;
  absl::Status end_ ABSL_GUARDED_BY(mu_);
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  absl::Time last_message_ ABSL_GUARDED_BY(mu_);
};

grpc::ServerBidiReactor<v1::RobotUpdate, v1::StreamActionsResponse>*
PlannerService::StreamActions(grpc::CallbackServerContext* context) {
  auto* reactor = new StreamReactor<v1::RobotUpdate, v1::StreamActionsResponse>(
      this, context, "StreamActions", &PlannerService::AnswerUpdates,
      size_t(std::max(1, stream_options_.group_updates)));
  reactor->Start();
  return reactor;
}

grpc::ServerBidiReactor<v1::RobotUpdateBatch, v1::ActionBatch>*
PlannerService::StreamActionBatches(grpc::CallbackServerContext* context) {
  // A batch is one commit already: its stream takes one message at a time.
  auto* reactor = new StreamReactor<v1::RobotUpdateBatch, v1::ActionBatch>(
      this, context, "StreamActionBatches", &PlannerService::AnswerBatches, 1);
  reactor->Start();
  return reactor;
}

void PlannerService::StartDraining() {
  draining_ = true;
  streams_->StopAll(Streams::DrainingStatus());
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
                 response->set_open_streams(open_streams_);
                 response->set_queued_calls(calls_.queued());
                 return absl::OkStatus();
               });
}

}  // namespace opportune::server
