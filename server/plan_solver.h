// A session's request -> its plan: the options checked against the server's limits,
// the model resolved (inline or blobs) and parsed, the specification compiled, and the
// product solved once for all identical concurrent requests (single flight) and for
// all later ones (the plan cache).
#ifndef OPPORTUNE_SERVER_PLAN_SOLVER_H_
#define OPPORTUNE_SERVER_PLAN_SOLVER_H_

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/planning/plan.h"
#include "opportune/v1/opportune.pb.h"
#include "server/call_context.h"
#include "server/lru_cache.h"
#include "server/memory_budget.h"
#include "server/metrics.h"
#include "server/model_source.h"
#include "server/session_store.h"
#include "server/single_flight.h"
#include "server/specification_compiler.h"

namespace opportune::server {

// Whether a session's plan computes p*(v) (options.improvement_probabilities, or the
// max-probability mode that plays by it).
bool ComputesImprovementProbabilities(const v1::SessionOptions& options);
// The certified intervals' width a session asks for (0: 1e-6).
double ProbabilityEpsilon(const v1::SessionOptions& options);

struct SolvedPlan {
  std::shared_ptr<const planning::Plan> plan;
  bool automaton_cache_hit = false;
  bool plan_cache_hit = false;
  double seconds = 0;
  std::string model_sha256;
};

class PlanSolver {
 public:
  // `blobs` resolves uploaded model files; `memory` is the process's budget, which
  // every solve and every plan (in a session or the cache) is charged to; `metrics`
  // may be null.
  PlanSolver(SessionStore& blobs, SpecificationCompiler& compiler,
             const ServerLimits& limits, MemoryBudget& memory, Metrics* metrics)
      : blobs_(blobs),
        compiler_(compiler),
        limits_(limits),
        memory_(memory),
        metrics_(metrics),
        plans_(limits.plan_cache_bytes) {}

  // Errors name the request field at fault (options.*, model.*, specification.text).
  absl::StatusOr<SolvedPlan> Solve(const v1::CreateSessionRequest& request,
                                   const ProgressFn& progress, const StopFn& stop);

  CacheCounts Counts() const { return plans_.Counts(); }

 private:
  using ReportFn =
      std::function<void(absl::string_view phase, double fraction, std::string detail)>;
  // Parses the model and solves the product (Solve's cache miss).
  absl::StatusOr<std::shared_ptr<const planning::Plan>> SolveUncached(
      ResolvedModel resolved, const SpecificationCompiler::Compiled& compiled,
      const v1::SessionOptions& options, uint64_t max_states, const ReportFn& report,
      const StopFn& stop);

  SessionStore& blobs_;
  SpecificationCompiler& compiler_;
  const ServerLimits limits_;
  MemoryBudget& memory_;
  Metrics* metrics_;
  LruCache<planning::Plan> plans_;
  SingleFlight<std::shared_ptr<const planning::Plan>> solving_;  // by plan key
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_PLAN_SOLVER_H_
