// The threads that run unary calls' work, and the queue in front of them.
//
// gRPC's synchronous server refuses a call ("Server Threadpool Exhausted") the moment
// its thread quota is spent, so a burst of calls that wait on the store (a fleet
// creating its robots against a disk that syncs slowly) is refused while the server
// is healthy. The unary methods therefore use the callback API and hand their work
// to this pool: a call that arrives while every thread is busy waits in arrival order
// instead, up to `max_queued` calls; only beyond that is it refused
// (RESOURCE_EXHAUSTED / TOO_MANY_CALLS, with the limits in the details). One thread
// starts with the pool (std::system_error when the system has none), more as the load
// needs them, up to `max_threads`; a thread the system refuses to start (a
// container's pids limit) leaves the call queued for the threads there are.
#ifndef OPPORTUNE_SERVER_CALL_POOL_H_
#define OPPORTUNE_SERVER_CALL_POOL_H_

#include <cstddef>
#include <deque>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/functional/any_invocable.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"

namespace opportune::server {

class CallPool {
 public:
  struct Options {
    int max_threads = 16;
    size_t max_queued = 1024;  // calls waiting for a thread, beyond those running
  };

  explicit CallPool(const Options& options);
  // Runs what is queued, then joins the threads.
  ~CallPool();
  CallPool(const CallPool&) = delete;
  CallPool& operator=(const CallPool&) = delete;

  // Queues `work` to run on a pool thread, or says why it cannot:
  // RESOURCE_EXHAUSTED / TOO_MANY_CALLS when max_queued calls wait already, or when
  // no thread runs and none can be started.
  absl::Status Submit(absl::AnyInvocable<void() &&> work);

  // Calls waiting for a thread, threads running a call, threads started.
  size_t queued() const;
  int busy() const;
  int threads() const;
  const Options& options() const { return options_; }

 private:
  void Run();
  bool HasWorkOrStopping() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    return stopping_ || !queue_.empty();
  }

  const Options options_;
  mutable absl::Mutex mu_;
  std::deque<absl::AnyInvocable<void() &&>> queue_ ABSL_GUARDED_BY(mu_);
  std::vector<std::thread> threads_ ABSL_GUARDED_BY(mu_);
  int idle_ ABSL_GUARDED_BY(mu_) = 0;
  int busy_ ABSL_GUARDED_BY(mu_) = 0;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_CALL_POOL_H_
