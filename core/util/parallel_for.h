// Runs independent work items on a few threads: the slices of a product's arrays, the
// preference nodes' regions, the slices of the non-worsening pass and the two
// improvement chains; and the product's reachability sweep, whose threads meet at the
// end of every round. The searches wait on memory, not on arithmetic, so a second core
// nearly doubles their throughput.
#ifndef OPPORTUNE_CORE_UTIL_PARALLEL_FOR_H_
#define OPPORTUNE_CORE_UTIL_PARALLEL_FOR_H_

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace opportune {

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
  for (size_t t = 1; t < workers; ++t) helpers.emplace_back(work);
  work();
  for (std::thread& h : helpers) h.join();
  if (failed != nullptr) std::rethrow_exception(failed);
}

// Calls body(i) for every i in [0, threads) at the same time, each on its own thread
// (the caller's among them), and returns when all calls have returned. For parts that
// wait for each other (at a barrier), which ParallelFor cannot promise: it may run two
// items one after the other on one thread.
template <typename Body>
void RunTogether(int threads, Body body) {
  std::vector<std::thread> helpers;
  helpers.reserve(static_cast<size_t>(std::max(threads - 1, 0)));
  for (int i = 1; i < threads; ++i) {
    helpers.emplace_back([&body, i] { body(static_cast<size_t>(i)); });
  }
  body(0);
  for (std::thread& h : helpers) h.join();
}

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_PARALLEL_FOR_H_
