// The service's state and logic, independent of the transport: a facade over its
// parts. Sessions (a model, a preference specification, options and the solved plan)
// and their robots are held and found by SessionRegistry; robots are created and
// moved by RobotUpdates; specifications compile in SpecificationCompiler (the
// automaton cache), plans solve in PlanSolver (limits, single flight, the plan cache);
// views are session_views.h and errors service_errors.h. The gRPC layer
// (planner_service) authenticates, streams and maps errors; everything here returns
// absl::Status with the request field and reason attached (proto/status_details.h).
//
// Thread-safe (lock order: session_state.h). A plan is solved under the session's
// solve lock only, so other sessions and other robots never wait for it.
#ifndef OPPORTUNE_SERVER_SESSION_MANAGER_H_
#define OPPORTUNE_SERVER_SESSION_MANAGER_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/planning/plan.h"
#include "core/preferences/preference_automaton.h"
#include "opportune/v1/opportune.pb.h"
#include "server/call_context.h"
#include "server/memory_budget.h"
#include "server/metrics.h"
#include "server/plan_solver.h"
#include "server/robot_updates.h"
#include "server/session_registry.h"
#include "server/session_state.h"
#include "server/session_store.h"
#include "server/specification_compiler.h"

namespace opportune::server {

class SessionManager {
 public:
  // Loads every stored session and robot (their plans are rebuilt on first use).
  static absl::StatusOr<std::unique_ptr<SessionManager>> Create(
      std::unique_ptr<SessionStore> store, ServerLimits limits, Metrics* metrics);

  // Blobs: the upload handler hashes and checks; this stores.
  absl::StatusOr<bool> HasBlob(const std::string& sha256);
  absl::Status PutBlob(const std::string& sha256, const std::string& data);
  const ServerLimits& limits() const { return limits_; }
  // The process's memory budget: solves and plans, and the requests waiting to run.
  MemoryBudget& memory() { return memory_; }

  // A rejected specification is a response with its error; a stopped call (deadline,
  // cancellation, drain) is that status.
  absl::StatusOr<v1::ValidateSpecificationResponse> ValidateSpecification(
      const v1::Specification& spec, const StopFn& stop = nullptr);

  absl::StatusOr<v1::Session> CreateSession(const std::string& tenant,
                                            const v1::CreateSessionRequest& request,
                                            const ProgressFn& progress,
                                            const StopFn& stop);
  absl::StatusOr<v1::Session> GetSession(const std::string& tenant,
                                         const std::string& id);
  // A page of the tenant's sessions (server/list_pages.h): BAD_PAGE_SIZE,
  // BAD_PAGE_TOKEN, RESPONSE_TOO_LARGE.
  absl::StatusOr<v1::ListSessionsResponse> ListSessions(
      const std::string& tenant, const v1::ListSessionsRequest& request);
  absl::Status DeleteSession(const std::string& tenant, const std::string& id);

  absl::StatusOr<v1::Robot> CreateRobot(const std::string& tenant,
                                        const v1::CreateRobotRequest& request,
                                        const StopFn& stop);
  absl::StatusOr<v1::Robot> GetRobot(const std::string& tenant,
                                     const std::string& session_id,
                                     const std::string& robot_id,
                                     const StopFn& stop = nullptr);
  // A page of a session's robots, as ListSessions; with a shared store a page loads
  // the session's robot ids and then only the page's robots.
  absl::StatusOr<v1::ListRobotsResponse> ListRobots(const std::string& tenant,
                                                    const v1::ListRobotsRequest& request);
  absl::Status DeleteRobot(const std::string& tenant, const std::string& session_id,
                           const std::string& robot_id);

  // One robot update (seq, observed state, action taken), or a stateless answer when
  // robot_id is empty.
  absl::StatusOr<v1::ActionResponse> Act(const std::string& tenant,
                                         const v1::GetActionRequest& request,
                                         const StopFn& stop);
  // Act for each request in order, their writes made durable in one commit
  // (SessionStore::WriteGroup) before any answer is returned. If that commit fails,
  // every update it carried answers with its error and the robots are read back from
  // the store, as if none had been applied; on a shared store, if another replica
  // moved one of the robots meanwhile, the batch is then applied update by update.
  std::vector<absl::StatusOr<v1::ActionResponse>> ActBatch(
      const std::string& tenant, const std::vector<v1::GetActionRequest>& requests,
      const StopFn& stop);

  absl::StatusOr<v1::ExportAutomatonResponse> ExportAutomaton(
      const std::string& tenant, const v1::ExportAutomatonRequest& request);
  absl::StatusOr<v1::CompareOutcomesResponse> CompareOutcomes(
      const std::string& tenant, const v1::CompareOutcomesRequest& request);

  v1::ServerStatus Status();
  // OK while the store is the one opened and writable (SessionStore::Check).
  absl::Status CheckStore() { return store_->Check(); }
  uint64_t num_sessions() const;
  uint64_t num_robots() const { return registry_.num_robots(); }

 private:
  SessionManager(std::unique_ptr<SessionStore> store, ServerLimits limits,
                 Metrics* metrics);

  // The automaton of a session's specification (from the cache, or compiled again).
  absl::StatusOr<std::shared_ptr<const preferences::PreferenceAutomaton>>
  SessionAutomaton(const std::string& tenant, const std::string& session_id);
  // The session's plan, solving it again if needed (after a restart).
  absl::StatusOr<std::shared_ptr<const planning::Plan>> EnsurePlan(SessionState& session,
                                                                   const StopFn& stop);

  std::unique_ptr<SessionStore> store_;
  const ServerLimits limits_;
  MemoryBudget memory_;             // the process's: solves, plans, caches
  SpecificationCompiler compiler_;  // specifications and the automaton cache
  PlanSolver solver_;               // limits, single flight, the plan cache

  SessionRegistry registry_;  // sessions and robots, here and in the store
  RobotUpdates robots_;       // robot creation, updates, views
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_SESSION_MANAGER_H_
