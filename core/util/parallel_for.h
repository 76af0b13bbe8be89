// Runs independent work items on a few threads: the slices of a product's arrays, the
// preference nodes' regions, the slices of the non-worsening pass and the two
// improvement chains; and the product's reachability sweep, whose threads meet at the
// end of every round. The searches wait on memory, not on arithmetic, so a second core
// nearly doubles their throughput.
//
// A thread the system refuses to start (std::system_error: a container's pids limit,
// RLIMIT_NPROC) is no failure: ParallelFor runs the work on the threads it has, and
// RunTogether tells its caller, who runs the parts one after the other instead.
#ifndef OPPORTUNE_CORE_UTIL_PARALLEL_FOR_H_
#define OPPORTUNE_CORE_UTIL_PARALLEL_FOR_H_

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

namespace opportune {

// Tests only: how many more helper threads ParallelFor and RunTogether may start
// (negative: any), to play a system that refuses threads.
inline std::atomic<int>& ThreadStartsLeftForTesting() {
  static std::atomic<int> left{-1};
  return left;
}

// A started std::thread, or std::system_error as std::thread throws when the system
// has no thread to give.
template <typename Fn>
std::thread StartHelperThread(Fn&& fn) {
  std::atomic<int>& left = ThreadStartsLeftForTesting();
  for (int n = left.load(); n >= 0;) {
    if (n == 0) {
      throw std::system_error(
          std::make_error_code(std::errc::resource_unavailable_try_again),
          "thread start refused for a test");
    }
    if (left.compare_exchange_weak(n, n - 1)) break;
  }
  return std::thread(std::forward<Fn>(fn));
}

// The number of threads `requested` means: itself when positive, else one per core.
inline int ResolveThreads(int requested) {
  if (requested > 0) return requested;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Calls body(i) once for every i in [0, count), on up to `threads` threads (the
// caller's among them), and returns when all calls have returned. Items are handed
// out in increasing order from a shared counter, so long and short items balance.
// body must be safe to call concurrently for different i.
template <typename Body>
void ParallelFor(size_t count, int threads, Body body) {
  const size_t workers =
      std::min<size_t>(count, static_cast<size_t>(std::max(threads, 1)));
  if (workers <= 1) {
    for (size_t i = 0; i < count; ++i) body(i);
    return;
  }
  std::atomic<size_t> next{0};
  // An exception (std::bad_alloc: the only one our code can meet) ends the loop on
  // every thread and is rethrown on the caller's, where the service turns it into a
  // refusal; escaping a helper thread it would terminate the process.
  std::mutex failed_mu;
  std::exception_ptr failed;
  auto work = [&] {
    try {
      for (size_t i = next.fetch_add(1); i < count; i = next.fetch_add(1)) body(i);
    } catch (...) {
      next = count;
      std::lock_guard<std::mutex> lock(failed_mu);
      if (failed == nullptr) failed = std::current_exception();
    }
  };
  std::vector<std::thread> helpers;
  helpers.reserve(workers - 1);
  try {
    for (size_t t = 1; t < workers; ++t) helpers.push_back(StartHelperThread(work));
  } catch (const std::system_error&) {
    // No more threads: those started and the caller's do the work.
  }
  work();
  for (std::thread& h : helpers) h.join();
  if (failed != nullptr) std::rethrow_exception(failed);
}

// Calls body(i) for every i in [0, threads) at the same time, each on its own thread
// (the caller's among them), and returns true when all calls have returned. For parts
// that wait for each other (at a barrier), which ParallelFor cannot promise: it may
// run two items one after the other on one thread. Each helper waits for all to have
// started: when one cannot be started, none calls body and the result is false (the
// caller then runs its parts otherwise, e.g. on its own thread one after the other).
template <typename Body>
bool RunTogether(int threads, Body body) {
  if (threads <= 1) {
    body(0);
    return true;
  }
  enum class Gate { kWait, kGo, kAbandon };
  std::mutex mu;
  std::condition_variable opened;
  Gate gate = Gate::kWait;
  auto open = [&](Gate to) {
    {
      std::lock_guard<std::mutex> lock(mu);
      gate = to;
    }
    opened.notify_all();
  };
  std::vector<std::thread> helpers;
  helpers.reserve(static_cast<size_t>(threads - 1));
  bool started = true;
  try {
    for (int i = 1; i < threads; ++i) {
      helpers.push_back(StartHelperThread([&, i] {
        {
          std::unique_lock<std::mutex> lock(mu);
          opened.wait(lock, [&] { return gate != Gate::kWait; });
          if (gate == Gate::kAbandon) return;
        }
        body(static_cast<size_t>(i));
      }));
    }
  } catch (const std::system_error&) {
    started = false;
  }
  open(started ? Gate::kGo : Gate::kAbandon);
  if (started) body(0);
  for (std::thread& h : helpers) h.join();
  return started;
}

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_PARALLEL_FOR_H_
