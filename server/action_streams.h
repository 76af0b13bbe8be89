// The two action streams, StreamActions and StreamActionBatches, on gRPC's callback
// API: an open stream holds no thread. Each keeps one read outstanding; the work of
// its messages (SessionManager::Act / ActBatch, which may wait on the store or rebuild
// a session's plan) runs on the gRPC callback thread that received them while all but
// one of those threads are free, else on a small pool of stream workers: a slow update
// holds up its own stream, never the others' reads and writes. Updates that arrive on
// a StreamActions stream while its earlier ones are decided are decided together and
// stored in one commit; their answers go out in order.
//
// ActionStreams also keeps the streams' limits (in all and per tenant), ends the
// streams idle for too long, and ends every open stream when the server drains.
// PlannerService owns it and hands it the two methods; admission, the stop polled in
// the work, and the count and log of a finished call are the service's (StreamCalls).
#ifndef OPPORTUNE_SERVER_ACTION_STREAMS_H_
#define OPPORTUNE_SERVER_ACTION_STREAMS_H_

#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "absl/types/span.h"
#include "opportune/v1/opportune.grpc.pb.h"
#include "server/call_context.h"
#include "server/metrics.h"
#include "server/session_manager.h"

namespace opportune::server {

// How the action streams are served (server_main's --max-streams, ...).
struct StreamOptions {
  // Streams open at once, in all and per tenant (0: max_streams); a stream beyond
  // either is RESOURCE_EXHAUSTED / TOO_MANY_STREAMS.
  uint64_t max_streams = 50000;
  uint64_t max_streams_per_tenant = 0;
  // A stream that sends no message for this long is ended with UNAVAILABLE /
  // STREAM_IDLE (0: never).
  double idle_seconds = 600;
  // Threads that run the streams' updates, shared by all streams.
  int workers = 4;
  // Updates of one StreamActions stream that arrived while its earlier ones were
  // being decided are decided together and stored in one commit, up to this many
  // (1: each update its own commit).
  int group_updates = 32;
};

// What a stream takes from the service it is a call of, as every other call does.
struct StreamCalls {
  // Draining and authentication: the caller's tenant.
  std::function<absl::StatusOr<std::string>(grpc::ServerContextBase* context)> admit;
  // CANCELLED, DEADLINE_EXCEEDED or UNAVAILABLE (draining) once the call must stop.
  std::function<StopFn(grpc::ServerContextBase* context)> stop_for;
  // Counts, logs and maps the end of a call.
  std::function<grpc::Status(const char* method, absl::Time start,
                             const absl::Status& status)>
      finish;
};

class ActionStreams {
 public:
  // `draining` is the service's flag (StartDraining sets it before StopAll);
  // `in_flight` counts each stream as a running call from its start to its end.
  ActionStreams(const StreamOptions& options, SessionManager* manager, Metrics* metrics,
                StreamCalls calls, const std::atomic<bool>& draining,
                std::atomic<int>& in_flight);
  // Joins the idle sweep and the workers, after what is queued has run.
  ~ActionStreams();
  ActionStreams(const ActionStreams&) = delete;
  ActionStreams& operator=(const ActionStreams&) = delete;

  // The reactors of the two methods, started: admitted, counted, the first read out.
  grpc::ServerBidiReactor<v1::RobotUpdate, v1::StreamActionsResponse>* StreamActions(
      grpc::CallbackServerContext* context);
  grpc::ServerBidiReactor<v1::RobotUpdateBatch, v1::ActionBatch>* StreamActionBatches(
      grpc::CallbackServerContext* context);

  // Ends every open stream with UNAVAILABLE / DRAINING: at once when it waits for a
  // message, else once the message in work is answered.
  void StopAll();
  // Streams open now (ServerStatus.open_streams).
  uint64_t open() const { return open_count_.load(); }

 private:
  // One open stream, as the registry, the workers and the idle sweep see it.
  class Stream;
  // The callback reactor of either method (action_streams.cc).
  template <typename Request, typename Response>
  class Reactor;

  static absl::Status DrainingStatus();

  // Counts the stream as open, or says why it may not open.
  absl::Status Open(Stream* stream);
  void Close(Stream* stream);
  // Queues the stream's next message for a worker.
  void Schedule(Stream* stream);
  // On a gRPC callback thread, for a stream whose messages wait: works on them right
  // there, for as long as the stream has messages ready, if fewer than max_inline_
  // callback threads are doing so; else queues them for a worker.
  void Run(Stream* stream);

  // The answers to messages of StreamActions / StreamActionBatches, in order (run on
  // a stream worker, or inline on a callback thread).
  void AnswerUpdates(const std::string& tenant, absl::Span<const v1::RobotUpdate> updates,
                     const StopFn& stop, absl::Span<v1::StreamActionsResponse> out) const;
  void AnswerBatches(const std::string& tenant,
                     absl::Span<const v1::RobotUpdateBatch> batches, const StopFn& stop,
                     absl::Span<v1::ActionBatch> out) const;
  // One streamed update's result (action or error) into `out`, counted and logged.
  void Report(const v1::RobotUpdate& update, absl::StatusOr<v1::ActionResponse> result,
              v1::StreamActionsResponse& out) const;

  // A worker: streams take turns.
  void Work();
  bool HasWorkOrStopping() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(queue_mu_);
  // Ends the sweep and the workers (after what is queued has run) and joins them.
  void StopThreads();
  // The idle sweep's thread.
  void Sweep();

  const StreamOptions options_;
  const uint64_t per_tenant_limit_;
  SessionManager* const manager_;
  Metrics* const metrics_;
  const StreamCalls calls_;
  const std::atomic<bool>& draining_;
  std::atomic<int>& in_flight_;
  std::atomic<uint64_t> open_count_{0};

  // The registry. A stream leaves it in OnDone, just before it is deleted: holding
  // mu_ keeps every stream in it alive.
  absl::Mutex mu_;
  absl::flat_hash_set<Stream*> open_ ABSL_GUARDED_BY(mu_);
  absl::flat_hash_map<std::string, uint64_t> per_tenant_ ABSL_GUARDED_BY(mu_);

  // gRPC 1.51 runs callbacks on clamp(cores / 2, 2, 16) threads of its own (which
  // also poll the connections); work may occupy all of them but one.
  const int max_inline_;
  std::atomic<int> inline_{0};
  absl::Mutex queue_mu_;
  std::deque<Stream*> queue_ ABSL_GUARDED_BY(queue_mu_);
  bool stopping_ ABSL_GUARDED_BY(queue_mu_) = false;
  std::vector<std::thread> workers_;

  absl::Mutex sweep_mu_;
  bool sweep_stop_ ABSL_GUARDED_BY(sweep_mu_) = false;
  std::thread sweeper_;
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_ACTION_STREAMS_H_
