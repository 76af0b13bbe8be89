#include "server/action_streams.h"

#include <algorithm>
#include <system_error>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "core/util/bounded_text.h"
#include "proto/robot_update.h"
#include "proto/status_details.h"
#include "spdlog/spdlog.h"

namespace opportune::server {

using rpc::ReasonOf;
using rpc::ToRpcStatus;
using rpc::WithField;
using rpc::WithReason;

namespace {

// Logs quote at most this much of a request's identifiers (they may be megabytes), as
// the service's own.
constexpr size_t kStreamIdBytes = 80;

absl::Status MissingRobotId() {
  return WithReason(
      WithField(absl::InvalidArgumentError("a stream update needs a robot_id"),
                "robot_id"),
      "ROBOT_NOT_FOUND");
}

}  // namespace

// One open action stream, as the registry, the workers and the idle sweep see it.
class ActionStreams::Stream {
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

ActionStreams::ActionStreams(const StreamOptions& options, SessionManager* manager,
                             Metrics* metrics, StreamCalls calls,
                             const std::atomic<bool>& draining,
                             std::atomic<int>& in_flight)
    : options_(options),
      per_tenant_limit_(options.max_streams_per_tenant > 0
                            ? options.max_streams_per_tenant
                            : options.max_streams),
      manager_(manager),
      metrics_(metrics),
      calls_(std::move(calls)),
      draining_(draining),
      in_flight_(in_flight),
      max_inline_(std::max(
          1, std::clamp(int(std::thread::hardware_concurrency()) / 2, 2, 16) - 1)) {
  const int workers = std::max(1, options.workers);
  workers_.reserve(size_t(workers));
  try {
    for (int i = 0; i < workers; ++i) workers_.emplace_back([this] { Work(); });
    if (options.idle_seconds > 0) sweeper_ = std::thread([this] { Sweep(); });
  } catch (const std::system_error&) {
    // The system has no thread to give (a pids limit): stop the threads that started
    // rather than leave them joinable, and let the server refuse to start.
    StopThreads();
    throw;
  }
}

ActionStreams::~ActionStreams() { StopThreads(); }

void ActionStreams::StopThreads() {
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

absl::Status ActionStreams::Open(Stream* stream) {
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
            "tenant `", QuoteExcerpt(stream->tenant(), kStreamIdBytes), "` has ", mine,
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

void ActionStreams::Close(Stream* stream) {
  absl::MutexLock lock(&mu_);
  if (open_.erase(stream) == 0) return;
  --open_count_;
  auto it = per_tenant_.find(stream->tenant());
  if (it != per_tenant_.end() && --it->second == 0) per_tenant_.erase(it);
}

void ActionStreams::Schedule(Stream* stream) {
  absl::MutexLock lock(&queue_mu_);
  queue_.push_back(stream);
}

// Work here saves two thread switches per message, which on small updates cost more
// than the update; keeping at least one callback thread free of it keeps every other
// stream's reads and writes going while an update waits on the store or rebuilds a
// plan (its own stream is then the only one held up).
void ActionStreams::Run(Stream* stream) {
  int busy = inline_.load(std::memory_order_relaxed);
  do {
    if (busy >= max_inline_) return Schedule(stream);
  } while (!inline_.compare_exchange_weak(busy, busy + 1));
  while (stream->Work()) {
  }
  --inline_;
}

void ActionStreams::StopAll() {
  const absl::Status status = DrainingStatus();
  absl::MutexLock lock(&mu_);
  for (Stream* stream : open_) stream->Stop(status, absl::InfiniteFuture());
}

absl::Status ActionStreams::DrainingStatus() {
  return WithReason(
      absl::UnavailableError("the server is shutting down; retry elsewhere"), "DRAINING");
}

// Streams take turns: a stream with more messages ready keeps its worker only while
// no other stream waits.
void ActionStreams::Work() {
  for (;;) {
    Stream* stream = nullptr;
    {
      absl::MutexLock lock(&queue_mu_);
      queue_mu_.Await(absl::Condition(this, &ActionStreams::HasWorkOrStopping));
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

bool ActionStreams::HasWorkOrStopping() const { return stopping_ || !queue_.empty(); }

// Every quarter of the idle time (at least every second), ends the streams that have
// been idle for longer.
void ActionStreams::Sweep() {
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

void ActionStreams::Report(const v1::RobotUpdate& update,
                           absl::StatusOr<v1::ActionResponse> result,
                           v1::StreamActionsResponse& out) const {
  out.set_robot_id(update.robot_id());
  out.set_seq(update.seq());
  metrics_->CountStreamUpdate(absl::StatusCodeToString(result.status().code()));
  if (result.ok()) {
    *out.mutable_action() = *std::move(result);
    return;
  }
  *out.mutable_error() = ToRpcStatus(result.status());
  spdlog::info("stream update session={} robot={} seq={} -> {} [{}] {}",
               QuoteExcerpt(update.session_id(), kStreamIdBytes),
               QuoteExcerpt(update.robot_id(), kStreamIdBytes), update.seq(),
               absl::StatusCodeToString(result.status().code()),
               ReasonOf(result.status()), BoundedText(result.status().message()));
}

void ActionStreams::AnswerUpdates(const std::string& tenant,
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

void ActionStreams::AnswerBatches(const std::string& tenant,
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
class ActionStreams::Reactor final : public grpc::ServerBidiReactor<Request, Response>,
                                     public ActionStreams::Stream {
 public:
  using Answer = void (ActionStreams::*)(const std::string& tenant,
                                         absl::Span<const Request> messages,
                                         const StopFn& stop,
                                         absl::Span<Response> out) const;

  Reactor(ActionStreams* streams, grpc::CallbackServerContext* context,
          const char* method, Answer answer, size_t max_group)
      : streams_(streams),
        context_(context),
        method_(method),
        answer_fn_(answer),
        max_group_(max_group),
        start_(absl::Now()),
        stop_(streams->calls_.stop_for(context)),
        last_message_(start_) {
    ++streams_->in_flight_;  // until OnDone, as the service counts a handler
  }

  // Admission (drain, authentication, the stream limits), then the first read.
  void Start() {
    absl::StatusOr<std::string> tenant = streams_->calls_.admit(context_);
    if (!tenant.ok()) return FinishWith(tenant.status());
    tenant_ = *std::move(tenant);
    if (absl::Status s = streams_->Open(this); !s.ok()) return FinishWith(s);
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
    if (registered) streams_->Close(this);
    --streams_->in_flight_;
    delete this;
  }

  bool Work() override {
    // current_ and work_answers_ are the worker's alone while in_pool_. Answers are
    // built in messages used before (Clear keeps what they allocated).
    if (work_answers_.size() < current_.size()) work_answers_.resize(current_.size());
    for (size_t i = 0; i < current_.size(); ++i) work_answers_[i].Clear();
    (streams_->*answer_fn_)(tenant_, current_, stop_,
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
    if (next.schedule) return streams_->Run(this);
    if (next.cancel) context_->TryCancel();
    if (next.finish) FinishWith(next.status);  // last: OnDone may follow at once
  }

  void FinishWith(const absl::Status& status) {
    this->Finish(streams_->calls_.finish(method_, start_, status));
  }

  ActionStreams* const streams_;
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
ActionStreams::StreamActions(grpc::CallbackServerContext* context) {
  auto* reactor = new Reactor<v1::RobotUpdate, v1::StreamActionsResponse>(
      this, context, "StreamActions", &ActionStreams::AnswerUpdates,
      size_t(std::max(1, options_.group_updates)));
  reactor->Start();
  return reactor;
}

grpc::ServerBidiReactor<v1::RobotUpdateBatch, v1::ActionBatch>*
ActionStreams::StreamActionBatches(grpc::CallbackServerContext* context) {
  // A batch is one commit already: its stream takes one message at a time.
  auto* reactor = new Reactor<v1::RobotUpdateBatch, v1::ActionBatch>(
      this, context, "StreamActionBatches", &ActionStreams::AnswerBatches, 1);
  reactor->Start();
  return reactor;
}

}  // namespace opportune::server
