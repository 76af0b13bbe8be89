// What every part of the service takes from a call: the server's limits, a stop
// function polled inside long work, and a progress callback.
#ifndef OPPORTUNE_SERVER_CALL_CONTEXT_H_
#define OPPORTUNE_SERVER_CALL_CONTEXT_H_

#include <cstdint>
#include <functional>

#include "absl/status/status.h"
#include "opportune/v1/opportune.pb.h"

namespace opportune::server {

struct ServerLimits {
  uint64_t max_model_bytes = uint64_t{512} << 20;       // the input's bytes
  uint64_t max_model_memory_bytes = uint64_t{8} << 30;  // the parsed model's memory
  uint64_t max_product_states = uint64_t{1} << 27;
  // One solve's memory at its peak (planning::PeakSolveBytes), checked once its
  // product is built.
  uint64_t max_solve_memory_bytes = uint64_t{12} << 30;
  // The whole process's memory for solves and the plans they keep (MemoryBudget);
  // 0: derived from the machine (DefaultMemoryBudgetBytes).
  uint64_t memory_budget_bytes = 0;
  uint64_t max_sessions = 1000;
  uint64_t max_robots_per_session = 100000;
  uint64_t max_batch_updates = 1024;  // per StreamActionBatches message
  uint64_t automaton_cache_bytes = uint64_t{256} << 20;
  uint64_t plan_cache_bytes = uint64_t{8} << 30;
  int solver_threads = 0;        // threads per solve (0: one per core)
  double max_solve_seconds = 0;  // one solve or translation's time (0: unlimited)
  // gRPC's send and receive limit (--max-message-mb): lists fill their pages up to it.
  uint64_t max_message_bytes = uint64_t{64} << 20;
};

// Called while a session is created: phase, fraction of the whole creation (0..1).
using ProgressFn = std::function<void(const v1::Progress&)>;
// Polled inside long computations; a non-OK answer (CANCELLED, DEADLINE_EXCEEDED,
// UNAVAILABLE) stops them with that status.
using StopFn = std::function<absl::Status()>;

// `stop`, and DEADLINE_EXCEEDED (SOLVE_TOO_LONG) once `seconds` have passed from now
// (seconds <= 0: `stop` alone).
StopFn LimitedStop(StopFn stop, double seconds);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_CALL_CONTEXT_H_
