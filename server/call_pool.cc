#include "server/call_pool.h"

#include <algorithm>
#include <system_error>
#include <utility>

#include "absl/strings/str_cat.h"
#include "proto/status_details.h"

namespace opportune::server {

CallPool::CallPool(const Options& options) : options_(options) {
  // One thread from the start: while it lives, a call can always queue for it, even
  // when the system has no thread left to start (a pids limit spent by solves).
  absl::MutexLock lock(&mu_);
  threads_.emplace_back([this] { Run(); });
  ++idle_;
}

CallPool::~CallPool() {
  std::vector<std::thread> threads;
  {
    absl::MutexLock lock(&mu_);
    stopping_ = true;
    threads.swap(threads_);
  }
  for (std::thread& t : threads) t.join();  // after what is queued has run
}

absl::Status CallPool::Submit(absl::AnyInvocable<void() &&> work) {
  absl::MutexLock lock(&mu_);
  auto refuse = [&](absl::string_view why) {
    return rpc::WithReason(
        absl::ResourceExhaustedError(absl::StrCat(
            "this server is busy: ", why, "; retry with backoff or on another replica")),
        "TOO_MANY_CALLS",
        {{"max_call_threads", absl::StrCat(options_.max_threads)},
         {"max_queued_calls", absl::StrCat(options_.max_queued)},
         {"queued_calls", absl::StrCat(queue_.size())}});
  };
  if (stopping_) return refuse("it is shutting down");
  // Idle threads (those just started count, before they first take the lock) take
  // the calls queued before this one; with none left for it, another thread.
  if (size_t(idle_) <= queue_.size() &&
      threads_.size() < size_t(std::max(1, options_.max_threads))) {
    try {
      threads_.emplace_back([this] { Run(); });
      ++idle_;
    } catch (const std::system_error& e) {
      // The system is out of threads (a pids limit): the threads there are serve.
      if (threads_.empty()) {
        return refuse(absl::StrCat("it cannot start a thread (", e.what(), ")"));
      }
    }
  }
  // Queued calls beyond the idle threads' wait; idle threads take theirs at once.
  if (queue_.size() >= options_.max_queued + size_t(idle_)) {
    return refuse(absl::StrCat(busy_, " calls are running on its ", threads_.size(),
                               " call threads and ", queue_.size(),
                               " are waiting, its limit (--max-queued-calls)"));
  }
  queue_.push_back(std::move(work));
  return absl::OkStatus();
}

void CallPool::Run() {
  absl::MutexLock lock(&mu_);
  for (;;) {  // counted idle here: by Submit when it started the thread, then below
    mu_.Await(absl::Condition(this, &CallPool::HasWorkOrStopping));
    --idle_;
    if (queue_.empty()) return;  // stopping, and nothing left
    absl::AnyInvocable<void()&&> work = std::move(queue_.front());
    queue_.pop_front();
    ++busy_;
    mu_.Unlock();
    std::move(work)();
    work = nullptr;  // what it captured goes before the lock is taken again
    mu_.Lock();
    --busy_;
    ++idle_;
  }
}

size_t CallPool::queued() const {
  absl::MutexLock lock(&mu_);
  return queue_.size();
}

int CallPool::busy() const {
  absl::MutexLock lock(&mu_);
  return busy_;
}

int CallPool::threads() const {
  absl::MutexLock lock(&mu_);
  return int(threads_.size());
}

}  // namespace opportune::server
